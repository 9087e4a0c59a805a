"""Tests of collidability_ros.core.trajectory: derivatives, rest phases, vectorised sampling."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.trajectory import BangBangLine, ConstantVelocityLine

vectors = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)


def central_difference(f, t, h=1e-6):
    """(f(t + h) - f(t - h)) / 2h."""
    return (f(t + h) - f(t - h)) / (2 * h)


@settings(max_examples=200, deadline=None)
@given(start=vectors, velocity=vectors, duration=st.floats(0.1, 5.0), frac=st.floats(0.01, 0.99))
def test_constant_velocity_line(start, velocity, duration, frac):
    line = ConstantVelocityLine(tuple(start), tuple(velocity), duration)
    t = frac * duration
    x, xdot, xddot = line.sample(t)
    np.testing.assert_allclose(x, np.array(start) + t * np.array(velocity), atol=1e-12)
    np.testing.assert_allclose(xdot, velocity)
    np.testing.assert_allclose(central_difference(lambda s: line.sample(s)[0], t), xdot, atol=1e-6)
    np.testing.assert_array_equal(xddot, 0.0)
    end = np.array(start) + duration * np.array(velocity)
    for after in (duration, duration + 1.0):
        x, xdot, _ = line.sample(after)
        np.testing.assert_allclose(x, end, atol=1e-12)
        np.testing.assert_array_equal(xdot, 0.0)
    x, xdot, _ = line.sample(-1.0)
    np.testing.assert_array_equal(x, start)
    np.testing.assert_array_equal(xdot, 0.0)


@settings(max_examples=200, deadline=None)
@given(
    start=vectors,
    direction=vectors.filter(lambda u: np.linalg.norm(u) > 1e-3),
    accel=st.floats(0.1, 5.0),
    duration=st.floats(0.1, 5.0),
    frac=st.floats(0.01, 0.99).filter(lambda f: abs(f - 0.5) > 1e-3),
)
def test_bang_bang_line_is_rest_to_rest_with_consistent_derivatives(
    start, direction, accel, duration, frac
):
    traj = BangBangLine(tuple(start), tuple(direction), accel, duration)
    u = np.array(direction) / np.linalg.norm(direction)
    t = frac * duration
    x, xdot, xddot = traj.sample(t)
    np.testing.assert_allclose(central_difference(lambda s: traj.sample(s)[0], t), xdot, atol=1e-5)
    np.testing.assert_allclose(
        central_difference(lambda s: traj.sample(s)[1], t), xddot, atol=1e-5
    )
    np.testing.assert_allclose(xddot, (accel if frac < 0.5 else -accel) * u, atol=1e-12)
    np.testing.assert_allclose(np.cross(x - np.array(start), u), 0.0, atol=1e-9)
    x_end, v_end, a_end = traj.sample(duration)
    np.testing.assert_allclose(x_end, np.array(start) + accel * duration**2 / 4 * u, atol=1e-9)
    np.testing.assert_allclose(v_end, 0.0, atol=1e-12)
    np.testing.assert_array_equal(a_end, 0.0)
    _, v_peak, _ = traj.sample(duration / 2)
    np.testing.assert_allclose(np.linalg.norm(v_peak), accel * duration / 2, rtol=1e-12)
    x0, v0, a0 = traj.sample(-0.5)
    np.testing.assert_array_equal(x0, start)
    np.testing.assert_array_equal(v0, 0.0)
    np.testing.assert_array_equal(a0, 0.0)


def test_vectorised_sampling_equals_scalar_sampling():
    trajectories = [
        ConstantVelocityLine((0.1, 0.2, 0.3), (-1.0, 1.0, 0.0), 2.0),
        BangBangLine((0.1, 0.2, 0.3), (-1.0, 1.0, 0.0), np.sqrt(2.0), 2.0),
    ]
    times = np.linspace(-0.5, 2.5, 61)
    for traj in trajectories:
        batch = traj.sample(times)
        for k, t in enumerate(times):
            for b, s in zip(batch, traj.sample(t), strict=True):
                np.testing.assert_array_equal(b[k], s)
        assert batch[0].shape == (61, 3)


def test_paper_dynamic_case_has_unit_components():
    traj = BangBangLine((0.0, 0.0, 0.0), (-1.0, 1.0, 0.0), np.sqrt(2.0), 2.0)
    np.testing.assert_allclose(traj.sample(0.5)[2], [-1.0, 1.0, 0.0])
    np.testing.assert_allclose(traj.sample(1.5)[2], [1.0, -1.0, 0.0])
    np.testing.assert_allclose(traj.end_p_WE, [-1.0, 1.0, 0.0])


def test_invalid_parameters():
    with pytest.raises(ConfigError):
        ConstantVelocityLine((0.0, 0.0), (1.0, 0.0, 0.0), 1.0)
    with pytest.raises(ConfigError):
        ConstantVelocityLine((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.0)
    with pytest.raises(ConfigError):
        BangBangLine((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, 1.0)
    with pytest.raises(ConfigError):
        BangBangLine((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), -1.0, 1.0)
    with pytest.raises(ConfigError):
        BangBangLine((0.0, 0.0, np.nan), (1.0, 0.0, 0.0), 1.0, 1.0)
