"""The three node executables over DDS in lockstep on the paper scenarios.

One module-scoped run per paper file (2.0 s simulated: past the controller's 0.5 s obstacle
staleness bound, so obstacle states must keep arriving, and past the approach where an arm
with its measure gradient flipped collides, by 1.8 s; the dynamic one with a busy-waiting,
pinned controller) records every ``joint_states``, ``joint_command`` and ``ee_target`` in the
test process; the tests then check the lockstep protocol, equality with the in-process
simulator (``simulate()``, 1e-9 at every tick), tracking, bounds and clearance. A plain
Cyclone DDS reader (no code of ours) reads ``rt/joint_states`` with the ROS type name.
"""

from dataclasses import dataclass
import signal

from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
import numpy as np
import pinocchio as pin
import pytest
from system_helpers import (
    DYNAMIC,
    KINEMATIC,
    NodeProc,
    Observer,
    lockstep_stamps,
    stamp_ns,
    system_domain,
)

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.measures.conventional import clearances
from collidability_ros.core.simulation.simulator import simulate
from collidability_ros.runtime.msgs import JointState, PointStamped

DURATION_S = 2.0
CONFIGS = {'kinematic': KINEMATIC, 'dynamic': DYNAMIC}
#: The dynamic run's controller also busy-waits, pinned to one CPU: neither may change a result.
CONTROLLER_ARGS = {
    'kinematic': (),
    'dynamic': ('-p', 'timing.busy_wait:=true', '-p', 'timing.cpu:=0'),
}


@dataclass
class LockstepRun:
    """What one lockstep run of the three nodes produced."""

    path: object
    states: dict  # stamp [ns] -> JointState (re-publications collapse)
    commands: dict  # stamp [ns] -> JointState
    targets: dict  # stamp [ns] -> PointStamped
    exit_codes: dict
    outputs: dict


def run_lockstep(
    path, duration_s: float, *controller_args: str, plant_args: tuple[str, ...] = ()
) -> LockstepRun:
    """Start tracker, controller, plant in lockstep; record until the plant has finished."""
    domain = system_domain()
    observer = Observer(domain)
    states = observer.record(JointState, 'joint_states')
    commands = observer.record(JointState, 'joint_command')
    targets = observer.record(PointStamped, 'ee_target')
    sim = ('--params-file', path, '-p', 'use_sim_time:=true')
    plant_args = ('--params-file', path, '-p', f'duration_s:={duration_s}', *plant_args)
    procs = [
        NodeProc('obstacle_tracker', domain, *sim),
        NodeProc('redundancy_controller', domain, *sim, *controller_args),
        NodeProc('simulated_plant', domain, *plant_args),
    ]
    tracker, controller, plant = procs
    ticks = len(lockstep_stamps(duration_s))
    try:
        observer.spin_until(lambda: plant.proc.poll() is not None, 120.0, 'the plant to finish')
        observer.spin_until_stamps(['joint_states', 'joint_command', 'ee_target'], ticks)
        codes = {'simulated_plant': plant.wait()}
        codes['obstacle_tracker'] = tracker.signal(signal.SIGINT)
        codes['redundancy_controller'] = controller.signal(signal.SIGTERM)
    finally:
        for proc in procs:
            proc.kill()
        observer.close()
    return LockstepRun(
        path,
        {stamp_ns(m.header.stamp): m for m in states},
        {stamp_ns(m.header.stamp): m for m in commands},
        {stamp_ns(m.header.stamp): m for m in targets},
        codes,
        {p.name: p.text for p in procs},
    )


@pytest.fixture(scope='module')
def runs():
    """One lockstep run per paper file, and the simulator's result for the same duration."""
    out = {}
    for name, path in CONFIGS.items():
        scenario = load_scenario(path)
        run = run_lockstep(path, DURATION_S, *CONTROLLER_ARGS[name])
        out[name] = (run, scenario, simulate(scenario, DURATION_S))
    return out


@pytest.mark.parametrize('name', CONFIGS)
def test_every_node_exits_zero_and_every_tick_is_answered(runs, name):
    run, scenario, result = runs[name]
    assert run.exit_codes == dict.fromkeys(run.exit_codes, 0), run.outputs
    ticks = [round(t * 1e9) for t in result.t_s]
    assert sorted(run.states) == ticks
    assert sorted(run.commands) == ticks
    assert f'finished: {len(ticks)} ticks' in run.outputs['simulated_plant']
    field = 'velocity' if scenario.controller.controller.law == 'kinematic' else 'effort'
    joints = list(scenario.controller.robot.joint_names)
    for msg in run.commands.values():
        assert list(msg.name) == joints and len(getattr(msg, field)) == len(joints)


