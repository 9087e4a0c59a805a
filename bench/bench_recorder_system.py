"""Benchmark of the ``recorder`` node recording the whole paper system's traffic over DDS.

Two processes on loopback Cyclone DDS (a ROS_DOMAIN_ID of their own): the ``recorder`` node
(default topics: every system topic) and ``test/nodes/system_publisher.py``, which publishes the
traffic shape of the paper system at ``--rate`` Hz (``/clock``, ``joint_states``, telemetry,
``ee_target``, ``joint_command`` every tick; ``obstacles`` at rate/10, ``robot_markers`` at
rate/33, ``external_wrench`` at rate/100, ``diagnostics`` at rate/1000). Measured:

* drops: messages sent (publisher's count) minus messages in the file, per topic;
* messages/s and MB/s (CDR payload) recorded, over the publisher's sending window (wall);
* the recorder process's CPU share of one core over that window (utime + stime from
  ``/proc/<pid>/stat``); target <= 20 %;
* the flush-bounded SIGKILL loss is measured by ``test/nodes/test_recorder.py``.

Run::

    python bench/bench_recorder_system.py --rate 1000 --seconds 20

Writes ``bench/results_recorder_system.json`` and prints a Markdown table. Not a test.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import queue
import signal
import subprocess
import sys
import tempfile
import threading
import time

from collidability_ros.recording import inspect_recording, read_recording
from collidability_ros.recording.wire import header_stamp_ns
from collidability_ros.runtime.dds.discovery import loopback_environment

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
PUBLISHER = REPO / 'test' / 'nodes' / 'system_publisher.py'
CLK_TCK = os.sysconf('SC_CLK_TCK')


def _cpu_s(pid: int) -> float:
    """Utime + stime of a process [s]."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


class _Proc:
    def __init__(self, args, env):
        self.proc = subprocess.Popen(
            args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.output: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self):
        for line in self.proc.stdout:
            self.output.append(line)
            self.lines.put(line.strip())

    def wait_line(self, predicate, timeout=60.0) -> str:
        deadline = time.monotonic() + timeout
        while True:
            line = self.lines.get(timeout=max(deadline - time.monotonic(), 0.001))
            if predicate(line):
                return line


def run(rate_hz: float, seconds: float, domain: int) -> dict:
    # ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, on lo
    env = dict(loopback_environment(domain), PYTHONPATH=str(REPO))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'system.mcap'
        rec = _Proc(
            [
                sys.executable,
                '-m',
                'collidability_ros.nodes.recorder',
                '--ros-args',
                '-p',
                f'output_path:={path}',
            ],  # fmt: skip
            env,
        )
        rec.wait_line(lambda line: 'recording' in line)
        pub = _Proc(
            [
                sys.executable,
                str(PUBLISHER),
                '--rate',
                str(rate_hz),
                '--seconds',
                str(seconds),
                '--wait-subscribers',
                '--report',
                '0',
            ],  # fmt: skip
            env,
        )
        pub.wait_line(lambda line: line == 'READY')
        cpu0, wall0 = _cpu_s(rec.proc.pid), time.monotonic()
        pub_cpu0 = _cpu_s(pub.proc.pid)
        report = json.loads(pub.wait_line(lambda line: line.startswith('{'), seconds * 3 + 60))
        wall1 = time.monotonic()
        cpu1, pub_cpu1 = _cpu_s(rec.proc.pid), _cpu_s(pub.proc.pid)
        pub.proc.wait(timeout=30)
        sent = report['sent']
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:  # everything in flight reaches the file
            counts = {c.topic: c.message_count for c in inspect_recording(path).channels}
            if all(counts.get(t, 0) >= n for t, n in sent.items()):
                break
            time.sleep(0.1)
        rec.proc.send_signal(signal.SIGTERM)
        rc = rec.proc.wait(timeout=30)
        info = inspect_recording(path)
        recorded = {c.topic: c.message_count for c in info.channels}
        payload = sum(len(r.data) for r in read_recording(path))
        window_s = wall1 - wall0
        send_s = (report['last_ns'] - report['first_ns']) * 1e-9
        total = sum(recorded.values())
        return {
            'rate_hz': rate_hz,
            'seconds': seconds,
            'recorder_exit': rc,
            'complete_file': info.complete,
            'sent': sent,
            'recorded': recorded,
            'dropped': {t: n - recorded.get(t, 0) for t, n in sent.items()},
            'messages_per_s': total / send_s,
            'mb_per_s': payload / send_s / 1e6,
            'achieved_tick_rate_hz': sent.get('/joint_states', 0) / send_s,
            'recorder_cpu_share': (cpu1 - cpu0) / window_s,
            'publisher_cpu_share': (pub_cpu1 - pub_cpu0) / window_s,
            'file_bytes': info.file_bytes,
            'payload_bytes': payload,
        }


