"""Recordings of the real-arm setups: a reduced model (Panda) and continuous joints (Kinova).

A short in-process run of ``config/panda_kinematic.yaml`` (fingers locked) and of
``config/kinova_kinematic.yaml`` (joints 1, 4 and 6 continuous, a relative ``robot.srdf``) is
recorded with :func:`record_simulation` and rebuilt with :func:`run_result_from_recording`:

- the run's joint set is the URDF's moving joints minus the locked ones (read here from the
  URDF's XML), and so is the rebuilt run's;
- ``joint_states`` in the file, read with ``rosbags``' AnyReader (not our reader), carry one
  angle per joint (6 names and 6 positions on the Kinova), the locked joints after the others
  at their locked positions and at rest (as ``simulated_plant`` publishes them), and start at
  the file's ``initial_position_rad``;
- the rebuilt series (q, qdot, command) equal the simulation's to 1e-12, also from a copy whose
  ``joint_states`` list the joints shuffled and with a joint the model does not have (a real
  robot's driver), and the report's ``metrics.json`` equals ``compute_metrics`` of the
  simulation (the rule of test/nodes/test_node_recording.py).

Cost: two runs of 0.2 s simulated (51 control ticks each), about 5 s in all.
"""

from __future__ import annotations

import importlib.metadata
import json
import math
from pathlib import Path
import xml.etree.ElementTree as ET

from metrics_helpers import assert_same_metrics
import numpy as np
import pytest
from recording_helpers import recording_copy
from rosbags.highlevel import AnyReader
import yaml

from collidability_ros.cli.report import main as report_main
from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.simulation.metrics import compute_metrics
from collidability_ros.evaluation.judge import angles_of
from collidability_ros.recording import deserialize, read_recording
from collidability_ros.recording.rebuild import run_result_from_recording
from collidability_ros.recording.schemas import jazzy_typestore
from collidability_ros.recording.sim_bag import record_simulation

CONFIG = Path(__file__).resolve().parents[2] / 'config'
DURATION_S = 0.2

# Per setup: the URDF inside example-robot-data, the joints the setup locks (name to value),
# the continuous joints.
ROBOTS = {
    'panda_kinematic': (
        'panda_description/urdf/panda.urdf',
        {'panda_finger_joint1': 0.0, 'panda_finger_joint2': 0.0},
        set(),
    ),
    'kinova_kinematic': (
        'kinova_description/robots/kinova.urdf',
        {},
        {'j2s6s200_joint_1', 'j2s6s200_joint_4', 'j2s6s200_joint_6'},
    ),
}


def _urdf_joints(setup: str) -> dict[str, str]:
    """The URDF's moving joints, name to type, in file order (parsed here, not by Pinocchio)."""
    share = importlib.metadata.distribution('example-robot-data').locate_file('cmeel.prefix/share')
    root = ET.parse(Path(str(share)) / 'example-robot-data' / 'robots' / ROBOTS[setup][0])
    joints = root.getroot().findall('joint')  # <transmission> also holds <joint> elements
    return {j.get('name'): j.get('type') for j in joints if j.get('type') != 'fixed'}


def _joint_states(path: Path) -> list:
    """Every ``/joint_states`` message of the file, deserialised by rosbags' AnyReader."""
    with AnyReader([path]) as reader:
        connections = [c for c in reader.connections if c.topic == '/joint_states']
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections)]


def _copy_with_driver_joint_states(src: Path, dst: Path) -> None:
    """``src`` with its joint_states as another driver sends them.

    The names in reverse order, and first a joint the model does not have.
    """
    store = jazzy_typestore()
    with recording_copy(src, dst) as out:
        for r in read_recording(src):
            data = r.data
            if r.topic == '/joint_states':
                msg = deserialize(r)
                msg.name = ['other_arm_joint', *reversed(msg.name)]
                for field in ('position', 'velocity', 'effort'):
                    values = list(getattr(msg, field))
                    if values:
                        setattr(msg, field, np.array([7.0, *reversed(values)]))
                data = bytes(store.serialize_cdr(msg, r.type_name))
            out.write(r.topic, r.type_name, data, r.log_time_ns, r.publish_time_ns, r.qos)


