"""Live end-effector commands: twist shaping (linear and angular), online path to goals, status."""

from dataclasses import replace
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.commands.live_command import (
    STATUS,
    LiveLimits,
    LiveMotion,
    LiveTrajectory,
    clamp_norm,
    fixed_frames,
    status_code,
)
from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.control.controller import RedundancyController
from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.model.obstacles import SphereObstacles

REPO = Path(__file__).resolve().parents[3]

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


@settings(max_examples=25, deadline=None)
@given(LIMITS, DT, st.lists(VEC, min_size=1, max_size=3), st.integers(0, 150))
def test_the_dynamic_laws_filtered_path_keeps_line_and_bounds_with_continuous_acceleration(
    lim, dt, goals, cut
):
    """Pose goals through the filter: bounds kept, acceleration continuous, goals reached.

    Speed and acceleration bounds hold, the acceleration steps are bounded by the filter's
    kernel (the raw plan's jump by a_max at once), the path from rest is the straight line.
    """
    tau = 5 * dt
    start = np.array([0.1, -0.2, 0.3])
    raw, smooth = LiveTrajectory(lim, dt), LiveTrajectory(lim, dt, smoothing_time_s=tau)
    for traj in (raw, smooth):
        traj.build(start)
    alpha = 1.0 - np.exp(-dt / tau)
    # The two-stage kernel alpha^2 (k + 1) (1 - alpha)^k: its peak bounds the acceleration steps.
    h_max = max(alpha**2 * (k + 1) * (1 - alpha) ** k for k in range(2000))
    a_max = lim.max_acceleration_m_s2
    jumps = {'raw': 0.0, 'smooth': 0.0}
    last = {'raw': np.zeros(3), 'smooth': np.zeros(3)}
    k = 0
    for i, goal in enumerate(goals):
        for traj in (raw, smooth):
            traj.motion.set_goal(start + goal * 0.3)
        budget = cut if i < len(goals) - 1 else int(30.0 / dt)
        for _ in range(budget):
            k += 1
            for name, traj in (('raw', raw), ('smooth', smooth)):
                p, v, a = traj.sample(k * dt)
                jumps[name] = max(jumps[name], float(np.linalg.norm(a - last[name])))
                last[name] = a
                assert np.linalg.norm(v) <= lim.max_speed_m_s * (1 + 1e-9)
            # One landing step of the plan may change its velocity by 2 a_max dt.
            assert np.linalg.norm(a) <= a_max * (1 + 2 * h_max) + 1e-9
            if i == 0:  # from rest: on the straight line to the first goal
                axis, off = goal, p - start
                lateral = off - axis * (off @ axis) / (axis @ axis) if axis @ axis else off
                assert np.linalg.norm(lateral) <= 1e-9
            if i == len(goals) - 1 and raw.motion.goal_reached:
                if np.linalg.norm(p - raw.motion.goal) <= lim.goal_tolerance_m:
                    break
    assert jumps['smooth'] <= 4 * a_max * h_max * (1 + 1e-9)
    assert np.linalg.norm(p - (start + goals[-1] * 0.3)) <= lim.goal_tolerance_m
    if np.linalg.norm(goals[0]) * 0.3 > lim.max_speed_m_s * dt:  # the raw plan starts at once
        assert jumps['raw'] >= a_max * (1 - 1e-9) > jumps['smooth']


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
    assert status_code(False, True, True, True, 5) == STATUS['HALT_FOR_COLLISION'] == 5
    assert status_code(False, False, True, True, 4) == STATUS['DECELERATE_FOR_COLLISION'] == 4
    assert status_code(True, False, False, False, 5) == STATUS['INVALID']
    with pytest.raises(ConfigError, match='command_in.max_speed_m_s'):
        LiveLimits(max_speed_m_s=0.0)
    np.testing.assert_array_equal(clamp_norm(np.array([3.0, 4.0]), 10.0), [3.0, 4.0])


ANGULAR_LIMITS = st.builds(
    LiveLimits,
    max_speed_m_s=st.floats(0.05, 1.0),
    max_angular_speed_rad_s=st.floats(0.2, 3.0),
    max_acceleration_m_s2=st.floats(0.2, 5.0),
    timeout_s=st.floats(0.02, 0.2),
    goal_tolerance_m=st.just(1e-3),
)
AXIS = VEC.filter(lambda x: np.linalg.norm(x) > 0.1).map(lambda x: x / np.linalg.norm(x))


@settings(max_examples=60, deadline=None)
@given(ANGULAR_LIMITS, DT, AXIS, st.floats(0.1, 10.0), st.integers(1, 300))
def test_an_angular_twist_turns_the_orientation_within_bounds_and_halts_when_stale(
    lim, dt, axis, size, n
):
    """Constant axis: the orientation turns about it by the integral of |w|; bounded shaping."""
    R0 = pin.exp3(np.array([0.3, -0.2, 0.1]))
    motion = LiveMotion(lim, np.zeros(3), R0)
    alpha = lim.max_angular_acceleration_rad_s2
    angle, k, t_last = 0.0, 0, (n - 1) * dt
    while True:
        if k < n:  # the stream, one twist per period, then nothing
            motion.set_twist(np.zeros(3), k * dt, axis * size)
        w0 = motion.w.copy()
        motion.advance(k * dt, dt)
        assert np.linalg.norm(motion.w - w0) <= alpha * dt * (1 + 1e-9)
        assert np.linalg.norm(motion.w) <= lim.max_angular_speed_rad_s * (1 + 1e-9)
        np.testing.assert_allclose(np.cross(motion.w, axis), 0.0, atol=1e-12)
        angle += float(motion.w @ axis) * dt
        if k * dt - t_last > lim.timeout_s and not np.any(motion.w):
            break
        k += 1
        assert k < n + 10**5
    assert motion.stale and not np.any(motion.v)
    np.testing.assert_allclose(motion.R, pin.exp3(axis * angle) @ R0, atol=1e-9)
    peak = min(size, lim.max_angular_speed_rad_s)
    assert k * dt - t_last <= lim.timeout_s + peak / alpha + 2 * dt


