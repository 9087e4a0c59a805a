"""End to end over DDS, realtime: Servo-style goals drive the Panda past a moving sphere.

Plant on ``command_in.type: float64_multi_array`` (as a ros2_control forward velocity
controller), controller on ``command_in.type: pose``, ``target_sequencer`` sending goals on
arrival, tracker with the Panda file's crossing sphere (started last, so it crosses while the
arm moves). Judged with independent code (evaluation/judge.py: the URDF's collision
meshes with pinocchio + coal, the URDF's limits) against the sphere the parameter file moves
(not the tracker's markers): every goal reached, no collision, no joint position or velocity
limit crossed; and, as a negative control, the same goals without a measure hit the sphere.
No timing is asserted.
"""

import numpy as np
import pinocchio as pin
import pytest
from system_helpers import CONFIG_DIR, NodeProc, Observer, system_domain
import yaml

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.evaluation.judge import Judge, example_robot_data_share
from collidability_ros.runtime.msgs import Int8, JointState, MarkerArray

PANDA = CONFIG_DIR / 'panda_kinematic.yaml'
TOLERANCE_M = 0.01
#: Goals relative to the start of the hand [m]: towards the sphere's side, down, across.
OFFSETS = ([0.0, 0.12, 0.0], [0.05, 0.12, -0.08], [0.0, -0.1, -0.05])


def _start_p_WE() -> np.ndarray:
    plant = load_scenario(PANDA).plant
    data = plant.robot.create_data()
    pin.framesForwardKinematics(plant.robot.model, data, plant.q0)
    return data.oMf[plant.robot.ee_frame_id].translation.copy()


def _stamp_ns(stamp) -> int:
    return stamp.sec * 10**9 + stamp.nanosec


def _file_sphere() -> tuple[np.ndarray, np.ndarray, float]:
    """The crossing sphere as the parameter file states it: (p0 [m], v [m/s], radius [m])."""
    document = yaml.safe_load(PANDA.read_text())
    obstacles = document['obstacle_tracker']['ros__parameters']['obstacles']
    (name,) = obstacles['names']
    o = obstacles[name]
    return np.array(o['position_m'], float), np.array(o['velocity_m_s'], float), o['radius_m']


def _tracker_start_ns(markers: list, p0: np.ndarray, v: np.ndarray) -> int:
    """The tracker's time origin t0 [ns]: its first state, stamped t, is at p0 + v (t - t0).

    One number from the tracker's output (when it started its clock); every position the test
    judges against then comes from the parameter file's uniform motion.
    """
    first = min(markers, key=lambda msg: _stamp_ns(msg.markers[0].header.stamp))
    marker = next(m for m in first.markers if m.ns == 'obstacles')
    p = np.array([marker.pose.position.x, marker.pose.position.y, marker.pose.position.z])
    elapsed_s = float((p - p0) @ v / (v @ v))
    return _stamp_ns(marker.header.stamp) - int(round(elapsed_s * 1e9))


# The sphere has crossed the arm's side once below this y [m] (it comes in from y = 0.6 m).
CROSSED_Y_M = -0.3


def _servo_run(tmp_path, measure: str, until_s: float | None = None):
    """Plant, controller (``measure``), sequencer, then tracker, over DDS in realtime.

    Records until the sequencer has finished, or (``until_s``) until the tracker has run that
    long. Returns (sequencer, joint states, obstacle markers, controller status messages).
    """
    start = _start_p_WE()
    names = [f'g{i}' for i in range(len(OFFSETS))]
    targets = {'names': names}
    for name, off in zip(names, OFFSETS, strict=True):
        targets[name] = {'position_m': (start + off).tolist()}
    sequencer_file = tmp_path / f'targets_{measure}.yaml'
    sequencer_file.write_text(
        yaml.safe_dump(
            {
                'target_sequencer': {
                    'ros__parameters': {
                        'robot': {'urdf': 'panda', 'ellipsoids': {'fit': 'joints'}},
                        'targets': targets,
                        'tolerance_m': TOLERANCE_M,
                        'exit_when_done': True,
                    }
                }
            }
        )
    )
    domain = system_domain()
    observer = Observer(domain)
    states = observer.record(JointState, 'joint_states')
    markers = observer.record(MarkerArray, 'obstacles')
    status = observer.record(Int8, 'redundancy_controller/status')
    rt = ('--params-file', PANDA, '-p', 'timing.mode:=realtime')
    forward = ('-p', 'command_in.type:=float64_multi_array')
    forward += ('-p', 'command_in.topic:=forward_velocity_controller/commands')
    out = ('-p', 'command_out.type:=float64_multi_array')
    out += ('-p', 'command_out.topic:=forward_velocity_controller/commands')
    procs = []
    try:
        procs.append(
            NodeProc(
                'simulated_plant',
                domain,
                *rt,
                *forward,
                '-p',
                'duration_s:=0.0',
                '-p',
                'joint_state_rate_hz:=250.0',
            )
        )
        controller = NodeProc(
            'redundancy_controller',
            domain,
            *rt,
            *out,
            '-p',
            'command_in.type:=pose',
            '-p',
            'control_rate_hz:=250.0',
            '-p',
            f'measure:={measure}',
            # The measure's own avoidance, as Servo's commands meet it: the file's safety filter
            # off (it would keep even 'none' clear: test/closed_loop/test_shipped_setups.py).
            '-p',
            'safety.enabled:=false',
        )
        procs.append(controller)
        controller.wait_line('law,', 300.0)
        sequencer = NodeProc('target_sequencer', domain, '--params-file', sequencer_file)
        procs.append(sequencer)
        sequencer.wait_line(f'target {names[0]}', 120.0)
        procs.append(NodeProc('obstacle_tracker', domain, '--params-file', PANDA))
        p0, v, _ = _file_sphere()

        def tracker_time_s() -> float:
            if not markers or not states:
                return -1.0
            t0 = _tracker_start_ns(markers, p0, v)
            return (_stamp_ns(states[-1].header.stamp) - t0) * 1e-9

        if until_s is None:
            observer.spin_until(
                lambda: sequencer.proc.poll() is not None, 300.0, 'the sequencer to finish'
            )
            assert sequencer.wait() == 0, sequencer.text
            # Record on until the sphere has crossed the arm's side (the goals may be reached
            # before it has).
            crossing_s = (CROSSED_Y_M - p0[1]) / v[1]
            observer.spin_until(lambda: tracker_time_s() > crossing_s, 60.0, 'the crossing')
        else:
            observer.spin_until(
                lambda: tracker_time_s() > until_s, 300.0, f'{until_s} s of the tracker'
            )
    finally:
        for proc in procs:
            proc.kill()
        observer.close()
    return sequencer, states, markers, status


