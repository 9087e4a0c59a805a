"""End to end over DDS, realtime: Servo-style goals drive the Panda past a moving sphere.

Plant on ``command_in.type: float64_multi_array`` (as a ros2_control forward velocity
controller), controller on ``command_in.type: pose``, ``target_sequencer`` sending goals on
arrival, tracker with the Panda file's crossing sphere (started last, so it crosses while the
arm moves). Judged with independent code (test/closed_loop/judge.py: the URDF's collision
meshes with pinocchio + coal, the URDF's limits): every goal reached, no collision, no joint
position or velocity limit crossed. No timing is asserted.
"""

from pathlib import Path
import sys

import numpy as np
import pinocchio as pin
from system_helpers import CONFIG_DIR, NodeProc, Observer, system_domain
import yaml

from collidability_ros.core.config import load_scenario
from collidability_ros.runtime.msgs import Int8, JointState, MarkerArray

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'closed_loop'))
from judge import Judge, example_robot_data_share  # noqa: E402

PANDA = CONFIG_DIR / 'panda_kinematic.yaml'
TOLERANCE_M = 0.01
#: Goals relative to the start of the hand [m]: towards the sphere's side, down, across.
OFFSETS = ([0.0, 0.12, 0.0], [0.05, 0.12, -0.08], [0.0, -0.1, -0.05])


def _start_p_WE() -> np.ndarray:
    plant = load_scenario(PANDA).plant
    data = plant.robot.create_data()
    pin.framesForwardKinematics(plant.robot.model, data, plant.q0)
    return data.oMf[plant.robot.ee_frame_id].translation.copy()


def _spheres_at(markers: list, t_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """Centres and radii at ``t_ns`` from the last MarkerArray stamped before it (uniform)."""
    best = None
    for msg in markers:
        stamp = msg.markers[0].header.stamp
        s_ns = stamp.sec * 10**9 + stamp.nanosec
        if s_ns <= t_ns and (best is None or s_ns > best[0]):
            best = (s_ns, msg)
    if best is None:
        return np.zeros((0, 3)), np.zeros(0)
    s_ns, msg = best
    centres, radii, vel = {}, {}, {}
    for m in msg.markers:
        if m.ns == 'obstacles':
            centres[m.id] = np.array([m.pose.position.x, m.pose.position.y, m.pose.position.z])
            radii[m.id] = m.scale.x / 2.0
        elif m.ns == 'obstacle_velocities':
            a, b = m.points
            vel[m.id] = np.array([b.x - a.x, b.y - a.y, b.z - a.z])  # 1 s arrow
    dt = (t_ns - s_ns) * 1e-9
    ids = sorted(centres)
    return (
        np.array([centres[i] + vel.get(i, 0.0) * dt for i in ids]),
        np.array([radii[i] for i in ids]),
    )


def test_goals_reached_past_a_moving_sphere_without_collision_or_limit(tmp_path):
    start = _start_p_WE()
    names = [f'g{i}' for i in range(len(OFFSETS))]
    targets = {'names': names}
    for name, off in zip(names, OFFSETS, strict=True):
        targets[name] = {'position_m': (start + off).tolist()}
    sequencer_file = tmp_path / 'targets.yaml'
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
        )
        procs.append(controller)
        controller.wait_line('law,', 300.0)
        sequencer = NodeProc('target_sequencer', domain, '--params-file', sequencer_file)
        procs.append(sequencer)
        sequencer.wait_line(f'target {names[0]}', 120.0)
        procs.append(NodeProc('obstacle_tracker', domain, '--params-file', PANDA))
        observer.spin_until(
            lambda: sequencer.proc.poll() is not None, 300.0, 'the sequencer to finish'
        )
        assert sequencer.wait() == 0, sequencer.text
    finally:
        for proc in procs:
            proc.kill()
        observer.close()
    text = sequencer.text
    assert 'all targets reached' in text
    for name in names:
        assert f'reached {name}' in text, text
    assert status, 'no ~/status received'

    root = example_robot_data_share() / 'example-robot-data' / 'robots'
    judge = Judge(
        root / 'panda_description/urdf/panda.urdf',
        root / 'panda_description/srdf/panda.srdf',
        [example_robot_data_share()],
        {'panda_finger_joint1': 0.0, 'panda_finger_joint2': 0.0},
    )
    assert markers, 'no obstacles recorded'
    closest = np.inf
    for msg in states[::5]:
        t_ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        angles = dict(zip(msg.name, msg.position, strict=True))
        # As a robot's driver: every joint, the locked fingers too, at their locked position.
        assert angles['panda_finger_joint1'] == angles['panda_finger_joint2'] == 0.0, msg.name
        for name, value in angles.items():
            lim = judge.limits[name]
            assert lim.lower - 1e-9 <= value <= lim.upper + 1e-9, (name, value)
        for name, v in zip(msg.name, msg.velocity, strict=True):
            assert abs(v) <= judge.limits[name].velocity + 1e-9, (name, v)
        centres, radii = _spheres_at(markers, t_ns)
        if len(radii):
            closest = min(closest, judge.sphere_clearances(angles, centres, radii).min())
    print(f'closest clearance on the meshes {closest:.4f} m over {len(states)} states')
    assert closest > 0.0, f'collision: clearance {closest:.4f} m'
