"""scripts/run_nodes.sh: the three nodes from one parameter file, stopped together.

The suite's environment keeps every process on ``lo`` (``test/conftest.py``); the tests that
run the script with its defaults remove every discovery variable first, as a default ROS 2
shell has none, and look for the nodes with a plain Cyclone participant configured as
rmw_cyclonedds_cpp configures itself with nothing set (``check_create_domain()`` in
``rmw_cyclonedds_cpp/src/rmw_node.cpp``, Jazzy: range SUBNET from rcl's
``discovery_options.c``, no ``ROS_LOCALHOST_ONLY``, no ``CYCLONEDDS_URI``:
``collidability_ros.runtime.dds.discovery.rmw_cyclonedds_config(DiscoveryOptions())``).
"""

import contextlib
import os
import re
import signal
import subprocess
import time

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.domain import Domain, DomainParticipant
import pytest
from system_helpers import KINEMATIC, REPO, Observer, system_domain

from collidability_ros.recording import inspect_recording
from collidability_ros.runtime.dds.discovery import DiscoveryOptions, rmw_cyclonedds_config
from collidability_ros.runtime.msgs import JointState

SCRIPT = str(REPO / 'scripts' / 'run_nodes.sh')
#: What a default ROS 2 shell does not set.
DISCOVERY_VARIABLES = (
    'ROS_AUTOMATIC_DISCOVERY_RANGE',
    'ROS_LOCALHOST_ONLY',
    'ROS_STATIC_PEERS',
    'CYCLONEDDS_URI',
)


def _run(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_DOMAIN_ID=str(system_domain()))
    return subprocess.run(
        ['bash', SCRIPT, *args], env=env, capture_output=True, text=True, timeout=timeout
    )


