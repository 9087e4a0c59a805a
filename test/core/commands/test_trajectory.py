"""Tests of collidability_ros.core.commands.trajectory: derivatives, rest phases, sampling."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from collidability_ros.core.commands.trajectory import BangBangLine, ConstantVelocityLine
from collidability_ros.core.exceptions import ConfigError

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


def assert_identical(a, b):
    """Same shape, NaN at the same places and every other entry bit for bit (signed zeros)."""
    assert a.shape == b.shape and a.dtype == b.dtype == np.float64
    nan = np.isnan(a)
    np.testing.assert_array_equal(nan, np.isnan(b))
    np.testing.assert_array_equal(a[~nan].view(np.uint64), b[~nan].view(np.uint64))


# Around the motion, its edges and halfway point exactly, signed zeros and non-finite times.
times = st.lists(
    st.one_of(
        st.floats(-1.0, 6.0),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from(['start', 'half', 'end', -0.0, 0.0]),
    ),
    min_size=1,
    max_size=40,
)
signed_vectors = st.lists(
    st.one_of(st.floats(-3.0, 3.0), st.sampled_from([-0.0, 0.0])), min_size=3, max_size=3
)


def resolve_times(raw, duration):
    """The drawn times with the named ones replaced by 0, duration / 2 and duration."""
    named = {'start': 0.0, 'half': 0.5 * duration, 'end': duration}
    return [named[t] if isinstance(t, str) else t for t in raw]


def assert_scalar_sampling_is_the_array_path(traj, raw_times):
    ts = resolve_times(raw_times, traj.duration_s)
    batch = traj.sample(np.array(ts))
    for k, t in enumerate(ts):
        for scalar_time in (t, np.float64(t), np.array(t)):
            for b, s in zip(batch, traj.sample(scalar_time), strict=True):
                assert_identical(s, b[k])


@settings(max_examples=300, deadline=None)
@given(
    start=signed_vectors,
    velocity=signed_vectors,
    duration=st.floats(0.1, 5.0),
    raw_times=times,
)
def test_constant_velocity_line_scalar_path_is_bit_identical(start, velocity, duration, raw_times):
    line = ConstantVelocityLine(tuple(start), tuple(velocity), duration)
    assert_scalar_sampling_is_the_array_path(line, raw_times)


@settings(max_examples=300, deadline=None)
@given(
    start=signed_vectors,
    direction=signed_vectors.filter(lambda u: np.linalg.norm(u) > 1e-3),
    accel=st.floats(0.1, 5.0),
    duration=st.floats(0.1, 5.0),
    raw_times=times,
)
def test_bang_bang_line_scalar_path_is_bit_identical(start, direction, accel, duration, raw_times):
    traj = BangBangLine(tuple(start), tuple(direction), accel, duration)
    assert_scalar_sampling_is_the_array_path(traj, raw_times)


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
