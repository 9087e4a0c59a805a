"""Obstacle sources: scripted motion and the constant-velocity Kalman tracker."""

import numpy as np
import pytest

from collidability_ros.core.exceptions import InputError
from collidability_ros.core.model.obstacles import SphereObstacles
from collidability_ros.core.model.tracking import (
    ConstantVelocityTracker,
    KalmanParams,
    ScriptedSource,
)


def test_scripted_is_uniform_motion():
    spheres = SphereObstacles([[1.0, 2.0, 3.0]], [[0.5, -1.0, 0.0]], [0.2])
    state = ScriptedSource(spheres).sample(2.0)
    assert np.allclose(state.p_WO, [[2.0, 0.0, 3.0]]) and state.stamp_s == 2.0


def test_scripted_noise_is_seeded():
    spheres = SphereObstacles([[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], [0.2])
    a = ScriptedSource(spheres, 0.01, seed=3).sample(1.0).p_WO
    b = ScriptedSource(spheres, 0.01, seed=3).sample(1.0).p_WO
    assert np.array_equal(a, b) and not np.allclose(a, 0.0)


def test_kalman_recovers_the_velocity_from_noisy_positions():
    rng = np.random.default_rng(0)
    tracker = ConstantVelocityTracker(KalmanParams(0.1, 0.01, 1.0, 1.0))
    p0, v = np.array([1.0, -1.0, 0.5]), np.array([-0.4, 0.3, 0.0])
    for k in range(200):
        t = 0.01 * k
        tracker.update('a', p0 + v * t + rng.normal(0, 0.01, 3), 0.2, t)
    estimate = tracker.estimate(2.0)
    assert np.linalg.norm(estimate.v_WO[0] - v) < 0.05
    assert np.linalg.norm(estimate.at(2.0).p_WO[0] - (p0 + v * 1.99)) < 0.02


def test_tracks_time_out():
    tracker = ConstantVelocityTracker(KalmanParams(track_timeout_s=0.5))
    tracker.update('a', [0.0, 0.0, 0.0], 0.1, 0.0)
    assert tracker.estimate(0.4).count == 1 and tracker.estimate(1.0).count == 0


@pytest.mark.parametrize(
    'position, radius', [([np.nan, 0.0, 0.0], 0.1), ([0.0, 0.0], 0.1), ([0.0, 0.0, 0.0], -1.0)]
)
def test_bad_detections_are_rejected(position, radius):
    with pytest.raises(InputError):
        ConstantVelocityTracker(KalmanParams()).update('a', position, radius, 0.0)