def _judge() -> Judge:
    root = example_robot_data_share() / 'example-robot-data' / 'robots'
    return Judge(
        root / 'panda_description/urdf/panda.urdf',
        root / 'panda_description/srdf/panda.srdf',
        [example_robot_data_share()],
        {'panda_finger_joint1': 0.0, 'panda_finger_joint2': 0.0},
    )


def _closest(judge: Judge, states: list, markers: list) -> float:
    """Smallest mesh clearance [m] to the file's sphere at every 5th state after t0."""
    p0, v, radius = _file_sphere()
    t0 = _tracker_start_ns(markers, p0, v)
    closest = np.inf
    for msg in states[::5]:
        t_ns = _stamp_ns(msg.header.stamp)
        if t_ns < t0:
            continue
        angles = dict(zip(msg.name, msg.position, strict=True))
        centre = p0 + v * (t_ns - t0) * 1e-9
        closest = min(closest, judge.sphere_clearances(angles, [centre], [radius]).min())
    return float(closest)


def test_goals_reached_past_a_moving_sphere_without_collision_or_limit(tmp_path):
    """Every goal reached, no limit crossed, clear of the sphere the parameter file moves.

    The sphere the judge measures against is the file's uniform motion (position_m,
    velocity_m_s, radius_m), from the tracker's start; the tracker's markers must agree with
    it, but are not what the clearance is taken to.
    """
    sequencer, states, markers, status = _servo_run(tmp_path, 'collidability')
    text = sequencer.text
    assert 'all targets reached' in text
    for name in (f'g{i}' for i in range(len(OFFSETS))):
        assert f'reached {name}' in text, text
    assert status, 'no ~/status received'
    assert markers, 'no obstacles recorded'
    judge = _judge()
    p0, v, radius = _file_sphere()
    t0 = _tracker_start_ns(markers, p0, v)
    for msg in markers:  # the tracker publishes the file's motion
        (marker,) = (m for m in msg.markers if m.ns == 'obstacles')
        p = np.array([marker.pose.position.x, marker.pose.position.y, marker.pose.position.z])
        expected = p0 + v * (_stamp_ns(marker.header.stamp) - t0) * 1e-9
        np.testing.assert_allclose(p, expected, atol=1e-6)
        assert marker.scale.x == pytest.approx(2 * radius)
    for msg in states[::5]:
        angles = dict(zip(msg.name, msg.position, strict=True))
        # As a robot's driver: every joint, the locked fingers too, at their locked position.
        assert angles['panda_finger_joint1'] == angles['panda_finger_joint2'] == 0.0, msg.name
        for name, value in angles.items():
            lim = judge.limits[name]
            assert lim.lower - 1e-9 <= value <= lim.upper + 1e-9, (name, value)
        for name, vel in zip(msg.name, msg.velocity, strict=True):
            assert abs(vel) <= judge.limits[name].velocity + 1e-9, (name, vel)
    # The sphere has crossed the arm's side (y from 0.6 m to below -0.3 m) while recorded.
    last = p0 + v * (_stamp_ns(states[-1].header.stamp) - t0) * 1e-9
    assert last[1] < CROSSED_Y_M, last
    closest = _closest(judge, states, markers)
    print(f'closest clearance on the meshes {closest:.4f} m over {len(states)} states')
    assert closest > 0.0, f'collision: clearance {closest:.4f} m'


def test_without_a_measure_the_same_goals_run_into_the_sphere(tmp_path):
    """Negative control: measure 'none', the same goals and sphere: the meshes are hit.

    Recorded until the sphere has passed the arm (4 s of the tracker: y from 0.6 m to -0.6 m).
    """
    _, states, markers, _ = _servo_run(tmp_path, 'none', until_s=4.0)
    closest = _closest(_judge(), states, markers)
    print(f'without a measure: closest clearance on the meshes {closest:.4f} m')
    assert closest < 0.0, f'no contact without a measure: clearance {closest:.4f} m'
