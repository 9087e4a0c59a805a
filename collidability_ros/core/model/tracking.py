"""Obstacle state sources: scripted uniform motion, and a constant-velocity Kalman tracker.

The tracker node and the simulator share these: the node samples them on its timer and
publishes, the simulator samples them at the tracker's ticks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import InputError
from .obstacles import SphereObstacles

__all__ = ['ScriptedSource', 'KalmanParams', 'ConstantVelocityTracker']


class ScriptedSource:
    """Spheres in uniform motion, optionally measured with Gaussian position noise.

    Args:
        obstacles: The spheres at their stamp.
        noise_stddev_m: Standard deviation of the position noise [m] (0: exact states).
        seed: Seed of the noise generator (deterministic runs).
    """

    def __init__(self, obstacles: SphereObstacles, noise_stddev_m: float = 0.0, seed: int = 0):
        self.obstacles = obstacles
        self.noise_stddev_m = float(noise_stddev_m)
        self._rng = np.random.default_rng(seed)

    def sample(self, t_s: float) -> SphereObstacles:
        """The states at ``t_s`` [s], stamped ``t_s``."""
        state = self.obstacles.at(t_s)
        if self.noise_stddev_m == 0.0:
            return state
        noise = self._rng.normal(0.0, self.noise_stddev_m, state.p_WO.shape)
        return SphereObstacles(state.p_WO + noise, state.v_WO, state.radius, t_s, state.names)


@dataclass(frozen=True)
class KalmanParams:
    """Constant-velocity Kalman filter settings.

    Attributes:
        process_accel_stddev_m_s2: White-noise acceleration driving the model [m/s^2].
        measurement_stddev_m: Position measurement noise [m].
        initial_velocity_stddev_m_s: Velocity uncertainty of a new track [m/s].
        track_timeout_s: A track without measurements for this long is dropped [s].
    """

    process_accel_stddev_m_s2: float = 1.0
    measurement_stddev_m: float = 0.01
    initial_velocity_stddev_m_s: float = 1.0
    track_timeout_s: float = 1.0


@dataclass
class _Track:
    x: np.ndarray  # [p (3), v (3)]
    P: np.ndarray  # 6 x 6 covariance
    radius: float
    stamp_s: float


class ConstantVelocityTracker:
    """Per-obstacle constant-velocity Kalman filters, keyed by detection id.

    Detections carry a position and a radius but no velocity (as a perception stack sends
    SPHERE markers); the filter estimates the velocity.
    """

    def __init__(self, params: KalmanParams):
        self.params = params
        self._tracks: dict[str, _Track] = {}

    def update(self, key: str, p_WO: np.ndarray, radius: float, stamp_s: float) -> None:
        """Fuse one position measurement [m] at ``stamp_s`` [s] into track ``key``."""
        z = np.asarray(p_WO, dtype=float)
        if z.shape != (3,) or not np.all(np.isfinite(z)):
            raise InputError(f'detection {key}.position', z.tolist(), 'expected 3 finite values')
        if not (np.isfinite(radius) and radius > 0.0):
            raise InputError(f'detection {key}.radius', radius, 'expected a finite value > 0')
        prm = self.params
        track = self._tracks.get(key)
        if track is None:
            P = np.diag(
                [prm.measurement_stddev_m**2] * 3 + [prm.initial_velocity_stddev_m_s**2] * 3
            )
            self._tracks[key] = _Track(np.concatenate([z, np.zeros(3)]), P, radius, stamp_s)
            return
        if stamp_s < track.stamp_s:
            raise InputError(f'detection {key}.stamp', stamp_s, 'older than the track')
        x, P = self._predict(track, stamp_s)
        S = P[:3, :3] + prm.measurement_stddev_m**2 * np.eye(3)
        K = np.linalg.solve(S, P[:3, :]).T  # 6 x 3
        x = x + K @ (z - x[:3])
        P = P - K @ P[:3, :]
        self._tracks[key] = _Track(x, 0.5 * (P + P.T), radius, stamp_s)

    def _predict(self, track: _Track, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        dt = t_s - track.stamp_s
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        q = self.params.process_accel_stddev_m_s2**2
        # Discrete white-noise acceleration model, per axis.
        G = np.block(
            [
                [dt**4 / 4 * np.eye(3), dt**3 / 2 * np.eye(3)],
                [dt**3 / 2 * np.eye(3), dt**2 * np.eye(3)],
            ]
        )
        return F @ track.x, F @ track.P @ F.T + q * G

    def estimate(self, t_s: float) -> SphereObstacles:
        """All live tracks, stamped with their last measurement (predict with ``.at``)."""
        live = {
            k: tr
            for k, tr in self._tracks.items()
            if t_s - tr.stamp_s <= self.params.track_timeout_s
        }
        self._tracks = live
        if not live:
            return SphereObstacles.empty()
        keys = sorted(live)
        # Stamps differ per track: bring every track to the newest stamp.
        stamp = max(live[k].stamp_s for k in keys)
        states = [self._predict(live[k], stamp)[0] for k in keys]
        return SphereObstacles(
            [s[:3] for s in states],
            [s[3:] for s in states],
            [live[k].radius for k in keys],
            stamp,
            tuple(keys),
        )
