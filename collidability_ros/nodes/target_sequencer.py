"""``target_sequencer``: a list of end-effector goals on ``pose_target_cmds``.

Parameters (:data:`~collidability_ros.core.config.params.SEQUENCER`): ``targets.names`` and per
goal ``targets.<name>.position_m``, ``targets.<name>.time_s`` (seconds since the first
``joint_states``; < 0: once the end effector is within ``tolerance_m`` of the previous goal)
and ``targets.<name>.orientation_xyzw`` (a unit quaternion in world; all zeros, the default:
the end effector's orientation at the first ``joint_states``, held), the robot description
(its end-effector frame judges arrival, on the position, from ``joint_states``).
Publishes each goal (geometry_msgs/PoseStamped) when it becomes current and re-sends it at
``republish_rate_hz``; logs ``reached <name>`` and, after the last, ``all targets reached``
(and exits 0 with ``exit_when_done``).
"""

from __future__ import annotations

import sys

import pinocchio as pin

from collidability_ros.core.config.params import SEQUENCER
from collidability_ros.core.config.sequence import (
    SequencerSettings,
    TargetSequence,
    sequencer_settings,
)
from collidability_ros.core.exceptions import InputError
from collidability_ros.messages import conversions as conv
from collidability_ros.nodes.common import LATEST, RunComplete, Warnings, input_kind, now_ns, run
from collidability_ros.nodes.parameters import load_settings
from collidability_ros.runtime import Node
from collidability_ros.runtime.msgs import JointState, PoseStamped

__all__ = ['TargetSequencer', 'main']


class TargetSequencer(Node):
    """See the module docstring."""

    def __init__(self):
        super().__init__(SEQUENCER.node)
        self.settings: SequencerSettings = load_settings(self, SEQUENCER, sequencer_settings)
        s = self.settings
        self._sequence = TargetSequence(list(s.targets), s.tolerance_m)
        self._order = conv.JointOrder(s.robot.joint_names, s.robot.model)
        self._data = s.robot.model.createData()
        self._start_ns: int | None = None
        self._reported = [False] * len(s.targets)
        self._finished = False
        self._warnings = Warnings(self.get_logger())
        self._pub = self.create_publisher(PoseStamped, s.topic, 10)
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, LATEST)
        self.create_timer(1.0 / s.republish_rate_hz, self._send)
        self.get_logger().info(f'{len(s.targets)} targets on {s.topic}')

    def _send(self) -> None:
        if self._start_ns is None:
            return
        goal = self._sequence.current
        msg = PoseStamped()
        msg.header.stamp = conv.time_msg(now_ns(self))
        msg.header.frame_id = self.settings.frame_id
        msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = goal.p_W
        o = msg.pose.orientation
        o.x, o.y, o.z, o.w = self._sequence.current_xyzw
        self._pub.publish(msg)

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            _, q, _ = conv.parse_joint_state(self._order, msg, None, 1.0)
        except InputError as err:
            self._warnings.warn(input_kind('js', err), f'ignoring joint_states: {err}')
            return
        robot, seq = self.settings.robot, self._sequence
        pin.framesForwardKinematics(robot.model, self._data, q)
        p_WE = self._data.oMf[robot.ee_frame_id].translation
        first = self._start_ns is None
        if first:
            self._start_ns = now_ns(self)
            R_WE = self._data.oMf[robot.ee_frame_id].rotation
            seq.hold_xyzw = tuple(float(x) for x in pin.Quaternion(R_WE).coeffs())  # x y z w
        changed = seq.update((now_ns(self) - self._start_ns) * 1e-9, p_WE)
        for i, reached in enumerate(seq.reached):
            if reached and not self._reported[i]:
                self._reported[i] = True
                self.get_logger().info(f'reached {seq.targets[i].name}')
        if first or changed:
            self.get_logger().info(f'target {seq.current.name} {list(seq.current.p_W)}')
            self._send()
        if seq.done:
            if not self._finished:
                self._finished = True
                self.get_logger().info('all targets reached')
            if self.settings.exit_when_done:
                raise RunComplete()


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM (or the last goal with ``exit_when_done``)."""
    return run(TargetSequencer, SEQUENCER.node, args)


if __name__ == '__main__':
    sys.exit(main())
