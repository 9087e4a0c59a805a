"""The transport's own floor: a plain Cyclone DDS round trip between two processes, no node code.

The ``ping`` process publishes a small sample at a fixed rate, as the plant publishes its
state; the ``pong`` process writes each sample straight back, as a controller with no work
would. Both use the raw take/write calls and a reliable keep-last QoS like the nodes' topics.
Reported: round-trip time percentiles and the share of round trips longer than one period,
the least that a node pair on this machine can reach at that rate. The pong side either
blocks in a WaitSet (``blocking``) or polls it without sleeping (``busy``).

Run by :mod:`bench_nodes`; alone::

    python bench/dds_pingpong.py --rate-hz 1000 --pong blocking
"""

import argparse
from dataclasses import dataclass
import json
import os
import subprocess
import sys
import time

from cyclonedds._clayer import ddspy_take, ddspy_write
from cyclonedds.core import (
    InstanceState,
    Policy,
    Qos,
    ReadCondition,
    SampleState,
    ViewState,
    WaitSet,
)
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import int64
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
import numpy as np

from collidability_ros.runtime.dds.discovery import domain_config, loopback_environment

_ANY = SampleState.Any | ViewState.Any | InstanceState.Any
_QOS = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.History.KeepLast(100))


@dataclass
class Ping(IdlStruct, typename='bench::Ping'):
    """A sample about the size of a 4-joint JointState.

    The module has no postponed annotations: cyclonedds resolves them at run time.
    """

    sent_ns: int64
    values: str


_DOMAINS: list = []  # kept alive: deleting a Domain deletes its participants


def _endpoints(domain: int, inbound: str, outbound: str):
    # the configuration our nodes get on loopback: rmw_cyclonedds' LOCALHOST XML, lo interface
    _DOMAINS.append(Domain(domain, domain_config(environ=loopback_environment())))
    participant = DomainParticipant(domain)
    reader = DataReader(participant, Topic(participant, inbound, Ping), qos=_QOS)
    writer = DataWriter(participant, Topic(participant, outbound, Ping), qos=_QOS)
    waitset = WaitSet(participant)
    waitset.attach(ReadCondition(reader, _ANY))
    return reader, writer, waitset


def pong(domain: int, busy: bool) -> None:
    """Echo every sample until killed."""
    reader, writer, waitset = _endpoints(domain, 'bench_ping', 'bench_pong')
    timeout_ns = 0 if busy else 1_000_000_000
    while True:
        waitset.wait(timeout_ns)
        for data, _ in ddspy_take(reader._ref, _ANY, 64):
            ddspy_write(writer._ref, data)


def ping(domain: int, rate_hz: float, count: int, warmup: int) -> dict:
    """``count`` timed round trips at ``rate_hz`` once the echo answers; their statistics."""
    reader, writer, waitset = _endpoints(domain, 'bench_pong', 'bench_ping')
    period_ns = int(round(1e9 / rate_hz))
    payload = 'x' * 120
    rtts: list[int] = []
    deadline = time.monotonic() + 30.0
    next_ns = time.monotonic_ns()
    while len(rtts) < count + warmup:
        if time.monotonic() > deadline:
            raise RuntimeError('the pong process did not answer')
        next_ns += period_ns
        time.sleep(max(0, next_ns - time.monotonic_ns()) * 1e-9)
        writer.write(Ping(sent_ns=time.monotonic_ns(), values=payload))
        answer_by = time.monotonic_ns() + period_ns * 50
        while time.monotonic_ns() < answer_by:
            waitset.wait(period_ns)
            samples = reader.take(64)
            if samples:
                rtts.append(time.monotonic_ns() - samples[-1].sent_ns)
                deadline = time.monotonic() + 30.0
                break
    rtt_us = np.array(rtts[warmup:]) * 1e-3
    return {
        'rate_hz': rate_hz,
        'round_trips': len(rtt_us),
        'rtt_p50_us': float(np.percentile(rtt_us, 50)),
        'rtt_p99_us': float(np.percentile(rtt_us, 99)),
        'rtt_p999_us': float(np.percentile(rtt_us, 99.9)),
        'rtt_max_us': float(rtt_us.max()),
        'over_one_period_share': float(np.mean(rtt_us > period_ns * 1e-3)),
    }


def measure(domain: int, rate_hz: float, pong_mode: str, seconds: float) -> dict:
    """Start a pong process, run the pings here, stop the pong; the ping statistics."""
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    args = [sys.executable, __file__, '--serve', '--domain', str(domain), '--pong', pong_mode]
    server = subprocess.Popen(args, env=env)
    try:
        count = int(seconds * rate_hz)
        result = ping(domain, rate_hz, count, warmup=int(0.5 * rate_hz))
    finally:
        server.kill()
        server.wait()
    return dict(result, pong=pong_mode)


def main(argv: list[str] | None = None) -> int:
    """Measure one case and print it as JSON (or, with ``--serve``, be the pong process)."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--domain', type=int, default=int(os.environ.get('ROS_DOMAIN_ID', '0')))
    parser.add_argument('--rate-hz', type=float, default=1000.0)
    parser.add_argument('--pong', choices=('blocking', 'busy'), default='blocking')
    parser.add_argument('--seconds', type=float, default=5.0, help='timed round trips [s]')
    parser.add_argument('--serve', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.serve:
        pong(args.domain, args.pong == 'busy')
        return 0
    print(json.dumps(measure(args.domain, args.rate_hz, args.pong, args.seconds), indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
