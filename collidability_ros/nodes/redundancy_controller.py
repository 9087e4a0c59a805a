"""``redundancy_controller``: the bounded law with an obstacle measure, as a node.

Subscribes ``joint_states`` and ``obstacles``; publishes ``joint_command`` (velocity or effort,
stamped with the ``joint_states`` stamp it answers; message type, topic and joint order by
``command_out.*``: :mod:`.command_output`), ``ee_target``, ``~/telemetry`` (layout:
:mod:`collidability_ros.telemetry`), ``~/status`` and ``diagnostics``. With
``command_in.type`` ``twist`` or ``pose`` the desired end-effector motion comes live from
MoveIt Servo's topics (:mod:`.live_input`) instead of the scripted line.

- ``timing.mode: realtime``: a wall-clock timer at ``control_rate_hz`` runs the law on the
  latest joint state and obstacle state (latest message wins); its ticks are placed just
  after the plant's states usually arrive (:mod:`.control_timer`).
  Control time is counted from the first joint state the controller acts on, so the
  trajectory starts where the arm is.
- ``timing.mode: lockstep``: every ``joint_states`` is answered at once (an already answered
  stamp gets the same command again); control time is the stamp itself. Without an obstacle
  state the controller does not answer (the plant re-publishes until it does).

Obstacles are predicted to the control time from their stamped state and velocity. Malformed
input (NaN/Inf, wrong lengths, unknown or missing joints, empty arrays, future stamps) and
stale input (older than ``joint_state_timeout_s`` / ``obstacle_timeout_s``) are logged as a
throttled warning naming the problem, and the safe command (zero velocity, or gravity
compensation with damping) is published until valid input returns
(:mod:`collidability_ros.core.control.control_inputs`).
"""

from __future__ import annotations

from dataclasses import replace
import sys

from collidability_ros.core.commands.live_command import STATUS, LiveTrajectory
from collidability_ros.core.config.params import CONTROLLER
from collidability_ros.core.config.scenario import ControllerSettings, controller_settings
from collidability_ros.core.control.control_inputs import CONTROL, SAFE, ControlInputs, warm_up
from collidability_ros.core.control.controller import RedundancyController
from collidability_ros.core.exceptions import InputError
from collidability_ros.messages import conversions as conv
from collidability_ros.nodes.command_output import CommandOutput
from collidability_ros.nodes.common import LATEST, RELIABLE, Warnings, input_kind, now_ns, run
from collidability_ros.nodes.control_timer import ControlTimer
from collidability_ros.nodes.live_input import LiveInput
from collidability_ros.nodes.live_parameters import (
    CONTROLLER_TUNABLE,
    LiveParameters,
    build_controller_settings,
    retune_controller,
)
from collidability_ros.nodes.parameters import load_settings
from collidability_ros.runtime import Node, msgs

__all__ = ['RedundancyControllerNode', 'main']


