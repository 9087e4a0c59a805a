"""``redundancy_controller``: the bounded law with an obstacle measure, as a node.

Subscribes ``joint_states`` and ``obstacles``; publishes ``joint_command`` (velocity or effort,
stamped with the ``joint_states`` stamp it answers; message type, topic and joint order by
``command_out.*``: :mod:`.command_output`), ``ee_target``, ``~/telemetry`` (layout:
:mod:`collidability_ros.telemetry`), ``~/status`` and ``diagnostics``. With
``command_in.type`` ``twist`` or ``pose`` the desired end-effector motion comes live from
MoveIt Servo's topics (:mod:`.live_input`) instead of the scripted line.

- ``timing.mode: realtime``: a wall-clock timer at ``control_rate_hz`` runs the law on the
  latest joint state and obstacle state (latest message wins); its ticks are placed just
  after the plant's states usually arrive (:class:`TickPlacer`).
  Control time is counted from the first joint state the controller acts on, so the
  trajectory starts where the arm is.
- ``timing.mode: lockstep``: every ``joint_states`` is answered at once (an already answered
  stamp gets the same command again); control time is the stamp itself. Without an obstacle
  state the controller does not answer (the plant re-publishes until it does).

Obstacles are predicted to the control time from their stamped state and velocity. Malformed
input (NaN/Inf, wrong lengths, unknown or missing joints, empty arrays, future stamps) and
stale input (older than ``joint_state_timeout_s`` / ``obstacle_timeout_s``) are logged as a
throttled warning naming the problem, and the safe command (zero velocity, or gravity
compensation with damping) is published until valid input returns.
"""

from __future__ import annotations

from dataclasses import replace
import sys
import time

import numpy as np

from collidability_ros.core.config import ControllerSettings, controller_settings
from collidability_ros.core.controller import RedundancyController
from collidability_ros.core.exceptions import CollidabilityError, InputError, NumericalError
from collidability_ros.core.live_command import STATUS, LiveTrajectory, status_code
from collidability_ros.core.obstacles import SphereObstacles
from collidability_ros.core.params import CONTROLLER
from collidability_ros.messages import conversions as conv
from collidability_ros.nodes.command_output import CommandOutput
from collidability_ros.nodes.common import LATEST, RELIABLE, Warnings, input_kind, now_ns, run
from collidability_ros.nodes.live_input import LiveInput
from collidability_ros.nodes.parameters import load_settings
from collidability_ros.nodes.timing import TickPlacer
from collidability_ros.runtime import Node
from collidability_ros.runtime.msgs import (
    DiagnosticArray,
    Float64MultiArray,
    JointState,
    MarkerArray,
    PointStamped,
)

__all__ = ['RedundancyControllerNode', 'main']


