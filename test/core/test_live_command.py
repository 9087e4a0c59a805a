"""Live end-effector commands: twist shaping, online path to goals, status (hypothesis)."""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.live_command import (
    STATUS,
    LiveLimits,
    LiveMotion,
    LiveTrajectory,
    clamp_norm,
    status_code,
)

DT = st.sampled_from([1e-3, 2e-3, 4e-3, 1e-2])
VEC = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array)
LIMITS = st.builds(
    LiveLimits,
    max_speed_m_s=st.floats(0.05, 1.0),
    max_angular_speed_rad_s=st.just(1.0),
    max_acceleration_m_s2=st.floats(0.2, 5.0),
    timeout_s=st.floats(0.02, 0.2),
    goal_tolerance_m=st.just(1e-3),
)


def _steps_within_bounds(motion, dt, p0, v0):
    lim = motion.limits
    assert np.linalg.norm(motion.v - v0) <= lim.max_acceleration_m_s2 * dt * (1 + 1e-9)
    assert np.linalg.norm(motion.p - p0) <= lim.max_speed_m_s * dt * (1 + 1e-9)
    assert np.linalg.norm(motion.v) <= lim.max_speed_m_s * (1 + 1e-9)


@settings(max_examples=60, deadline=None)
@given(LIMITS, DT, VEC, st.integers(1, 300))
def test_a_stopped_twist_stream_decays_to_zero_within_the_acceleration_bound(lim, dt, v_cmd, n):
    motion = LiveMotion(lim, np.zeros(3))
    for k in range(n):  # the stream, one twist per period
        motion.set_twist(v_cmd, k * dt)
        motion.advance(k * dt, dt)
    speed = np.linalg.norm(motion.v)
    t_last = (n - 1) * dt
    # after the stream stops: nothing changes until the timeout, then a bounded deceleration
    k, speeds = n, []
    while True:
        t = k * dt
        p0, v0 = motion.p.copy(), motion.v.copy()
        motion.advance(t, dt)
        _steps_within_bounds(motion, dt, p0, v0)
        speeds.append(np.linalg.norm(motion.v))
        if t - t_last > lim.timeout_s and not np.any(motion.v):
            break
        k += 1
        assert k < n + 10**5
    assert motion.stale
    # the command still holds until the timeout; then rest within peak speed / a (+ rounding)
    peak = max([speed, *speeds])
    assert (k * dt - t_last) <= lim.timeout_s + peak / lim.max_acceleration_m_s2 + 2 * dt
    i_peak = int(np.argmax(speeds))
    after = speeds[i_peak:]
    assert all(b <= a + 1e-12 for a, b in zip(after, after[1:], strict=False))


@settings(max_examples=40, deadline=None)
@given(LIMITS, DT, st.lists(VEC, min_size=1, max_size=4), st.integers(0, 200))
def test_every_goal_of_a_sequence_is_reached_and_preemption_is_continuous(lim, dt, goals, cut):
    motion = LiveMotion(lim, np.zeros(3))
    for i, goal in enumerate(goals):
        motion.set_goal(goal * 0.5)  # pre-empts the previous goal `cut` periods in
        budget = cut if i < len(goals) - 1 else 10**6
        for k in range(budget):
            p0, v0 = motion.p.copy(), motion.v.copy()
            motion.advance(k * dt, dt)
            _steps_within_bounds(motion, dt, p0, v0)
            if motion.goal_reached:
                break
            assert k < 10**5 - 1
    assert motion.goal_reached
    assert np.linalg.norm(motion.p - goals[-1] * 0.5) <= lim.goal_tolerance_m


@settings(max_examples=30, deadline=None)
@given(LIMITS, DT, VEC)
def test_from_rest_the_path_is_the_straight_line(lim, dt, goal):
    start = np.array([0.1, -0.2, 0.3])
    motion = LiveMotion(lim, start)
    motion.set_goal(goal)
    axis = goal - start
    for k in range(10**5):
        motion.advance(k * dt, dt)
        off = motion.p - start
        if np.linalg.norm(axis) > 0:
            lateral = off - axis * (off @ axis) / (axis @ axis)
            assert np.linalg.norm(lateral) <= 1e-9
        if motion.goal_reached:
            break
    assert motion.goal_reached


def test_twist_is_clamped_to_the_speed_bound():
    lim = LiveLimits(max_speed_m_s=0.2, max_acceleration_m_s2=100.0)
    motion = LiveMotion(lim, np.zeros(3))
    for k in range(50):
        motion.set_twist(np.array([3.0, 4.0, 0.0]), k * 0.01)
        motion.advance(k * 0.01, 0.01)
    np.testing.assert_allclose(motion.v, [0.12, 0.16, 0.0], atol=1e-12)


def test_trajectory_anchors_at_the_first_state_and_advances_once_per_time():
    traj = LiveTrajectory(LiveLimits(), 0.01)
    with pytest.raises(ConfigError):
        traj.sample(0.0)
    built = traj.build(np.array([1.0, 2.0, 3.0]))
    built.motion.set_goal(np.array([1.0, 2.0, 4.0]))
    x0, _, _ = traj.sample(0.0)
    np.testing.assert_array_equal(x0, [1.0, 2.0, 3.0])
    x1, v1, a1 = traj.sample(0.01)
    assert x1[2] > 3.0 and v1[2] > 0.0 and a1[2] > 0.0
    np.testing.assert_array_equal(traj.sample(0.01)[0], x1)


def test_status_most_severe_first_and_bad_limits():
    assert status_code(True, True, True, True) == STATUS['INVALID']
    assert status_code(False, True, True, True) == STATUS['STALE_COMMAND']
    assert status_code(False, False, True, True) == STATUS['TASK_SCALED']
    assert status_code(False, False, False, True) == STATUS['JOINT_BOUND'] == 6
    assert status_code(False, False, False, False) == STATUS['NO_WARNING'] == 0
    with pytest.raises(ConfigError, match='command_in.max_speed_m_s'):
        LiveLimits(max_speed_m_s=0.0)
    np.testing.assert_array_equal(clamp_norm(np.array([3.0, 4.0]), 10.0), [3.0, 4.0])
