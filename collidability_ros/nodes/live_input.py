"""Live end-effector commands of ``redundancy_controller`` with MoveIt Servo's names and types.

Topics (relative to the node, as Servo's defaults ``~/delta_twist_cmds``,
``~/pose_target_cmds``, ``~/status``; moveit/moveit2
moveit_ros/moveit_servo/config/servo_parameters.yaml):

- ``~/delta_twist_cmds`` (geometry_msgs/TwistStamped): end-effector velocity, linear and
  angular, in ``header.frame_id``: ``''`` or ``world``, any frame of the model fixed to the
  world (its parent joint is the universe joint: the URDF's root link such as ``panda_link0``
  or ``base_link``, rotated by that frame's constant orientation), or the end-effector frame
  (rotated with the latest measured orientation); any other frame is warned about and ignored.
  The angular part turns the desired orientation of the orientation task
  (``task.orientation: true``); with ``task.orientation: false`` it is ignored, with one
  warning the first time a twist carries one. A zero ``header.stamp`` means "now" (the
  arrival time).
- ``~/pose_target_cmds`` (geometry_msgs/PoseStamped): a goal in ``''``, ``world`` or a frame
  fixed to the world (as twists). Its orientation (when a non-zero quaternion) is the goal of
  the orientation task, taken at once; with ``task.orientation: false`` it is not used.
- ``~/switch_command_type`` (std_msgs/Int8, Servo's CommandType numbering: 1 twist, 2 pose):
  the topic form of Servo's ``~/switch_command_type`` service; another value is warned about
  and ignored.
- ``~/status`` (std_msgs/Int8, :data:`~collidability_ros.core.commands.live_command.STATUS`):
  published on change (reliable, transient local, so a late subscriber gets the current code).

The shaping itself (limits, staleness, the online path, the orientation) is the pure
:class:`~collidability_ros.core.commands.live_command.LiveTrajectory`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from collidability_ros.core.commands.live_command import (
    COMMAND_TYPE_POSE,
    COMMAND_TYPE_TWIST,
    STATUS_TEXT,
    LiveTrajectory,
    clamp_norm,
    fixed_frames,
)
from collidability_ros.messages.conversions import WORLD_FRAME, stamp_ns
from collidability_ros.nodes.common import Warnings, now_ns
from collidability_ros.runtime import DurabilityPolicy, Node, QoSProfile, ReliabilityPolicy
from collidability_ros.runtime.msgs import Int8, PoseStamped, TwistStamped

__all__ = ['LiveInput', 'STATUS_QOS']

#: ``~/status``: the latest code for late subscribers.
STATUS_QOS = QoSProfile(
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
_TYPES = {COMMAND_TYPE_TWIST: 'twist', COMMAND_TYPE_POSE: 'pose'}


class LiveInput:
    """Subscriptions of live commands feeding a :class:`LiveTrajectory`.

    Args:
        node: The controller node.
        trajectory: The live trajectory the controller samples.
        kind: Initial input type, ``'twist'`` or ``'pose'``.
        robot: The controller's robot model (end-effector frame).
        epoch_ns: Callable returning the control-time origin [ns] (None before the first state).
        latest_q: Callable returning the latest joint configuration (or None).
        orientation: The orientation task is on (``task.orientation``): angular twists turn
            the desired orientation, which starts at the arm's at the first step.
    """

    def __init__(
        self,
        node: Node,
        trajectory: LiveTrajectory,
        kind: str,
        robot,
        epoch_ns,
        latest_q,
        orientation: bool = False,
    ):
        self.trajectory = trajectory
        trajectory.reset()  # a warm-up step may have anchored it: the first real step does
        self.kind = kind
        self._orientation = orientation
        self._angular_warned = False
        identity = pin.SE3.Identity()
        #: Frames a command may be given in, with their placement in world.
        self._frames = {**fixed_frames(robot.model), '': identity, WORLD_FRAME: identity}
        self._node = node
        self._robot = robot
        self._data = robot.model.createData()
        self._epoch_ns = epoch_ns
        self._latest_q = latest_q
        self._warnings = Warnings(node.get_logger())
        self._pending: tuple | None = None
        self.status = None
        node.create_subscription(TwistStamped, '~/delta_twist_cmds', self._on_twist, 10)
        node.create_subscription(PoseStamped, '~/pose_target_cmds', self._on_pose, 10)
        node.create_subscription(Int8, '~/switch_command_type', self._on_switch, 10)
        self._status_pub = node.create_publisher(Int8, '~/status', STATUS_QOS)

    # -- inputs ----------------------------------------------------------------------------------

    def _on_switch(self, msg: Int8) -> None:
        kind = _TYPES.get(int(msg.data))
        if kind is None:
            self._warnings.warn('switch', f'~/switch_command_type {msg.data}: 1 twist or 2 pose')
            return
        self.kind = kind
        self._node.get_logger().info(f'command type switched to {kind}')

    def _wrong_type(self, topic: str) -> bool:
        if topic == self.kind:
            return False
        text = f'ignoring a {topic} command: the command type is {self.kind}'
        self._warnings.warn(f'type:{topic}', text)
        return True

    def _on_twist(self, msg: TwistStamped) -> None:
        if self._wrong_type('twist'):
            return
        frame, lin, ang = msg.header.frame_id, msg.twist.linear, msg.twist.angular
        v = np.array([lin.x, lin.y, lin.z], dtype=float)
        w = np.array([ang.x, ang.y, ang.z], dtype=float)
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(w))):
            self._warnings.warn('twist:nan', 'ignoring a delta_twist_cmds with NaN/Inf')
            return
        if frame == self._robot.ee_frame:
            q = self._latest_q()
            if q is None:
                return
            pin.framesForwardKinematics(self._robot.model, self._data, q)
            R_WF = self._data.oMf[self._robot.ee_frame_id].rotation
        elif frame in self._frames:
            R_WF = self._frames[frame].rotation
        else:
            self._warnings.warn(
                f'twist:frame:{frame}',
                f"ignoring delta_twist_cmds in frame '{frame}': expected '{WORLD_FRAME}' "
                f"(or ''), a frame fixed to the world ({', '.join(self._fixed_names)}) or the "
                f"end-effector frame '{self._robot.ee_frame}'",
            )
            return
        if np.any(w) and not self._orientation:
            if not self._angular_warned:
                self._angular_warned = True
                self._node.get_logger().warning(
                    'ignoring the angular part of delta_twist_cmds: task.orientation is false '
                    '(warned once)'
                )
            w = np.zeros(3)
        t_ns = stamp_ns(msg.header.stamp) or now_ns(self._node)
        self._apply(('twist', (R_WF @ v, R_WF @ w), t_ns))

    @property
    def _fixed_names(self) -> list[str]:
        return sorted(name for name in self._frames if name and name != WORLD_FRAME)

    def _on_pose(self, msg: PoseStamped) -> None:
        if self._wrong_type('pose'):
            return
        frame, p, o = msg.header.frame_id, msg.pose.position, msg.pose.orientation
        goal = np.array([p.x, p.y, p.z], dtype=float)
        quat = np.array([o.x, o.y, o.z, o.w], dtype=float)
        finite = np.all(np.isfinite(goal)) and np.all(np.isfinite(quat))
        if frame not in self._frames or not finite:
            self._warnings.warn(
                f'pose:frame:{frame}',
                f"ignoring pose_target_cmds in frame '{frame}' (expected '{WORLD_FRAME}', '' or "
                f'a frame fixed to the world: {", ".join(self._fixed_names)}) or with NaN/Inf',
            )
            return
        M_WF = self._frames[frame]
        R_WE = None
        if np.linalg.norm(quat) > 1e-9:
            quat /= np.linalg.norm(quat)
            R_FE = pin.Quaternion(quat[3], quat[0], quat[1], quat[2]).toRotationMatrix()
            R_WE = M_WF.rotation @ R_FE  # used by the orientation task only
        self._apply(('pose', (M_WF.act(goal), R_WE), 0))

    def _apply(self, command: tuple) -> None:
        motion, epoch = self.trajectory.motion, self._epoch_ns()
        if motion is None or epoch is None:
            self._pending = command  # before the first state: applied at the first step
            return
        kind, (x, y), t_ns = command
        if kind == 'twist':
            v = clamp_norm(x, self.trajectory.limits.max_speed_m_s)
            motion.set_twist(v, (t_ns - epoch) * 1e-9, y)
        else:
            motion.set_goal(x)
            if y is not None:
                motion.set_orientation(y)

    def before_step(self) -> None:
        """Before each step: the start orientation; a command that arrived before anchoring."""
        if self.trajectory.motion is None and self._orientation:
            q = self._latest_q()  # the state the step acts on: the controller's held one
            if q is not None:
                pin.framesForwardKinematics(self._robot.model, self._data, q)
                R_WE = self._data.oMf[self._robot.ee_frame_id].rotation
                self.trajectory.R_start = np.array(R_WE)
        if self._pending is not None and self.trajectory.motion is not None:
            command, self._pending = self._pending, None
            self._apply(command)

    # -- status ----------------------------------------------------------------------------------

    @property
    def stale(self) -> bool:
        """The live twist is stale (the motion is decelerating to rest)."""
        motion = self.trajectory.motion
        return bool(motion is not None and motion.stale)

    def publish_status(self, code: int) -> None:
        """Publish ``code`` on ``~/status`` if it changed."""
        if code != self.status:
            self.status = code
            self._status_pub.publish(Int8(data=code))
            if code:
                self._warnings.warn(f'status:{code}', f'status {code}: {STATUS_TEXT[code]}')