@pytest.fixture(scope='module', params=tuple(ROBOTS))
def recorded(request, tmp_path_factory):
    """(setup, scenario, in-process result, its recording) of a short run."""
    setup = request.param
    scenario = load_scenario(CONFIG / f'{setup}.yaml')
    path = tmp_path_factory.mktemp('real_arm') / f'{setup}.mcap'
    result = record_simulation(scenario, path, duration_s=DURATION_S)
    return setup, scenario, result, path


@pytest.fixture(scope='module')
def rebuilt(recorded):
    """The run rebuilt from its recording."""
    return run_result_from_recording(recorded[3])


def _free_joints(setup: str) -> list[str]:
    locked = ROBOTS[setup][1]
    return [name for name in _urdf_joints(setup) if name not in locked]


def test_the_run_moves_the_urdfs_joints_minus_the_locked_ones(recorded, rebuilt):
    setup, _, sim, _ = recorded
    free = _free_joints(setup)
    assert len(free) == (7 if setup.startswith('panda') else 6)
    assert sorted(sim.info.joint_names) == sorted(free)
    assert rebuilt.info.joint_names == sim.info.joint_names
    assert rebuilt.q.shape == sim.q.shape and rebuilt.qdot.shape == (sim.ticks, len(free))


def test_joint_states_carry_one_angle_per_joint_and_the_locked_joints_at_rest(recorded):
    setup, _, sim, path = recorded
    _, locked, continuous = ROBOTS[setup]
    names = list(sim.info.joint_names)
    n = len(names)
    states = _joint_states(path)
    assert len(states) == sim.ticks
    document = yaml.safe_load((CONFIG / f'{setup}.yaml').read_text())
    initial = document['simulated_plant']['ros__parameters']['initial_position_rad']
    kinds = _urdf_joints(setup)
    assert {name for name in names if kinds[name] == 'continuous'} == continuous
    expected = angles_of(sim.q, [name in continuous for name in names])
    for k, msg in enumerate(states):
        assert list(msg.name) == [*names, *locked]
        assert len(msg.position) == len(msg.velocity) == len(msg.effort) == n + len(locked)
        np.testing.assert_allclose(msg.position[:n], expected[k], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(msg.position[n:], list(locked.values()))
        np.testing.assert_array_equal(msg.velocity[n:], np.zeros(len(locked)))
    # The file's own start (one angle per joint, joints in URDF order), not our conversion.
    start = dict(zip(names, states[0].position, strict=False))
    order = [name for name in kinds if name not in locked]
    np.testing.assert_allclose([start[name] for name in order], initial, rtol=0, atol=1e-12)


@pytest.mark.parametrize('copy', [False, True], ids=['as_recorded', 'driver_order'])
def test_rebuilt_series_equal_the_simulation(recorded, rebuilt, copy, tmp_path):
    _, _, sim, path = recorded
    if copy:
        shuffled = tmp_path / 'driver.mcap'
        _copy_with_driver_joint_states(path, shuffled)
        rebuilt = run_result_from_recording(shuffled)
    assert rebuilt.info == sim.info and rebuilt.ticks == sim.ticks
    for name in ('t_s', 'q', 'qdot', 'command', 'tau', 'x_e', 'x_d', 'task_scale'):
        expected, got = np.asarray(getattr(sim, name)), np.asarray(getattr(rebuilt, name))
        assert got.shape == expected.shape, name
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12, err_msg=name)


def test_report_of_the_recording_has_the_metrics_of_the_simulation(recorded, tmp_path):
    _, _, sim, path = recorded
    assert report_main([str(path), '--out', str(tmp_path), '--quiet', '--no-animation']) == 0
    written = json.loads((tmp_path / 'metrics.json').read_text())
    expected = compute_metrics(sim).as_dict()
    # The real-geometry metrics are there and finite (the point of a real arm's report).
    for key in ('min_clearance_m', 'min_self_clearance_m', 'min_plane_clearance_m'):
        assert math.isfinite(expected[key]), key
    assert_same_metrics(written, expected)
