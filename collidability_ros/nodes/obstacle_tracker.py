"""``obstacle_tracker``: publishes the sphere obstacle states on ``obstacles`` at its rate.

Sources (parameter ``source``):

- ``scripted``: uniform motion from the ``obstacles.*`` parameters, optionally with Gaussian
  position noise; positions are those at the run time ``t - t0`` where ``t0`` is the node's
  start (wall clock) or 0 (simulated time, ``use_sim_time`` true, as in lockstep runs);
- ``detections``: SPHERE markers on ``obstacle_detections`` (no velocity, as a perception stack
  sends them) fused by per-marker constant-velocity Kalman filters.

With ``use_sim_time`` true the node publishes one state at start and then on its simulated-time
timer; when ``/clock`` repeats the same time (the lockstep plant waiting for a command) it
re-publishes the latest state, so a controller that joined late gets one.
"""

from __future__ import annotations

from dataclasses import replace
import sys

from collidability_ros.core.config.params import TRACKER
from collidability_ros.core.config.scenario import TrackerSettings, tracker_settings
from collidability_ros.core.exceptions import InputError
from collidability_ros.core.model.tracking import (
    ConstantVelocityTracker,
    KalmanParams,
    ScriptedSource,
)
from collidability_ros.messages import conversions as conv
from collidability_ros.nodes.common import CLOCK_QOS, RELIABLE, Warnings, input_kind, now_ns, run
from collidability_ros.nodes.live_parameters import (
    TRACKER_TUNABLE,
    LiveParameters,
    build_tracker_settings,
)
from collidability_ros.nodes.parameters import load_settings
from collidability_ros.runtime import Node
from collidability_ros.runtime.msgs import Clock, MarkerArray

__all__ = ['ObstacleTracker', 'main']


class ObstacleTracker(Node):
    """Samples a scripted source or a Kalman tracker and publishes marker pairs."""

    def __init__(self):
        super().__init__(TRACKER.node)
        self.settings: TrackerSettings = load_settings(
            self, TRACKER, tracker_settings, TRACKER_TUNABLE
        )
        s = self.settings
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._t0_ns = 0 if self._sim_time else now_ns(self)
        self._scripted = ScriptedSource(s.scripted, s.noise_stddev_m, s.noise_seed)
        self._kalman = ConstantVelocityTracker(
            KalmanParams(
                s.process_accel_stddev_m_s2,
                s.measurement_stddev_m,
                s.initial_velocity_stddev_m_s,
                s.track_timeout_s,
            )
        )
        self._tuning = LiveParameters(self, TRACKER, s, build_tracker_settings, TRACKER_TUNABLE)
        self._pub = self.create_publisher(MarkerArray, 'obstacles', RELIABLE)
        self._last: MarkerArray | None = None
        self._warnings = Warnings(self.get_logger())
        self._last_clock_ns: int | None = None
        if s.source == 'detections':
            self.create_subscription(
                MarkerArray, 'obstacle_detections', self._on_detections, RELIABLE
            )
        if self._sim_time:
            self.create_subscription(Clock, '/clock', self._on_clock, CLOCK_QOS)
        self.create_timer(1.0 / s.publish_rate_hz, self._publish)
        self._publish()
        self.get_logger().info(
            f'{s.source} source, {s.publish_rate_hz:g} Hz, '
            f'{"simulated" if self._sim_time else "wall-clock"} time'
        )

    def _publish(self) -> None:
        if (tuned := self._tuning.take()) is not None:  # a period boundary
            self.settings = tuned
            params = replace(self._kalman.params, track_timeout_s=tuned.track_timeout_s)
            self._kalman.params = params
        t_ns = now_ns(self)
        t_s = (t_ns - self._t0_ns) * 1e-9
        if self.settings.source == 'scripted':
            state = self._scripted.sample(t_s)
            stamp_ns = t_ns
        else:
            state = self._kalman.estimate(t_s)
            stamp_ns = self._t0_ns + int(round(state.stamp_s * 1e9)) if state.count else t_ns
        self._last = conv.spheres_to_markers(state, stamp_ns, self.settings.frame_id)
        self._pub.publish(self._last)

    def _on_clock(self, msg: Clock) -> None:
        t_ns = conv.stamp_ns(msg.clock)
        if t_ns == self._last_clock_ns and self._last is not None:
            self._pub.publish(self._last)
        self._last_clock_ns = t_ns

    def _on_detections(self, msg: MarkerArray) -> None:
        now = now_ns(self)
        try:
            t_ns, spheres = conv.markers_to_spheres(
                msg,
                now,
                self.settings.track_timeout_s,
                topic='obstacle_detections',
                frame_id=self.settings.frame_id,
                require_velocity=False,
            )
            t_s = (t_ns - self._t0_ns) * 1e-9
            for name, p, r in zip(spheres.names, spheres.p_WO, spheres.radius, strict=True):
                self._kalman.update(name, p, float(r), t_s)
        except InputError as err:
            self._warnings.warn(
                input_kind('detections', err), f'ignoring obstacle_detections: {err}'
            )


def main(args: list[str] | None = None) -> int:
    """Run the node until SIGINT/SIGTERM."""
    return run(ObstacleTracker, TRACKER.node, args)


if __name__ == '__main__':
    sys.exit(main())