class RedundancyControllerNode(Node):
    """See the module docstring."""

    def __init__(self):
        super().__init__(CONTROLLER.node)
        self.settings: ControllerSettings = load_settings(self, CONTROLLER, controller_settings)
        s = self.settings
        self._lockstep = s.timing_mode == 'lockstep'
        self._law = s.controller.law
        self._order = conv.JointOrder(s.robot.joint_names, s.robot.model)
        config, self._live = s.controller, None
        if s.command_in != 'scripted':
            live = LiveTrajectory(s.live, s.controller.control_period_s, s.live_smoothing_time_s)
            config = replace(config, trajectory=live)
        self._controller = RedundancyController(s.robot, config)
        self._warm_up()
        self._n_links = len(s.robot.ellipsoids)
        # Latest inputs: (stamp_ns, q, v) and (stamp_ns, spheres), and their current problems.
        self._state: tuple[int, np.ndarray, np.ndarray] | None = None
        self._obstacles: tuple[int, SphereObstacles] | None = None
        self._problems: dict[str, str] = {}
        self._warnings = Warnings(self.get_logger())
        self._epoch_ns: int | None = 0 if self._lockstep else None
        self._answered: tuple[int, JointState] | None = None
        self._acted_on: int | None = None
        self._stats = {'steps': 0, 'safe': 0, 'scaled': 0, 'step_us_max': 0.0}

        self._out = CommandOutput(
            self, s.command_out, self._law, s.robot, s.controller.control_period_s, RELIABLE
        )
        if s.command_in != 'scripted':
            self._live = LiveInput(
                self,
                live,
                s.command_in,
                s.robot,
                lambda: self._epoch_ns,
                self._latest_q,
                s.controller.orientation,
            )
        self._target_pub = self.create_publisher(PointStamped, 'ee_target', RELIABLE)
        self._telemetry_pub = self.create_publisher(Float64MultiArray, '~/telemetry', RELIABLE)
        self._diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        inputs = RELIABLE if self._lockstep else LATEST
        self.create_subscription(JointState, 'joint_states', self._on_joint_states, inputs)
        self.create_subscription(MarkerArray, 'obstacles', self._on_obstacles, inputs)
        # Realtime: the control timer starts once the first states have placed its ticks.
        self._placer = TickPlacer(int(round(1e9 / self._rate_hz)))
        self._align_timer = self._control_timer = None
        # Realtime, trigger joint_states: answer each state on arrival; the timer then only
        # finds stale states (the latest one was already answered).
        self._on_arrival = not self._lockstep and s.trigger == 'joint_states'
        if self._on_arrival:
            self._control_timer = self.create_timer(1.0 / self._rate_hz, self._on_timer)
        self._shifted: tuple[tuple[int, int], SphereObstacles] | None = None
        self.create_timer(1.0 / s.diagnostics_rate_hz, self._publish_diagnostics)
        self.get_logger().info(
            f'{self._law} law, {s.controller.measure} measure, {s.timing_mode} at '
            f'{self._rate_hz:g} Hz'
        )

    def _latest_q(self) -> np.ndarray | None:
        return None if self._state is None else self._state[1]

    def before_exit(self) -> None:
        """SIGINT/SIGTERM (called by :func:`.common.run`): zeros to a velocity interface."""
        self._out.before_exit(self._latest_q())

    def _warm_up(self) -> None:
        """One step on the neutral configuration, then a reset: compiled kernels load now."""
        robot = self.settings.robot
        probe = SphereObstacles([[10.0, 10.0, 10.0]], [[0.1, 0.0, 0.0]], [0.1])
        try:
            self._controller.step(0.0, robot.neutral(), np.zeros(robot.nv), probe)
        except CollidabilityError as err:
            self.get_logger().debug(f'warm-up step failed ({err}); the first step will be slow')
        self._controller.reset()

    @property
    def _rate_hz(self) -> float:
        return 1.0 / self.settings.controller.control_period_s

    # -- inputs ----------------------------------------------------------------------------------

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            t_ns, q, v = conv.parse_joint_state(
                self._order, msg, now_ns(self), self.settings.joint_state_timeout_s
            )
        except InputError as err:
            self._problem('joint_states', f'malformed joint_states: {err}', input_kind('js', err))
            if self._lockstep:
                self._answer_safe(conv.stamp_ns(msg.header.stamp))
            return
        self._problems.pop('joint_states', None)
        self._state = (t_ns, q, v)
        if self._lockstep or self._on_arrival:
            self._answer(t_ns)
        elif self._align_timer is None and self._control_timer is None:
            delay_ns = self._placer.add_state(t_ns, now_ns(self))
            if delay_ns is not None:
                self._align_timer = self.create_timer(delay_ns * 1e-9, self._start_control)
                lag_us = self._placer.lag_ns * 1e-3
                self.get_logger().info(f'control ticks {lag_us:.0f} us after the state stamps')

    def _start_control(self) -> None:
        self.destroy_timer(self._align_timer)
        self._align_timer = None
        self._control_timer = self.create_timer(1.0 / self._rate_hz, self._on_timer)
        self._on_timer()

    def _on_obstacles(self, msg: MarkerArray) -> None:
        try:
            self._obstacles = conv.markers_to_spheres(
                msg, now_ns(self), self.settings.obstacle_timeout_s
            )
        except InputError as err:
            self._problem('obstacles', f'malformed obstacles: {err}', input_kind('obs', err))
            self._obstacles = None
            return
        self._problems.pop('obstacles', None)

    def _problem(self, key: str, text: str, kind: str | None = None) -> None:
        self._problems[key] = text
        self._warnings.warn(
            kind or key, f'{text}; publishing the safe command until valid input returns'
        )

    # -- control ---------------------------------------------------------------------------------

    def _on_timer(self) -> None:
        if self._state is None:
            return
        t_ns = self._state[0]
        age_s = (now_ns(self) - t_ns) * 1e-9
        if age_s > self.settings.joint_state_timeout_s:
            self._problem(
                'joint_states_stale',
                f'stale joint_states: {age_s:.3f} s old '
                f'(joint_state_timeout_s {self.settings.joint_state_timeout_s})',
            )
            self._answer_safe(t_ns)
            return
        self._problems.pop('joint_states_stale', None)
        if t_ns != self._acted_on and not self._on_arrival:
            now = now_ns(self)
            delay_ns = self._placer.check(now - t_ns, now)
            if delay_ns is not None:  # ticks off their place: restart the timer there
                self.destroy_timer(self._control_timer)
                self._control_timer = None
                self._align_timer = self.create_timer(delay_ns * 1e-9, self._start_control)
        if t_ns != self._acted_on or self._problems:
            self._answer(t_ns)

    def _answer(self, t_ns: int) -> None:
        """Publish the command for the joint state stamped ``t_ns`` (the latest one)."""
        if self._answered is not None and self._answered[0] == t_ns and self._lockstep:
            self._out.publish(self._answered[1])
            return
        if self._obstacles is None:
            if not self._lockstep and 'obstacles' not in self._problems:
                self._problem('obstacles', 'no obstacles yet')
            if 'obstacles' in self._problems:  # else (lockstep) wait for the first state
                self._answer_safe(t_ns)
            return
        obs_ns, spheres = self._obstacles
        age_s = (t_ns - obs_ns) * 1e-9
        if age_s > self.settings.obstacle_timeout_s:
            self._problem(
                'obstacles_stale',
                f'stale obstacles: {age_s:.3f} s old at the control time '
                f'(obstacle_timeout_s {self.settings.obstacle_timeout_s})',
            )
            self._answer_safe(t_ns)
            return
        self._problems.pop('obstacles_stale', None)
        if any(k.startswith('joint_states') for k in self._problems):  # last state is bad
            self._answer_safe(t_ns)
            return
        if self._epoch_ns is None:
            self._epoch_ns = t_ns
        _, q, v = self._state
        t_s = (t_ns - self._epoch_ns) * 1e-9
        key = (obs_ns, self._epoch_ns)
        if self._shifted is None or self._shifted[0] != key:  # a new state: on its stamp
            stamp_s = (obs_ns - self._epoch_ns) * 1e-9
            shifted = SphereObstacles(spheres.p_WO, spheres.v_WO, spheres.radius, stamp_s)
            self._shifted = (key, shifted)
        predicted = self._shifted[1]
        if self._live is not None:
            self._live.before_step()
        start = time.perf_counter_ns()
        try:
            out = self._controller.step(t_s, q, v, predicted)
        except (InputError, NumericalError) as err:
            self._problem('control', f'control step failed: {err}')
            self._answer_safe(t_ns)
            return
        step_us = (time.perf_counter_ns() - start) * 1e-3
        self._problems.pop('control', None)
        cmd = self._out.send(t_ns, out.command, q)
        self._answered, self._acted_on = (t_ns, cmd), t_ns
        if self._live is not None:
            scaled = out.task_scale < 1.0
            code = status_code(False, self._live.stale, scaled, bool(out.saturated_joints))
            self._live.publish_status(code)
        self._target_pub.publish(conv.ee_target_msg(out, t_ns))
        self._telemetry_pub.publish(conv.telemetry_msg(out, step_us, self._n_links))
        st = self._stats
        st['steps'] += 1
        st['scaled'] += int(out.task_scale < 1.0 or out.null_scale < 1.0)
        st['step_us_max'] = max(st['step_us_max'], step_us)

    def _answer_safe(self, t_ns: int) -> None:
        """Safe command (zero velocity / gravity compensation with damping), stamped ``t_ns``."""
        self._acted_on = t_ns
        if self._law == 'kinematic':
            command = np.zeros(self.settings.robot.nv)
        elif self._state is not None:
            command = self._controller.safe_command(self._state[1], self._state[2])
        else:
            return  # no joint state to compensate gravity at: the plant's watchdog holds
        cmd = self._out.send(t_ns, command, self._latest_q())
        self._answered = (t_ns, cmd)
        if self._live is not None:
            self._live.publish_status(STATUS['INVALID'])
        self._stats['safe'] += 1

    # -- diagnostics -----------------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        st = self._stats
        if self._problems:
            level, message = 'ERROR', '; '.join(self._problems.values())
        elif st['scaled']:
            level, message = 'WARN', 'saturating: task or null-space motion scaled'
        elif self._state is None:
            level, message = 'OK', 'waiting for joint_states'
        else:
            level, message = 'OK', 'tracking'
        values = dict(st, law=self._law, measure=self.settings.controller.measure)
        if self._live is not None:
            values.update(command_type=self._live.kind, status=self._live.status)
        status = conv.diagnostic_status(
            f'{self.get_name()}: control', level, message, values, self.get_name()
        )
        self._diag_pub.publish(conv.diagnostic_array(now_ns(self), [status]))
        st.update(steps=0, safe=0, scaled=0, step_us_max=0.0)


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM."""
    return run(RedundancyControllerNode, CONTROLLER.node, args)


if __name__ == '__main__':
    sys.exit(main())
