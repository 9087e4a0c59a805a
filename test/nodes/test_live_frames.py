"""Frames and the angular part of live commands (the controller's LiveInput, in process).

On the Panda model with one extra frame fixed to the world and tilted (a base mounted on a
wall): a twist or goal in that frame is rotated (and a goal moved) into world by its placement;
the Panda's root link ``panda_link0`` and the end-effector frame are accepted, any other frame
is warned about and ignored; with ``task.orientation: false`` the angular part is dropped with a
single warning; with it on, the desired orientation starts at the arm's at the first step.
"""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.commands.live_command import LiveLimits, LiveTrajectory
from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.messages.conversions import time_msg
from collidability_ros.nodes.live_input import LiveInput
from collidability_ros.runtime.msgs import PoseStamped, TwistStamped

PANDA = Path(__file__).resolve().parents[2] / 'config' / 'panda_kinematic.yaml'
DT = 1e-3
#: The tilted frame: turned 90 deg about world x, 0.2 m up.
M_WT = pin.SE3(pin.exp3(np.array([np.pi / 2, 0.0, 0.0])), np.array([0.0, 0.0, 0.2]))


class FakeNode:
    """What LiveInput uses of a node: subscriptions (kept by topic), publishers, a logger."""

    def __init__(self):
        self.callbacks, self.warnings = {}, []
        self.logger = SimpleNamespace(warning=self.warnings.append, info=lambda text: None)

    def create_subscription(self, msg_type, topic, callback, qos):
        self.callbacks[topic] = callback

    def create_publisher(self, msg_type, topic, qos):
        return SimpleNamespace(publish=lambda msg: None)

    def get_logger(self):
        return self.logger


@pytest.fixture(scope='module')
def panda():
    robot = load_scenario(PANDA).controller.robot
    model = pin.Model(robot.model)
    model.addFrame(pin.Frame('wall_mount', 0, 0, M_WT, pin.FrameType.OP_FRAME))
    q = pin.neutral(model) + 0.1
    arm = SimpleNamespace(
        model=model, ee_frame=robot.ee_frame, ee_frame_id=model.getFrameId(robot.ee_frame)
    )
    return arm, q


def _live(panda, orientation=True, kind='twist'):
    arm, q = panda
    node = FakeNode()
    limits = LiveLimits(max_acceleration_m_s2=100.0)  # full speed within a few periods
    traj = LiveTrajectory(limits, DT)
    live = LiveInput(node, traj, kind, arm, lambda: 0, lambda: q, orientation)
    live.before_step()  # the first step: the start orientation is the arm's
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, q)
    traj.build(data.oMf[arm.ee_frame_id].translation)
    return node, traj, data.oMf[arm.ee_frame_id].copy()


def _twist(frame, v, w) -> TwistStamped:
    msg = TwistStamped()
    msg.header.stamp, msg.header.frame_id = time_msg(10**6), frame  # 1 ms after the epoch
    t = msg.twist
    t.linear.x, t.linear.y, t.linear.z = v
    t.angular.x, t.angular.y, t.angular.z = w
    return msg


def _run(traj, steps=20):
    for k in range(steps):
        traj.sample(k * DT)


V, W = (0.1, 0.0, 0.05), (0.0, 0.0, 0.5)


def test_a_twist_in_a_frame_fixed_to_the_world_is_rotated_into_world(panda):
    node, traj, M0 = _live(panda)
    np.testing.assert_array_equal(traj.R_WE_d, M0.rotation)  # anchored at the arm's
    node.callbacks['~/delta_twist_cmds'](_twist('wall_mount', V, W))
    _run(traj)
    np.testing.assert_allclose(traj.motion.v, M_WT.rotation @ V, atol=1e-12)
    np.testing.assert_allclose(traj.omega_WE_d, M_WT.rotation @ W, atol=1e-12)
    turned = pin.log3(traj.R_WE_d @ M0.rotation.T)
    assert np.linalg.norm(np.cross(turned, M_WT.rotation @ W)) < 1e-9  # about R_WT w
    assert turned @ (M_WT.rotation @ W) > 0.0
    assert not node.warnings


