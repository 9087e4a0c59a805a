"""``simulated_plant``: the core plant as a node, in wall-clock or lockstep time.

Subscribes ``joint_command`` (velocity or effort, by ``mode``; message type, topic and joint
order by ``command_in.*``: JointState, ros2_control's Float64MultiArray or a one-point
JointTrajectory, :mod:`collidability_ros.messages.commands`) and ``external_wrench`` (an end
effector wrench, in ``world`` or in the end-effector frame; it acts until replaced, torque mode
only); publishes ``joint_states``, ``robot_markers`` (the link ellipsoids), ``diagnostics`` and,
in lockstep, ``/clock``.

- ``timing.mode: realtime``: a wall timer at ``joint_state_rate_hz`` publishes the state,
  stamped with the wall time. The command answering it (by its stamp) is integrated over one
  state period as soon as it arrives, so that the next tick only publishes. A state not
  answered by the next tick is a missed period: that tick integrates the latest command. A
  command older than ``command_timeout_s`` (by its stamp), or none at all, is replaced by the
  safe command (zero velocity, or gravity compensation with damping), logged once per episode
  and reported in diagnostics. Latency (state stamp to the first command answering it, late
  ones included, in 10 us bins) and missed periods are counted, in total and per diagnostics
  period (``window_*`` values, the histogram as ``bin:count``). Markers and diagnostics are
  published by the tick (every so many ticks), never while a command is due.
- ``timing.mode: lockstep`` (``use_sim_time`` must be false: the plant is the clock): at each
  tick ``t_k`` it publishes ``/clock`` then ``joint_states`` stamped ``t_k`` and waits for the
  ``joint_command`` stamped ``t_k``, re-publishing both every 50 ms of wall time meanwhile. A
  wait longer than ``lockstep_timeout_s`` (30 s for the first command) is reported and the
  safe command is applied instead. Then ``steps_per_joint_state`` plant steps, next tick. The
  arithmetic is that of :func:`collidability_ros.core.simulation.simulate`.

With ``duration_s`` > 0 the node exits 0 after that much (simulated or wall) time.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from collidability_ros.core.config import PlantSettings, plant_settings
from collidability_ros.core.dynamic_law import gravity_compensation_with_damping
from collidability_ros.core.exceptions import ConfigError, InputError
from collidability_ros.core.params import PLANT
from collidability_ros.core.plant import EndEffectorWrench, Plant
from collidability_ros.core.simulation import period_ns
from collidability_ros.messages import commands
from collidability_ros.messages import conversions as conv
from collidability_ros.nodes.common import (
    LATEST,
    RELIABLE,
    RunComplete,
    Warnings,
    input_kind,
    now_ns,
    run,
)
from collidability_ros.nodes.parameters import load_settings
from collidability_ros.nodes.timing import LatencyStats
from collidability_ros.runtime import Node
from collidability_ros.runtime.msgs import (
    Clock,
    DiagnosticArray,
    JointState,
    MarkerArray,
    WrenchStamped,
)

__all__ = ['SimulatedPlant', 'main']

REPUBLISH_S = 0.05
#: Realtime: how many recent unanswered states are kept for timing late commands.
UNANSWERED_KEPT = 1000
FIRST_COMMAND_TIMEOUT_S = 30.0
#: Relative excess over a bound below which a clip is rounding at the bound, not worth a warning.
_ROUNDING = 1e-9


class SimulatedPlant(Node):
    """See the module docstring."""

    def __init__(self):
        super().__init__(PLANT.node)
        self.settings: PlantSettings = load_settings(self, PLANT, self._build)
        s = self.settings
        self._lockstep = s.timing_mode == 'lockstep'
        self._plant = Plant(s.robot.model, s.plant, s.q0, s.v0, s.robot.ee_frame)
        self._order = conv.JointOrder(s.robot.joint_names, s.robot.model)
        self._fixed = dict(s.robot.locked_joints)  # published too, as a robot's driver does
        self._links = tuple(e.name for e in s.robot.ellipsoids)
        self._draw = s.robot.create_data()
        self._safe_data = self._plant.model.createData()
        self._tick_ns = period_ns(1.0 / s.plant.time_step_s) * s.steps_per_joint_state
        duration_ns = int(round(s.duration_s * 1e9))
        self._ticks = duration_ns // self._tick_ns + 1 if s.duration_s > 0.0 else None
        self._k = 0  # plant steps (lockstep: ticks) so far
        self._published = 0  # realtime: ticks (states published) so far
        self._wrench: EndEffectorWrench | None = None
        self._command: tuple[int, np.ndarray] | None = None
        self._pending_ns: int | None = None  # stamp of the state awaiting its command
        self._unanswered: dict[int, bool] = {}  # realtime: recent state stamps, for latencies
        self._watchdog = False
        self._latency = LatencyStats()
        self._window = LatencyStats()  # since the last diagnostics
        self._window_counts = dict.fromkeys(('ticks', 'missed_periods', 'watchdog_ticks'), 0)
        self._counts = {'missed_periods': 0, 'watchdog_episodes': 0, 'lockstep_timeouts': 0}
        self._errors: list[str] = []
        self._warnings = Warnings(self.get_logger())
        self._start_wall = time.monotonic()
        self._sent_wall = self._wait_start = self._start_wall

        self._state_pub = self.create_publisher(JointState, 'joint_states', RELIABLE)
        self._markers_pub = self.create_publisher(MarkerArray, 'robot_markers', 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        qos = RELIABLE if self._lockstep else LATEST
        io = s.command_in
        self.create_subscription(commands.message_class(io), io.topic, self._on_command, qos)
        self.create_subscription(WrenchStamped, 'external_wrench', self._on_wrench, 10)
        if self._lockstep:
            self.create_timer(1.0 / s.markers_rate_hz, self._publish_markers)
            self.create_timer(1.0, self._publish_diagnostics)
            self._clock_pub = self.create_publisher(Clock, '/clock', RELIABLE)
            self.create_timer(REPUBLISH_S, self._on_wait_timer)
            self._publish_tick()
        else:
            # Markers and diagnostics go out at the start of a tick, before the new state:
            # never in the window where the controller's answer to it is on its way.
            self._every = {
                self._publish_markers: max(1, round(1e9 / (s.markers_rate_hz * self._tick_ns))),
                self._publish_diagnostics: max(1, round(1e9 / self._tick_ns)),
            }
            self.create_timer(self._tick_ns * 1e-9, self._on_realtime_tick)
        self.get_logger().info(
            f'{s.plant.mode} mode, {s.timing_mode}, state at {s.joint_state_rate_hz:g} Hz, '
            f'{s.steps_per_joint_state} plant step(s) per state'
            + (f', {s.duration_s:g} s' if s.duration_s > 0.0 else '')
        )

    def _build(self, values: dict) -> PlantSettings:
        settings = plant_settings(values)
        if settings.timing_mode == 'lockstep' and self.get_parameter('use_sim_time').value:
            raise ConfigError(
                f'{self.get_name()}.use_sim_time', True, 'false in lockstep (the plant is /clock)'
            )
        return settings

    # -- commands and disturbances ---------------------------------------------------------------

    def _on_command(self, msg) -> None:
        field = 'velocity' if self.settings.plant.mode == 'velocity' else 'effort'
        try:
            t_ns, command = commands.parse_command_message(
                self.settings.command_in, self._order, msg, field, now_ns(self)
            )
            if not self._lockstep:  # a future stamp would defeat the watchdog
                limit_s = self.settings.command_timeout_s
                conv.check_stamp('joint_command.header.stamp', t_ns, now_ns(self), limit_s)
        except InputError as err:
            self._warnings.warn(input_kind('cmd', err), f'ignoring joint_command: {err}')
            return
        if self._lockstep:
            if t_ns == self._pending_ns:
                self._pending_ns = None
                self._advance(command)
            return
        if self._unanswered.pop(t_ns, False):  # the first answer to a state of ours
            latency_ns = now_ns(self) - t_ns
            self._latency.add(latency_ns)
            self._window.add(latency_ns)
        if self._command is None or t_ns >= self._command[0]:
            self._command = (t_ns, command)
        if t_ns == self._pending_ns:  # in time: integrate now, publish at the next tick
            self._pending_ns = None
            self._realtime_step()

    def _on_wrench(self, msg: WrenchStamped) -> None:
        frame = msg.header.frame_id
        try:
            if frame not in ('', conv.WORLD_FRAME, self.settings.robot.ee_frame):
                raise InputError(
                    'external_wrench.header.frame_id',
                    frame,
                    f"expected '{conv.WORLD_FRAME}' or '{self.settings.robot.ee_frame}'",
                )
            f, m = msg.wrench.force, msg.wrench.torque
            self._wrench = EndEffectorWrench(
                (f.x, f.y, f.z),
                (m.x, m.y, m.z),
                'ee' if frame == self.settings.robot.ee_frame else 'world',
            )
        except InputError as err:
            self._warnings.warn(input_kind('wrench', err), f'ignoring external_wrench: {err}')

    def _safe_command(self) -> np.ndarray:
        s, state = self.settings, self._plant.state
        if s.plant.mode == 'velocity':
            return np.zeros(s.robot.nv)
        limit = s.plant.torque_limit_nm or (np.inf,)
        return gravity_compensation_with_damping(
            self._plant.model,
            self._safe_data,
            state.q,
            state.v,
            s.safe_damping_nm_s_per_rad,
            limit,
        ).tau

    def _step(self, command: np.ndarray) -> None:
        for _ in range(self.settings.steps_per_joint_state):
            state = self._plant.step(command, self._wrench)
            # A bound the controller left to the plant (rounding at the bound aside).
            if state.excess > _ROUNDING:
                what = (
                    'torque to its bound (torque_limit_nm)'
                    if state.torque_clipped and self.settings.plant.mode == 'torque'
                    else 'velocity to its bound (velocity_limit_rad_s)'
                )
                self._warnings.warn(
                    'clipped',
                    f'clipped the joint {what}, {100 * state.excess:.3g} % over it; the '
                    'controller should keep it',
                )

    def _publish_state(self, t_ns: int) -> None:
        state = self._plant.state
        self._state_pub.publish(
            conv.joint_state_msg(
                self._order, t_ns, state.q, state.v, state.tau_applied, self._fixed
            )
        )

    # -- lockstep --------------------------------------------------------------------------------

    def _publish_clock_and_state(self, t_ns: int) -> None:
        """``/clock`` at ``t_ns``, then the state stamped ``t_ns``."""
        self._clock_pub.publish(Clock(clock=conv.time_msg(t_ns)))
        self._publish_state(t_ns)

    def _publish_tick(self) -> None:
        t_ns = self._k * self._tick_ns
        self._publish_clock_and_state(t_ns)
        self._pending_ns = t_ns
        self._sent_wall = self._wait_start = time.monotonic()

    def _on_wait_timer(self) -> None:
        if self._pending_ns is None:
            return
        wall = time.monotonic()
        limit = self.settings.lockstep_timeout_s
        if self._k == 0:
            limit = max(limit, FIRST_COMMAND_TIMEOUT_S)
        if wall - self._wait_start > limit:
            self._counts['lockstep_timeouts'] += 1
            self._report(
                f'lockstep: no joint_command for t = {self._pending_ns * 1e-9:.3f} s within '
                f'{limit:g} s; applying the safe command'
            )
            self._pending_ns = None
            self._advance(self._safe_command())
        elif wall - self._sent_wall >= REPUBLISH_S:
            self._publish_clock_and_state(self._pending_ns)
            self._sent_wall = wall

    def _advance(self, command: np.ndarray) -> None:
        if self._k == 0:
            self._start_wall = time.monotonic()  # the real-time factor counts from here
        self._step(command)
        self._k += 1
        if self._ticks is not None and self._k >= self._ticks:
            self._finish(self._k * self._tick_ns * 1e-9)
        self._publish_tick()

    def _finish(self, sim_s: float) -> None:
        wall_s = time.monotonic() - self._start_wall
        self.get_logger().info(
            f'finished: {self._k} ticks, {sim_s:.3f} s simulated in {wall_s:.3f} s wall '
            f'(real-time factor {sim_s / wall_s:.3f}); {self._summary()}'
        )
        raise RunComplete()

    # -- realtime --------------------------------------------------------------------------------

    def _on_realtime_tick(self) -> None:
        for publish, every in self._every.items():
            if self._published % every == 0:
                publish()
        self._published += 1
        self._window_counts['ticks'] += 1
        if self._pending_ns is not None:  # the last state was not answered in time
            self._counts['missed_periods'] += 1
            self._window_counts['missed_periods'] += 1
            self._pending_ns = None
            self._realtime_step()
        t_ns = now_ns(self)
        self._publish_state(t_ns)
        self._pending_ns = t_ns
        self._unanswered[t_ns] = True
        if len(self._unanswered) > UNANSWERED_KEPT:
            del self._unanswered[next(iter(self._unanswered))]
        elapsed_s = time.monotonic() - self._start_wall
        if self.settings.duration_s > 0.0 and elapsed_s >= self.settings.duration_s:
            self._finish(elapsed_s)

    def _realtime_step(self) -> None:
        """Integrate one state period with the latest command, or the safe one if it is stale."""
        s, command, t_ns = self.settings, self._command, now_ns(self)
        stale = command is None or (t_ns - command[0]) * 1e-9 > s.command_timeout_s
        if stale and not self._watchdog:
            self._counts['watchdog_episodes'] += 1
            age = 'no command yet' if command is None else f'{(t_ns - command[0]) * 1e-9:.3f} s'
            self._report(
                f'watchdog: joint_command older than command_timeout_s {s.command_timeout_s} '
                f'({age}); applying the safe command'
            )
        elif not stale and self._watchdog:
            self.get_logger().info('watchdog: fresh joint_command, control resumed')
        self._watchdog = stale
        self._window_counts['watchdog_ticks'] += int(stale)
        self._step(self._safe_command() if stale else command[1])
        self._k += 1

    # -- reporting -------------------------------------------------------------------------------

    def _report(self, text: str) -> None:
        self.get_logger().error(text)
        self._errors.append(text)

    def _stamp_ns(self) -> int:
        return self._k * self._tick_ns if self._lockstep else now_ns(self)

    def _publish_markers(self) -> None:
        kin = self.settings.robot.ellipsoid_kinematics(self._draw, self._plant.state.q)
        self._markers_pub.publish(conv.ellipsoid_markers(kin, self._stamp_ns(), self._links))

    def _values(self) -> dict[str, object]:
        lat = self._latency
        p50_us, p99_us = lat.percentiles_us(50.0, 99.0)
        return dict(
            self._counts,
            ticks=self._k,
            sim_time_s=self._k * self._tick_ns * 1e-9,
            commands_timed=lat.count,
            latency_p50_us=p50_us,
            latency_p99_us=p99_us,
            latency_max_us=lat.max_ns * 1e-3,
        )

    def _summary(self) -> str:
        return ', '.join(f'{k}={conv.format_value(v)}' for k, v in self._values().items())

    def _publish_diagnostics(self) -> None:
        if self._errors or self._watchdog:
            level = 'ERROR'
            message = self._errors[-1] if self._errors else 'watchdog: safe command applied'
        else:
            level, message = 'OK', 'running'
        values = self._values()
        if not self._lockstep:  # the period since the last diagnostics, for benchmarks
            win = self._window
            p50_us, p99_us = win.percentiles_us(50.0, 99.0)
            values.update({f'window_{k}': v for k, v in self._window_counts.items()})
            values.update(
                window_latency_p50_us=p50_us,
                window_latency_p99_us=p99_us,
                window_latency_max_us=win.max_ns * 1e-3,
                window_latency_histogram_10us=win.sparse(),
            )
            self._window = LatencyStats()
            self._window_counts = dict.fromkeys(self._window_counts, 0)
        status = conv.diagnostic_status(
            f'{self.get_name()}: plant', level, message, values, self.get_name()
        )
        self._diag_pub.publish(conv.diagnostic_array(self._stamp_ns(), [status]))
        self._errors.clear()


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM or the end of ``duration_s``."""
    return run(SimulatedPlant, PLANT.node, args)


if __name__ == '__main__':
    sys.exit(main())