class Script:
    """run_nodes.sh in the background, its output lines read as they come."""

    def __init__(self, domain: int, *args: str, env: dict | None = None):
        env = dict(os.environ if env is None else env, ROS_DOMAIN_ID=str(domain))
        self.proc = subprocess.Popen(
            ['bash', SCRIPT, *args],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.lines: list[str] = []
        self.pids: dict[str, int] = {}  # node -> pid, as the script printed them so far

    def pid_of(self, node: str) -> int:
        """The pid the script printed for ``node`` (reads lines until it comes)."""
        while node not in self.pids:
            line = self.proc.stdout.readline()
            if not line:  # the script's output ended
                raise AssertionError(''.join(self.lines))
            self.lines.append(line)
            if found := re.search(r'started (\S+) \(pid (\d+)\)', line):
                self.pids[found.group(1)] = int(found.group(2))
        return self.pids[node]

    def finish(self, timeout: float = 60.0) -> tuple[int, str]:
        """Exit status and all output."""
        out, _ = self.proc.communicate(timeout=timeout)
        return self.proc.returncode, ''.join(self.lines) + out

    def kill(self) -> None:
        """SIGINT (the script stops its nodes), then SIGKILL to it and the nodes it started."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                # Each node is in a session of its own: no signal to the script reaches it.
                for pid in self.pids.values():
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(pid, signal.SIGKILL)


def test_lockstep_run_finishes_and_stops_every_node_cleanly():
    done = _run(str(KINEMATIC), '--mode', 'lockstep', '--duration', '0.3')
    out = done.stdout + done.stderr
    assert done.returncode == 0, out
    assert 'lockstep mode; logs in' in out and 'finished: 301 ticks' in out, out
    assert 'all nodes stopped cleanly' in out, out


def test_a_failing_node_stops_the_others_and_fails_the_run():
    done = _run(str(KINEMATIC), '--duration', '0.3', '--measure', 'bogus')
    out = done.stdout + done.stderr
    assert done.returncode != 0, out
    assert 'redundancy_controller exited with status 2' in out, out
    assert "invalid parameter 'redundancy_controller.measure'" in out, out


def test_bad_arguments_exit_2():
    assert _run(str(KINEMATIC), '--mode', 'fast').returncode == 2
    assert _run(str(REPO / 'nope.yaml')).returncode == 2


def test_composed_lockstep_run_records_and_stops_cleanly(tmp_path):
    bag = tmp_path / 'composed.mcap'
    done = _run(
        str(KINEMATIC),
        '--mode',
        'lockstep',
        '--duration',
        '0.3',
        '--composed',
        '--record',
        str(bag),
    )
    out = done.stdout + done.stderr
    assert done.returncode == 0, out
    assert 'started collidability_system' in out and 'started simulated_plant' not in out, out
    assert 'collidability_system finished:' in out and 'finished: 301 ticks' in out, out
    assert 'all nodes stopped cleanly' in out, out
    info = inspect_recording(bag)
    counts = {c.topic: c.message_count for c in info.channels}
    assert counts['/joint_states'] >= 301 and counts['/joint_command'] >= 301, counts


def test_isolated_option_runs_on_loopback(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in DISCOVERY_VARIABLES}
    env['ROS_DOMAIN_ID'] = str(system_domain())
    done = subprocess.run(
        ['bash', SCRIPT, str(KINEMATIC), '--mode', 'lockstep', '--duration', '0.1', '--isolated'],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0 and 'finished: 101 ticks' in done.stdout, done.stdout + done.stderr


def _publications(participant, topics: set[str], timeout: float = 60.0) -> set[str]:
    """The ``topics`` found among the DDS publications discovered within ``timeout`` [s]."""
    reader = BuiltinDataReader(participant, BuiltinTopicDcpsPublication)
    waitset = WaitSet(participant)
    condition = ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any)
    waitset.attach(condition)
    found: set[str] = set()
    deadline = time.monotonic() + timeout
    try:
        while found != topics and time.monotonic() < deadline:
            waitset.wait(int(1e9))
            found |= {s.topic_name for s in reader.take(N=256)} & topics
    finally:
        waitset.detach(condition)
    return found


def test_default_run_is_seen_by_a_default_ros2_participant():
    """Nothing set (a default shell): the nodes are found as rmw_cyclonedds would find them."""
    domain = system_domain()
    env = {k: v for k, v in os.environ.items() if k not in DISCOVERY_VARIABLES}
    script = Script(domain, str(KINEMATIC), '--mode', 'realtime', '--duration', '0', env=env)
    # rmw_cyclonedds_cpp with no environment: the generated SUBNET fragment, nothing after it
    config = rmw_cyclonedds_config(DiscoveryOptions())
    assert 'AllowMulticast' not in config and 'Peers' not in config
    dds_domain = Domain(domain, config)
    participant = DomainParticipant(domain)
    try:
        script.pid_of('simulated_plant')
        topics = {'rt/joint_states', 'rt/obstacles', 'rt/redundancy_controller/telemetry'}
        assert _publications(participant, topics) == topics
    finally:
        script.kill()
        del participant, dds_domain
    status, out = script.finish()
    assert status == 0 and 'all nodes stopped cleanly' in out, out


@pytest.mark.parametrize('record', [False, True])
def test_a_node_that_exits_0_on_its_own_signal_ends_the_run_cleanly(tmp_path, record):
    """``kill -INT`` to the controller alone: it exits 0, the others are stopped, no failure."""
    domain = system_domain()
    bag = tmp_path / 'run.mcap'
    extra = ('--record', str(bag)) if record else ()
    script = Script(domain, str(KINEMATIC), '--mode', 'realtime', '--duration', '0', *extra)
    observer = Observer(domain)
    try:
        commands = observer.record(JointState, '/joint_command', 10)
        controller = script.pid_of('redundancy_controller')
        script.pid_of('simulated_plant')
        observer.spin_until(lambda: len(commands) >= 10, 60.0, 'joint commands')
        os.kill(controller, signal.SIGINT)
        status, out = script.finish()
    finally:
        observer.close()
        script.kill()
    assert status == 0, out
    assert 'redundancy_controller exited cleanly (status 0); stopping the others' in out, out
    assert 'all nodes stopped cleanly' in out and 'some node failed' not in out, out
    if record:  # the recorder finished its file (footer, summary)
        counts = {c.topic: c.message_count for c in inspect_recording(bag).channels}
        assert counts['/joint_command'] >= 10, counts