def test_the_root_link_and_the_end_effector_frame_are_accepted(panda):
    node, traj, M0 = _live(panda)
    node.callbacks['~/delta_twist_cmds'](_twist('panda_link0', V, W))  # world's orientation
    _run(traj)
    np.testing.assert_allclose(traj.motion.v, V, atol=1e-12)
    node, traj, M0 = _live(panda)
    node.callbacks['~/delta_twist_cmds'](_twist(panda[0].ee_frame, V, W))
    _run(traj)
    np.testing.assert_allclose(traj.motion.v, M0.rotation @ V, atol=1e-12)
    np.testing.assert_allclose(traj.omega_WE_d, M0.rotation @ W, atol=1e-12)
    assert not node.warnings


def test_another_frame_is_warned_about_and_ignored(panda):
    node, traj, _ = _live(panda)
    node.callbacks['~/delta_twist_cmds'](_twist('camera_link', V, W))
    _run(traj)
    assert traj.motion.mode == 'hold' and not np.any(traj.motion.v)
    assert len(node.warnings) == 1 and "'camera_link'" in node.warnings[0]
    assert 'panda_link0' in node.warnings[0]  # the frames that would do


def test_without_the_orientation_task_the_angular_part_is_ignored_with_one_warning(panda):
    node, traj, _ = _live(panda, orientation=False)
    assert traj.R_WE_d is None  # no orientation kept
    for _ in range(3):
        node.callbacks['~/delta_twist_cmds'](_twist('world', V, W))
    _run(traj)
    np.testing.assert_allclose(traj.motion.v, V, atol=1e-12)  # the linear part is used
    np.testing.assert_array_equal(traj.omega_WE_d, np.zeros(3))
    angular = [w for w in node.warnings if 'angular' in w]
    assert len(angular) == 1 and 'task.orientation' in angular[0]


def test_a_goal_in_a_frame_fixed_to_the_world_is_moved_into_world(panda):
    node, traj, _ = _live(panda, kind='pose')
    p_T, R_TE = np.array([0.3, 0.1, 0.4]), pin.exp3(np.array([0.0, 0.3, 0.0]))
    msg = PoseStamped()
    msg.header.frame_id = 'wall_mount'
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = p_T
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in pin.Quaternion(R_TE).coeffs())
    node.callbacks['~/pose_target_cmds'](msg)
    np.testing.assert_allclose(traj.motion.goal, M_WT.act(p_T), atol=1e-12)
    np.testing.assert_allclose(traj.R_WE_d, M_WT.rotation @ R_TE, atol=1e-12)


def test_a_goal_sent_before_the_first_step_is_applied_once_anchored(panda):
    """The controller's warm-up step anchors the trajectory; the first real step anchors anew."""
    arm, q = panda
    node, traj = FakeNode(), LiveTrajectory(LiveLimits(), DT)
    traj.build(np.zeros(3))  # the warm-up step, elsewhere
    epoch = [None]
    live = LiveInput(node, traj, 'pose', arm, lambda: epoch[0], lambda: q, True)
    assert traj.motion is None
    msg = PoseStamped()
    msg.header.frame_id = 'world'
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = goal = (0.4, 0.0, 0.5)
    node.callbacks['~/pose_target_cmds'](msg)  # before the first state: kept
    epoch[0] = 0  # the first step: the node sets the epoch, then the controller anchors
    live.before_step()
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, q)
    traj.build(data.oMf[arm.ee_frame_id].translation)
    np.testing.assert_array_equal(traj.R_WE_d, data.oMf[arm.ee_frame_id].rotation)
    live.before_step()  # the second step: the kept goal applies to the real motion
    np.testing.assert_array_equal(traj.motion.goal, goal)
    assert traj.motion.mode == 'pose'
