"""``target_sequencer`` over DDS: goals carry the held start orientation or their own.

The plant (Panda, no controller: the arm stays at its initial configuration) publishes
``joint_states``; the sequencer has a goal without an orientation and a timed one with
``orientation_xyzw`` given slightly off unit norm. The first goal's orientation is the hand's at
the first joint state (our own forward kinematics of the recorded state), not the world's
identity; the second is the given quaternion, normalised. No timing is asserted.
"""

import numpy as np
import pinocchio as pin
from system_helpers import CONFIG_DIR, NodeProc, Observer, system_domain
import yaml

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.runtime.msgs import JointState, PoseStamped

PANDA = CONFIG_DIR / 'panda_kinematic.yaml'
GIVEN_XYZW = [0.0, 0.0, 0.7072, 0.7070]  # norm 1 within 1e-3


def _R(o) -> np.ndarray:
    return pin.Quaternion(o.w, o.x, o.y, o.z).normalized().toRotationMatrix()


def test_goals_hold_the_start_orientation_or_send_their_own(tmp_path):
    robot = load_scenario(PANDA).plant.robot
    params = {
        'robot': {'urdf': 'panda', 'ellipsoids': {'fit': 'joints'}},
        'targets': {
            'names': ['hold', 'turned'],
            'hold': {'position_m': [0.3, 0.3, 0.3]},
            'turned': {
                'position_m': [0.3, -0.3, 0.3],
                'time_s': 0.5,
                'orientation_xyzw': GIVEN_XYZW,
            },
        },
        'republish_rate_hz': 20.0,
    }
    params_file = tmp_path / 'targets.yaml'
    params_file.write_text(yaml.safe_dump({'target_sequencer': {'ros__parameters': params}}))
    domain = system_domain()
    observer = Observer(domain)
    goals = observer.record(PoseStamped, 'redundancy_controller/pose_target_cmds')
    states = observer.record(JointState, 'joint_states')
    rt = ('--params-file', PANDA, '-p', 'timing.mode:=realtime', '-p', 'duration_s:=0.0')
    procs = [NodeProc('simulated_plant', domain, *rt)]
    try:
        observer.spin_until(lambda: states, 300.0, 'joint_states')
        procs.append(NodeProc('target_sequencer', domain, '--params-file', params_file))
        sequencer = procs[1]
        sequencer.wait_line('target turned', 120.0)
        observer.spin_until(
            lambda: any(g.pose.position.y < 0 for g in goals), 60.0, 'the turned goal'
        )
    finally:
        for proc in procs:
            proc.kill()
        observer.close()
    np.testing.assert_array_equal(states[0].position, states[-1].position)  # at rest
    q = pin.neutral(robot.model)
    for name, value in zip(states[-1].name, states[-1].position, strict=True):
        if robot.model.existJointName(name):
            q[robot.model.joints[robot.model.getJointId(name)].idx_q] = value
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, q)
    R_start = data.oMf[robot.ee_frame_id].rotation
    assert np.linalg.norm(pin.log3(R_start)) > 1.0  # the hand is far from the identity
    held = [g for g in goals if g.pose.position.y > 0]
    turned = [g for g in goals if g.pose.position.y < 0]
    assert held and turned
    for g in held:
        assert np.linalg.norm(pin.log3(_R(g.pose.orientation) @ R_start.T)) < 1e-6
    o = turned[0].pose.orientation
    np.testing.assert_allclose(
        [o.x, o.y, o.z, o.w], np.divide(GIVEN_XYZW, np.linalg.norm(GIVEN_XYZW)), atol=1e-12
    )