class RedundancyControllerNode(Node):
    """See the module docstring; the input decisions are :class:`ControlInputs`'."""

    def __init__(self):
        super().__init__(CONTROLLER.node)
        self.settings: ControllerSettings = load_settings(
            self, CONTROLLER, controller_settings, CONTROLLER_TUNABLE
        )
        s = self.settings
        self._lockstep = s.timing_mode == 'lockstep'
        self._rate_hz = 1.0 / s.controller.control_period_s
        self._order = conv.JointOrder(s.robot.joint_names, s.robot.model)
        config, self._live = s.controller, None
        if s.command_in != 'scripted':
            live = LiveTrajectory(s.live, s.controller.control_period_s, s.live_smoothing_time_s)
            config = replace(config, trajectory=live)
        self._controller = RedundancyController(s.robot, config)
        if (err := warm_up(self._controller)) is not None:
            self.get_logger().debug(f'warm-up step failed ({err}); the first step will be slow')
        self._n_links = len(s.robot.ellipsoids)
        self._inputs = ControlInputs(self._lockstep, s.joint_state_timeout_s, s.obstacle_timeout_s)
        self._warnings = Warnings(self.get_logger())
        self._answered: tuple[int, msgs.JointState] | None = None
        self._acted_on: int | None = None

        self._out = CommandOutput(
            self, s.command_out, s.controller.law, s.robot, s.controller.control_period_s, RELIABLE
        )
        if s.command_in != 'scripted':
            epoch, q = (lambda: self._inputs.epoch_ns), (lambda: self._inputs.q)
            orientation = s.controller.orientation
            self._live = LiveInput(self, live, s.command_in, s.robot, epoch, q, orientation)
        self._target_pub = self.create_publisher(msgs.PointStamped, 'ee_target', RELIABLE)
        self._telemetry_pub = self.create_publisher(
            msgs.Float64MultiArray, '~/telemetry', RELIABLE
        )
        self._diag_pub = self.create_publisher(msgs.DiagnosticArray, 'diagnostics', 10)
        inputs = RELIABLE if self._lockstep else LATEST
        self.create_subscription(msgs.JointState, 'joint_states', self._on_joint_states, inputs)
        self.create_subscription(msgs.MarkerArray, 'obstacles', self._on_obstacles, inputs)
        # Realtime, trigger joint_states: answer each state on arrival; the timer then only
        # finds stale states (the latest one was already answered).
        self._on_arrival = not self._lockstep and s.trigger == 'joint_states'
        if not self._lockstep:
            self._timer = ControlTimer(self, self._rate_hz, self._on_timer, not self._on_arrival)
        self.create_timer(1.0 / s.diagnostics_rate_hz, self._publish_diagnostics)
        # live tuning (gains, weights, safety margins, shaping bounds, timeouts)
        self._tuning = LiveParameters(
            self, CONTROLLER, s, build_controller_settings, CONTROLLER_TUNABLE
        )
        self.get_logger().info(
            f'{s.controller.law} law, {s.controller.measure} measure, {s.timing_mode} at '
            f'{self._rate_hz:g} Hz'
        )

    def before_exit(self) -> None:
        """SIGINT/SIGTERM (called by :func:`.common.run`): zeros to a velocity interface."""
        self._out.before_exit(self._inputs.q)

    def _on_joint_states(self, msg: msgs.JointState) -> None:
        try:
            t_ns, q, v = conv.parse_joint_state(
                self._order, msg, now_ns(self), self.settings.joint_state_timeout_s
            )
        except InputError as err:
            self._problem('joint_states', f'malformed joint_states: {err}', input_kind('js', err))
            if self._lockstep:
                self._answer_safe(conv.stamp_ns(msg.header.stamp))
            return
        self._inputs.set_state(t_ns, q, v)
        if self._lockstep or self._on_arrival:
            self._answer(t_ns)
        else:  # the control timer starts once the first states have placed its ticks
            self._timer.add_state(t_ns, now_ns(self))

    def _on_obstacles(self, msg: msgs.MarkerArray) -> None:
        try:
            spheres = conv.markers_to_spheres(msg, now_ns(self), self.settings.obstacle_timeout_s)
        except InputError as err:
            self._problem('obstacles', f'malformed obstacles: {err}', input_kind('obs', err))
            spheres = None
        self._inputs.set_obstacles(spheres)

    def _problem(self, key: str, text: str | None = None, kind: str | None = None) -> None:
        """Record a problem (``text`` None: one the inputs recorded) and warn about it."""
        self._inputs.problems[key] = text = text or self._inputs.problems[key]
        self._warnings.warn(
            kind or key, f'{text}; publishing the safe command until valid input returns'
        )

    def _on_timer(self) -> None:
        if self._inputs.state is None:
            return
        t_ns = self._inputs.state[0]
        if self._inputs.check_state_age(now_ns(self)):
            self._problem('joint_states_stale')
            self._answer_safe(t_ns)
            return
        if t_ns != self._acted_on:
            self._timer.check(t_ns, now_ns(self))
        if t_ns != self._acted_on or self._inputs.problems:
            self._answer(t_ns)

    def _answer(self, t_ns: int) -> None:
        """Publish the command for the joint state stamped ``t_ns`` (the latest one)."""
        if (tuned := self._tuning.take()) is not None:  # a period boundary: swap them in
            self.settings = tuned
            retune_controller(self._controller, tuned, self._inputs, self._live)
        if self._answered is not None and self._answered[0] == t_ns and self._lockstep:
            self._out.publish(self._answered[1])
            return
        decision = self._inputs.decide(t_ns)
        if decision.problem is not None:
            self._problem(decision.problem)
        if decision.action == SAFE:
            self._answer_safe(t_ns)
        if decision.action != CONTROL:
            return
        if self._live is not None:
            self._live.before_step()
        step = self._inputs.control(self._controller, decision)
        if step is None:
            self._problem('control')
            self._answer_safe(t_ns)
            return
        cmd = self._out.send(t_ns, step.out.command, self._inputs.q)
        self._answered, self._acted_on = (t_ns, cmd), t_ns
        if self._live is not None:
            self._live.publish_status(step.status_code(self._live.stale))
        self._target_pub.publish(conv.ee_target_msg(step.out, t_ns))
        self._telemetry_pub.publish(conv.telemetry_msg(step.out, step.step_us, self._n_links))
        self._inputs.counts.stepped(step)

    def _answer_safe(self, t_ns: int) -> None:
        """Safe command (zero velocity / gravity compensation with damping), stamped ``t_ns``."""
        self._acted_on = t_ns
        command = self._inputs.safe_command(self._controller)
        if command is None:  # no joint state to compensate gravity at: the plant's watchdog holds
            return
        cmd = self._out.send(t_ns, command, self._inputs.q)
        self._answered = (t_ns, cmd)
        if self._live is not None:
            self._live.publish_status(STATUS['INVALID'])
        self._inputs.counts.safe()

    def _publish_diagnostics(self) -> None:
        counts = self._inputs.counts.take()
        level, message = self._inputs.status(counts['scaled'])
        law, measure = self.settings.controller.law, self.settings.controller.measure
        values = dict(counts, law=law, measure=measure, **self._tuning.diagnostics())
        if self._live is not None:
            values.update(command_type=self._live.kind, status=self._live.status)
        status = conv.diagnostic_status(
            f'{self.get_name()}: control', level, message, values, self.get_name()
        )
        self._diag_pub.publish(conv.diagnostic_array(now_ns(self), [status]))


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM."""
    return run(RedundancyControllerNode, CONTROLLER.node, args)


if __name__ == '__main__':
    sys.exit(main())