def run_nodes(config: Path, seconds: float, domain: int) -> dict:
    """The recorder recording the three nodes in lockstep (``seconds`` simulated)."""
    # ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, on lo
    env = dict(loopback_environment(domain), PYTHONPATH=str(REPO))

    def node(name: str, *ros_args: str) -> _Proc:
        module = f'collidability_ros.nodes.{name}'
        return _Proc([sys.executable, '-m', module, '--ros-args', *ros_args], env)

    sim = ('--params-file', str(config), '-p', 'use_sim_time:=true')
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'nodes.mcap'
        out = ('-p', f'output_path:={path}', '-p', f'scenario_file:={config}')
        rec = node('recorder', *sim, *out)
        rec.wait_line(lambda line: 'recording' in line)
        tracker = node('obstacle_tracker', *sim)
        duration = ('-p', f'duration_s:={seconds}')
        plant = node('simulated_plant', '--params-file', str(config), *duration)
        controller = node('redundancy_controller', *sim)
        controller.wait_line(lambda line: 'lockstep at' in line, 120)  # the run starts now
        cpu0, wall0 = _cpu_s(rec.proc.pid), time.monotonic()
        finished = plant.wait_line(lambda line: 'finished' in line, seconds * 20 + 120)
        cpu1, wall1 = _cpu_s(rec.proc.pid), time.monotonic()
        plant.proc.wait(timeout=30)
        ticks = int(round(seconds * 1000)) + 1
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            counts = {c.topic: c.message_count for c in inspect_recording(path).channels}
            if counts.get('/joint_command', 0) >= ticks:
                break
            time.sleep(0.1)
        for p in (controller, tracker, rec):
            p.proc.send_signal(signal.SIGINT)
            p.proc.wait(timeout=30)
        info = inspect_recording(path)
        recorded = {c.topic: c.message_count for c in info.channels}
        stamps = {t: set() for t in ('/joint_states', '/joint_command', '/ee_target')}
        payload = 0
        for r in read_recording(path):
            payload += len(r.data)
            if r.topic in stamps:
                stamps[r.topic].add(header_stamp_ns(r.type_name, r.data))
        window_s = wall1 - wall0
        return {
            'config': config.name,
            'simulated_s': seconds,
            'plant': finished.split('] ', 2)[-1],
            'real_time_factor': float(finished.split('real-time factor ')[1].split(')')[0]),
            'ticks': ticks,
            'ticks_recorded': {t: len(v) for t, v in stamps.items()},
            'complete_file': info.complete,
            'recorded': recorded,
            'messages_per_s': sum(recorded.values()) / window_s,
            'mb_per_s': payload / window_s / 1e6,
            'recorder_cpu_share': (cpu1 - cpu0) / window_s,
            'wall_s': window_s,
        }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rate', type=float, nargs='+', default=[1000.0])
    parser.add_argument('--seconds', type=float, default=20.0)
    parser.add_argument('--out', type=Path, default=HERE / 'results_recorder_system.json')
    parser.add_argument(
        '--nodes',
        type=Path,
        nargs='*',
        default=[REPO / 'config' / 'paper_kinematic.yaml', REPO / 'config' / 'paper_dynamic.yaml'],
        help='also record the three nodes in lockstep on these files',
    )
    parser.add_argument('--nodes-seconds', type=float, default=2.5, help='simulated [s]')
    args = parser.parse_args()
    rows = [run(r, args.seconds, 40 + (os.getpid() + k) % 150) for k, r in enumerate(args.rate)]
    nodes = [
        run_nodes(c, args.nodes_seconds, 40 + (os.getpid() + 7 + k) % 150)
        for k, c in enumerate(args.nodes)
    ]
    results = {
        'machine': {
            'python': platform.python_version(),
            'cpus': os.cpu_count(),
            'runtime': os.environ.get('COLLIDABILITY_RUNTIME', 'auto'),
        },
        'runs': rows,
        'nodes': nodes,
    }
    args.out.write_text(json.dumps(results, indent=2) + '\n')
    print('| rate [Hz] | achieved [Hz] | msgs sent | dropped | msg/s | MB/s | recorder CPU |')
    print('|---|---|---|---|---|---|---|')
    for r in rows:
        print(
            f'| {r["rate_hz"]:.0f} | {r["achieved_tick_rate_hz"]:.0f} | '
            f'{sum(r["sent"].values())} | {sum(r["dropped"].values())} | '
            f'{r["messages_per_s"]:.0f} | {r["mb_per_s"]:.2f} | '
            f'{100 * r["recorder_cpu_share"]:.1f} % |'
        )
    if nodes:
        print()
        print('| run | ticks | states / commands in file | msg/s | recorder CPU | RTF |')
        print('|---|---|---|---|---|---|')
    for r in nodes:
        rec = r['ticks_recorded']
        print(
            f'| {r["config"]} | {r["ticks"]} | {rec["/joint_states"]} / {rec["/joint_command"]} | '
            f'{r["messages_per_s"]:.0f} | {100 * r["recorder_cpu_share"]:.1f} % | '
            f'{r["real_time_factor"]:.2f} |'
        )
    print(f'results in {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
