"""``simulated_plant``: the core plant as a node, in wall-clock or lockstep time.

Subscribes ``joint_command`` (velocity or effort, by ``mode``; message type, topic and joint
order by ``command_in.*``: msgs.JointState, ros2_control's Float64MultiArray or a one-point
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
  arithmetic is that of :func:`collidability_ros.core.simulation.simulator.simulate`.

With ``duration_s`` > 0 the node exits 0 after that much simulated time (lockstep) or wall time
from its first tick (realtime).
"""

from __future__ import annotations

import sys
import time

from collidability_ros.core.config.params import PLANT
from collidability_ros.core.config.scenario import PlantSettings, plant_settings
from collidability_ros.core.exceptions import ConfigError, InputError
from collidability_ros.messages import commands
from collidability_ros.messages import conversions as conv
from collidability_ros.messages.wrench import parse_wrench
from collidability_ros.nodes.common import LATEST, RELIABLE, input_kind, now_ns, run
from collidability_ros.nodes.live_parameters import (
    PLANT_TUNABLE,
    LiveParameters,
    build_plant_settings,
)
from collidability_ros.nodes.parameters import load_settings
from collidability_ros.nodes.plant_loop import REPUBLISH_S, PlantLoop
from collidability_ros.nodes.timing import REPUBLISH, TIMEOUT
from collidability_ros.runtime import Node
from collidability_ros.runtime.msgs import (
    Clock,
    DiagnosticArray,
    JointState,
    MarkerArray,
    WrenchStamped,
)

__all__ = ['SimulatedPlant', 'main']


class SimulatedPlant(Node):
    """See the module docstring; the decisions are :class:`~.plant_loop.PlantLoop`'s."""

    def __init__(self):
        super().__init__(PLANT.node)
        self.settings: PlantSettings = load_settings(self, PLANT, self._build, PLANT_TUNABLE)
        s = self.settings
        self._lockstep = s.timing_mode == 'lockstep'
        self._order = conv.JointOrder(s.robot.joint_names, s.robot.model)
        self._fixed = dict(s.robot.locked_joints)  # published too, as a robot's driver does
        self._links = tuple(e.name for e in s.robot.ellipsoids)
        self._draw = s.robot.create_data()
        self._loop = PlantLoop(s, self.get_logger())
        # Loads the compiled kernels now: in the first tick they would delay it by a second or so
        s.robot.ellipsoid_kinematics(self._draw, self._loop.ticks.plant.state.q)
        self._published = 0  # realtime: ticks (states published) so far
        self._tuning = LiveParameters(self, PLANT, s, build_plant_settings, PLANT_TUNABLE)

        self._state_pub = self.create_publisher(JointState, 'joint_states', RELIABLE)
        self._markers_pub = self.create_publisher(MarkerArray, 'robot_markers', 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, 'diagnostics', 10)
        qos = RELIABLE if self._lockstep else LATEST
        io = s.command_in
        self.create_subscription(commands.message_class(io), io.topic, self._on_command, qos)
        self.create_subscription(WrenchStamped, 'external_wrench', self._on_wrench, 10)
        tick_ns = self._loop.ticks.tick_ns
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
                self._publish_markers: max(1, round(1e9 / (s.markers_rate_hz * tick_ns))),
                self._publish_diagnostics: max(1, round(1e9 / tick_ns)),
            }
            self.create_timer(tick_ns * 1e-9, self._on_realtime_tick)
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

    # -- inputs ----------------------------------------------------------------------------------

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
            self._loop.warnings.warn(input_kind('cmd', err), f'ignoring joint_command: {err}')
            return
        if not self._lockstep:
            self._loop.realtime_command(t_ns, command, now_ns(self))
        elif self._loop.lockstep_command(t_ns, command):
            self._publish_tick()

    def _on_wrench(self, msg: WrenchStamped) -> None:
        try:
            self._loop.ticks.wrench = parse_wrench(msg, self.settings.robot.ee_frame)
        except InputError as err:
            warning = f'ignoring external_wrench: {err}'
            self._loop.warnings.warn(input_kind('wrench', err), warning)

    # -- outputs ---------------------------------------------------------------------------------

    def _publish_state(self, t_ns: int, clock: bool = False) -> None:
        """The state stamped ``t_ns``; with ``clock`` (lockstep), ``/clock`` at ``t_ns`` first."""
        if clock:
            self._clock_pub.publish(Clock(clock=conv.time_msg(t_ns)))
        state = self._loop.ticks.plant.state
        q, v, tau = state.q, state.v, state.tau_applied
        self._state_pub.publish(conv.joint_state_msg(self._order, t_ns, q, v, tau, self._fixed))

    def _publish_tick(self) -> None:
        """Lockstep: ``/clock`` and the state of the tick, whose command is then awaited."""
        self._retune()
        self._publish_state(self._loop.ticks.t_ns, clock=True)
        self._loop.lockstep_wait(time.monotonic())

    def _on_wait_timer(self) -> None:
        stamp_ns = self._loop.wait.stamp_ns
        event = self._loop.lockstep_poll(time.monotonic())
        if event == REPUBLISH:
            self._publish_state(stamp_ns, clock=True)
        elif event == TIMEOUT:  # the safe command was applied
            self._publish_tick()

    def _retune(self) -> None:
        """A period boundary: swap in the timeouts set since the last tick."""
        if (tuned := self._tuning.take()) is not None:
            self.settings = self._loop.settings = tuned
            self._loop.watchdog.timeout_s = tuned.command_timeout_s

    def _on_realtime_tick(self) -> None:
        self._retune()
        for publish, every in self._every.items():
            if self._published % every == 0:
                publish()
        self._published += 1
        self._loop.realtime_tick(now_ns(self))
        t_ns = now_ns(self)
        self._publish_state(t_ns)
        self._loop.realtime_published(t_ns)

    def _stamp_ns(self) -> int:
        return self._loop.ticks.t_ns if self._lockstep else now_ns(self)

    def _publish_markers(self) -> None:
        kin = self.settings.robot.ellipsoid_kinematics(self._draw, self._loop.ticks.plant.state.q)
        self._markers_pub.publish(conv.ellipsoid_markers(kin, self._stamp_ns(), self._links))

    def _publish_diagnostics(self) -> None:
        st, name = self._loop.diagnostics(), self.get_name()
        values = dict(st.values, **self._tuning.diagnostics())
        status = conv.diagnostic_status(f'{name}: plant', st.level, st.message, values, name)
        self._diag_pub.publish(conv.diagnostic_array(self._stamp_ns(), [status]))


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM or the end of ``duration_s``."""
    return run(SimulatedPlant, PLANT.node, args)


if __name__ == '__main__':
    sys.exit(main())
