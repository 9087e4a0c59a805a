"""scripts/run_nodes.sh: the three nodes from one parameter file, stopped together."""

import os
import subprocess

from system_helpers import KINEMATIC, REPO, system_domain

from collidability_ros.recording import inspect_recording

SCRIPT = str(REPO / 'scripts' / 'run_nodes.sh')


def _run(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_DOMAIN_ID=str(system_domain()))
    return subprocess.run(
        ['bash', SCRIPT, *args], env=env, capture_output=True, text=True, timeout=timeout
    )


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