def test_linear_and_angular_parts_take_the_same_time_to_full_speed_and_to_rest():
    lim = LiveLimits(max_speed_m_s=0.2, max_angular_speed_rad_s=1.5, max_acceleration_m_s2=0.8)
    assert lim.max_angular_acceleration_rad_s2 == pytest.approx(0.8 * 1.5 / 0.2)
    motion, dt = LiveMotion(lim, np.zeros(3), np.eye(3)), 1e-3
    v_cmd, w_cmd = np.array([0.0, 0.0, 1.0]), np.array([5.0, 0.0, 0.0])  # both over the bounds
    ratios = []
    for k in range(600):
        motion.set_twist(v_cmd, k * dt, w_cmd)
        motion.advance(k * dt, dt)
        ratios.append((motion.v[2] / 0.2, motion.w[0] / 1.5))
    ratios = np.array(ratios)
    np.testing.assert_allclose(ratios[:, 0], ratios[:, 1], atol=1e-9)
    assert ratios[0, 0] == pytest.approx(0.8 * dt / 0.2) and ratios[-1, 0] == pytest.approx(1.0)
    for k in range(600, 1200):  # stale: both decay together
        motion.advance(k * dt, dt)
        np.testing.assert_allclose(motion.v[2] / 0.2, motion.w[0] / 1.5, atol=1e-9)
    assert not np.any(motion.v) and not np.any(motion.w)


def test_a_goal_orientation_is_taken_at_once_and_hold_keeps_it():
    traj = LiveTrajectory(LiveLimits(), 0.01)
    R_start = pin.exp3(np.array([0.0, 0.0, 0.4]))
    traj.R_start = R_start
    traj.build(np.zeros(3))
    np.testing.assert_array_equal(traj.R_WE_d, R_start)
    R_goal = pin.exp3(np.array([0.2, 0.1, 0.0]))
    traj.motion.set_twist(np.zeros(3), 0.0, np.array([0.0, 0.0, 1.0]))
    traj.sample(0.0), traj.sample(0.01)
    assert np.linalg.norm(traj.omega_WE_d) > 0.0
    traj.motion.set_goal(np.zeros(3))
    traj.R_WE_d = R_goal
    np.testing.assert_array_equal(traj.R_WE_d, R_goal)
    for k in range(2, 50):
        traj.sample(k * 0.01)
    np.testing.assert_allclose(traj.R_WE_d, R_goal, atol=1e-15)
    np.testing.assert_array_equal(traj.omega_WE_d, np.zeros(3))
    traj.reset()
    assert traj.motion is None


def test_frames_fixed_to_the_world_on_the_panda():
    robot = load_scenario(REPO / 'config' / 'panda_kinematic.yaml').controller.robot
    frames = fixed_frames(robot.model)
    assert {'universe', 'panda_link0'} <= set(frames)
    assert 'panda_link1' not in frames and robot.ee_frame not in frames
    data = robot.create_data()
    for _ in range(3):  # fixed: the same placement in any configuration
        q = pin.randomConfiguration(robot.model)
        pin.framesForwardKinematics(robot.model, data, q)
        for name, M in frames.items():
            M_q = data.oMf[robot.model.getFrameId(name)]
            np.testing.assert_allclose(M_q.homogeneous, M.homogeneous, atol=1e-12)


def test_the_panda_hand_follows_an_angular_twist_and_comes_to_rest_on_the_desired_orientation():
    """Orientation task: with the angular feed-forward, a lag of one period's turn, then none.

    Through the error alone (no feed-forward) the lag would be w / K, 12x more here.
    """
    scenario = load_scenario(REPO / 'config' / 'panda_kinematic.yaml')
    robot, config = scenario.controller.robot, scenario.controller.controller
    dt, w = 4e-3, np.array([0.0, 0.0, 0.5])
    gain = config.kinematic.position_gain_per_s
    live = LiveTrajectory(LiveLimits(), dt)
    q, v = scenario.plant.q0.copy(), np.zeros(robot.nv)
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, q)
    live.R_start = data.oMf[robot.ee_frame_id].rotation.copy()
    cfg = replace(config, trajectory=live, orientation=True, control_period_s=dt)
    controller = RedundancyController(robot, cfg)
    far = SphereObstacles([[5.0, 5.0, 5.0]], [[0.0, 0.0, 0.0]], [0.1])
    errors = []
    for k in range(int(2.0 / dt)):
        out = controller.step(k * dt, q, v, far)
        if 1 <= k < int(1.0 / dt):
            live.motion.set_twist(np.zeros(3), k * dt, w)
        v = out.command
        q = pin.integrate(robot.model, q, v * dt)
        pin.framesForwardKinematics(robot.model, data, q)
        R = data.oMf[robot.ee_frame_id].rotation
        errors.append(np.linalg.norm(pin.log3(live.R_WE_d @ R.T)))
    turned = pin.log3(live.R_WE_d @ live.R_start.T)
    assert turned[2] > 0.45 and np.linalg.norm(turned[:2]) < 1e-9  # ~0.5 rad about z
    assert max(errors) <= 1.1 * np.linalg.norm(w) * dt < 0.1 * np.linalg.norm(w) / gain
    assert errors[-1] < 1e-6