def test_a_bound_left_to_the_plant_is_warned_about(runs):
    # The paper files keep every bound in the controller: the plant never clips.
    for run, _, _ in runs.values():
        assert 'clipped the joint' not in run.outputs['simulated_plant']
    # A plant bound below the controller's: the plant clips, and says so (once a second).
    low = ('-p', 'velocity_limit_rad_s:=[0.01]')
    run = run_lockstep(CONFIGS['kinematic'], 0.05, plant_args=low)
    assert run.exit_codes == dict.fromkeys(run.exit_codes, 0), run.outputs
    warned = [
        line
        for line in run.outputs['simulated_plant'].splitlines()
        if 'clipped the joint velocity to its bound (velocity_limit_rad_s), ' in line
    ]
    assert len(warned) == 1 and '[WARN]' in warned[0], run.outputs['simulated_plant']


@pytest.mark.parametrize('name', CONFIGS)
def test_lockstep_equals_the_in_process_simulator(runs, name):
    run, _, result = runs[name]
    stamps = sorted(run.states)
    q = np.array([run.states[t].position for t in stamps])
    v = np.array([run.states[t].velocity for t in stamps])
    command = np.array(
        [run.commands[t].velocity or run.commands[t].effort for t in sorted(run.commands)]
    )
    np.testing.assert_allclose(q, result.q, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(v, result.qdot, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(command, result.command, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize('name', CONFIGS)
def test_tracking_bounds_and_clearance_from_received_states(runs, name):
    run, scenario, _ = runs[name]
    robot = scenario.plant.robot
    data = robot.create_data()
    obstacles = scenario.tracker.scripted
    limits = scenario.plant.plant
    errors, gaps = [], []
    for t_ns, msg in sorted(run.states.items()):
        q = np.array(msg.position)
        pin.framesForwardKinematics(robot.model, data, q)
        p_WE = data.oMf[robot.ee_frame_id].translation
        target = run.targets[t_ns].point
        errors.append(np.linalg.norm(p_WE - [target.x, target.y, target.z]))
        kin = robot.ellipsoid_kinematics(data, q)
        gaps.append(clearances(kin, obstacles.at(t_ns * 1e-9)).distance_m.min())
        # The plant enforces its bounds: the measured velocity and applied torque stay inside.
        assert np.all(np.abs(msg.velocity) <= np.array(limits.velocity_limit_rad_s) + 1e-12)
        if limits.mode == 'torque':
            assert np.all(np.abs(msg.effort) <= np.array(limits.torque_limit_nm) + 1e-9)
    # Measured: tracking 1.24e-4 m (kinematic) and 3.02e-4 m (dynamic), clearance 0.129 m and
    # 0.125 m (the start's); a flipped measure gradient collides by 1.5 s (kinematic) and 1.8 s.
    max_error_m = {'kinematic': 5e-4, 'dynamic': 1e-3}[name]
    assert max(errors) < max_error_m, f'end-effector tracking error {max(errors):.3e} m'
    assert min(gaps) > 0.1, f'closest link-obstacle clearance {min(gaps):.4f} m'
    law = scenario.controller.controller
    for msg in run.commands.values():
        if law.law == 'kinematic':
            assert np.all(np.abs(msg.velocity) <= law.kinematic.velocity_limit_rad_s[0] + 1e-9)
        else:
            assert np.all(np.abs(msg.effort) <= law.dynamic.torque_limit_nm[0] + 1e-9)


# -- wire compatibility: a plain Cyclone DDS reader, no code of ours ------------------------------


@dataclass
class Time_(IdlStruct, typename='builtin_interfaces::msg::dds_::Time_'):  # noqa: N801
    sec: int32
    nanosec: uint32


@dataclass
class Header_(IdlStruct, typename='std_msgs::msg::dds_::Header_'):  # noqa: N801
    stamp: Time_
    frame_id: str


@dataclass
class JointState_(IdlStruct, typename='sensor_msgs::msg::dds_::JointState_'):  # noqa: N801
    header: Header_
    name: sequence[str]
    position: sequence[float64]
    velocity: sequence[float64]
    effort: sequence[float64]


def test_plain_cyclone_reader_gets_the_plants_joint_states_and_sigterm_exits_zero():
    domain = system_domain()
    plant = NodeProc('simulated_plant', domain, '--params-file', KINEMATIC)
    try:
        participant = DomainParticipant(domain)
        topic = Topic(participant, 'rt/joint_states', JointState_)
        reader = DataReader(
            participant, topic, qos=Qos(Policy.Reliability.Reliable(0), Policy.History.KeepAll)
        )
        waitset = WaitSet(participant)
        waitset.attach(ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any))
        # The waiting plant re-publishes its first state every 50 ms: one arrives.
        assert waitset.wait(30 * 10**9) > 0, plant.text
        sample = reader.take(N=1)[0]
        assert topic.typename == 'sensor_msgs::msg::dds_::JointState_'
        assert sample.name == ['joint1', 'joint2', 'joint3', 'joint4']
        assert sample.header.stamp.sec == 0 and sample.header.stamp.nanosec == 0
        np.testing.assert_array_equal(sample.position, load_scenario(KINEMATIC).plant.q0)
        assert plant.signal(signal.SIGTERM) == 0, plant.text
    finally:
        plant.kill()
