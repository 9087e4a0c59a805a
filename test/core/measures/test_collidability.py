"""Collidability measure: finite-difference gradients, continuity and degenerate cases."""

from dataclasses import fields

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.measures.collidability import (
    CollidabilityParams,
    Region,
    collidability,
    primary_motion,
)
from collidability_ros.core.model.obstacles import SphereObstacles
from collidability_ros.core.model.robot import EllipsoidKinematics, RobotModel, paper_arm_urdf_path

ROBOT = RobotModel.from_urdf(paper_arm_urdf_path(), 'ee', None)
PARAMS = CollidabilityParams(phi_max_rad=1.0)
FD_STEP = 1e-6
# Relative tolerance of the exact gradient against central differences (truncation ~ step^2,
# round-off ~ 1e-16 / step), scaled by 1 + |gradient|.
FD_TOL = 1e-5


def evaluate(q, obstacles, xdot_d, params=PARAMS):
    data = ROBOT.create_data()
    kin = ROBOT.ellipsoid_kinematics(data, q)
    J = pin.getFrameJacobian(ROBOT.model, data, ROBOT.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    return collidability(kin, obstacles, primary_motion(J[:3], J[3:], xdot_d), params)


def finite_difference(q, obstacles, xdot_d, params=PARAMS):
    grad = np.zeros(ROBOT.nv)
    for k in range(ROBOT.nv):
        dq = np.zeros(ROBOT.nv)
        dq[k] = FD_STEP
        plus = evaluate(pin.integrate(ROBOT.model, q, dq), obstacles, xdot_d, params).value
        minus = evaluate(pin.integrate(ROBOT.model, q, -dq), obstacles, xdot_d, params).value
        grad[k] = (plus - minus) / (2.0 * FD_STEP)
    return grad


def far_from_region_boundaries(result, params=PARAMS, margin=1e-3):
    """No pair within ``margin`` [rad] of the cone boundary or of phi_max."""
    phi = result.pairs.miss_angle_rad
    return bool(np.all(np.abs(phi) > margin) and np.all(np.abs(phi - params.phi_max_rad) > margin))


def aimed_obstacles(rng, q, count=3):
    """Spheres heading towards (or near) random link centres, so that cones are populated."""
    kin = ROBOT.ellipsoid_kinematics(ROBOT.create_data(), q)
    target = kin.p_WC[rng.integers(0, len(kin.a), count)] + rng.normal(0, 0.1, (count, 3))
    start = target + rng.normal(0, 1.5, (count, 3))
    speed = rng.uniform(0.5, 2.0)
    return SphereObstacles(start, (target - start) * speed, rng.uniform(0.1, 0.3, count))


@pytest.mark.parametrize('seed', range(40))
def test_exact_gradient_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    # Finite differences across a region boundary measure a kink: redraw such scenes.
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, ROBOT.nq)
        obstacles = aimed_obstacles(rng, q)
        xdot_d = rng.normal(0, 0.5, 3)
        result = evaluate(q, obstacles, xdot_d)
        if far_from_region_boundaries(result):
            break
    assert far_from_region_boundaries(result)
    fd = finite_difference(q, obstacles, xdot_d)
    assert np.all(np.abs(fd - result.gradient) <= FD_TOL * (1.0 + np.abs(fd).max()))


def test_gradient_test_population_covers_cone_and_spline():
    """The random scenes above really exercise both the cone and the spline formulas."""
    regions = []
    for seed in range(40):
        rng = np.random.default_rng(seed)
        q = rng.uniform(-np.pi, np.pi, ROBOT.nq)
        regions.append(evaluate(q, aimed_obstacles(rng, q), rng.normal(0, 0.5, 3)).pairs.region)
    counts = np.bincount(np.concatenate([r.ravel() for r in regions]), minlength=5)
    assert counts[Region.CONE] > 20 and counts[Region.SPLINE] > 20


def single_pair(x_c, v_c, radius=0.2, params=PARAMS):
    """Link 1 of the stretched arm at q = 0 (centre (0.5, 0, 0), axis x) against one sphere."""
    q = np.zeros(ROBOT.nq)
    full = ROBOT.ellipsoid_kinematics(ROBOT.create_data(), q)
    kin = EllipsoidKinematics(*(getattr(full, f.name)[:1] for f in fields(full)))
    p = kin.p_WC[0] + np.asarray(x_c, float)
    obstacles = SphereObstacles([p], [v_c], [radius])
    motion = primary_motion(np.eye(3, ROBOT.nv), np.zeros((3, ROBOT.nv)), np.zeros(3))
    result = collidability(kin, obstacles, motion, params)
    return result, result.pairs.value[0, 0], Region(result.pairs.region[0, 0])


def test_head_on_distance_is_gap_between_surfaces():
    # Along the link's y axis (semi-axis b), the predicted distance is the surface gap.
    gap = 1.0
    b = ROBOT.ellipsoids[0].b
    _, c, region = single_pair([0.0, b + 0.2 + gap, 0.0], [0.0, -1.0, 0.0])
    assert region == Region.CONE
    assert c == pytest.approx(1.0 / np.hypot(gap, PARAMS.distance_floor_m), rel=1e-9)


def test_distance_does_not_depend_on_speed():
    _, slow, _ = single_pair([0.3, 1.5, 0.2], [0.0, -0.1, 0.0])
    _, fast, _ = single_pair([0.3, 1.5, 0.2], [0.0, -10.0, 0.0])
    assert slow == pytest.approx(fast, rel=1e-12)


def test_moving_away_is_ignored():
    _, c, region = single_pair([0.0, 0.5, 0.0], [0.0, 1.0, 0.0])
    assert region == Region.FAR and c == 0.0


def rotate_about_z(v, angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]])


def miss_angle_sweep(x_c, angles):
    values, phis = [], []
    for angle in angles:
        result, c, _ = single_pair(x_c, rotate_about_z(-np.asarray(x_c, float), angle))
        values.append(c)
        phis.append(result.pairs.miss_angle_rad[0, 0])
    return np.array(values), np.array(phis)


def test_continuous_across_cone_boundary_and_phi_max():
    x_c = np.array([0.0, 1.5, 0.0])
    angles = np.linspace(0.0, 2.0, 20001)
    values, phis = miss_angle_sweep(x_c, angles)
    for boundary in (0.0, PARAMS.phi_max_rad):
        k = int(np.argmin(np.abs(phis - boundary)))
        assert np.sign(phis[k - 5] - boundary) != np.sign(phis[k + 5] - boundary)
        # Values on either side of the boundary differ by no more than the sweep's resolution.
        slope = np.max(np.abs(np.diff(values[k - 50 : k - 10]))) + 1e-12
        assert abs(values[k + 1] - values[k - 1]) < 50 * slope + 1e-9
    assert values[-1] == 0.0


def test_contact_pushes_apart():
    result, c, region = single_pair([0.0, 0.1, 0.0], [1.0, 0.0, 0.0])
    assert region == Region.CONTACT
    assert c >= 1.0 / PARAMS.distance_floor_m
    # Descending C moves link 1 away from the obstacle (which sits at +y of it).
    kin = ROBOT.ellipsoid_kinematics(ROBOT.create_data(), np.zeros(ROBOT.nq))
    v_link = kin.J_lin[0] @ (-result.gradient)  # link 1's centre, descending C
    assert v_link[1] < 0.0


def test_no_relative_motion_gives_zero():
    result, c, region = single_pair([0.0, 1.0, 0.0], [0.0, 0.0, 0.0])
    assert region == Region.STILL and c == 0.0
    assert np.all(result.gradient == 0.0)


def test_beyond_phi_max_gradient_is_zero():
    result, c, region = single_pair([0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
    assert region == Region.FAR and c == 0.0 and np.all(result.gradient == 0.0)


def test_no_obstacles():
    q = np.array([0.1, 0.5, 0.3, 0.7])
    result = evaluate(q, SphereObstacles.empty(), np.zeros(3))
    assert result.value == 0.0 and result.gradient.shape == (ROBOT.nv,)


@pytest.mark.parametrize('bad', [0.0, -0.1, np.pi / 2, 2.0, float('nan')])
def test_phi_max_validated(bad):
    with pytest.raises(ConfigError, match='phi_max_rad'):
        CollidabilityParams(phi_max_rad=bad)


vectors = st.lists(st.floats(-3, 3, allow_nan=False), min_size=3, max_size=3)


@settings(max_examples=300, deadline=None)
@given(x_c=vectors, v_c=vectors, radius=st.floats(0.01, 0.5))
def test_values_finite_nonnegative_and_bounded(x_c, v_c, radius):
    result, c, region = single_pair(x_c, v_c, radius)
    assert np.isfinite(c) and c >= 0.0 and np.all(np.isfinite(result.gradient))
    if region != Region.CONTACT:
        assert c <= 1.0 / PARAMS.distance_floor_m * (1 + 1e-12)


@settings(max_examples=200, deadline=None)
@given(x_c=vectors, v_c=vectors, angle=st.floats(-np.pi, np.pi))
def test_invariant_to_rotating_the_scene_about_the_link_axis(x_c, v_c, angle):
    # Link 1 at q = 0 lies along world x: rotating obstacle position and velocity about it
    # leaves the (rotationally symmetric) problem unchanged.
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    _, c0, r0 = single_pair(x_c, v_c)
    _, c1, r1 = single_pair(R @ np.asarray(x_c), R @ np.asarray(v_c))
    assert c1 == pytest.approx(c0, rel=1e-9, abs=1e-9)


def test_paper_gradient_points_like_exact_on_average():
    """Eq. 35-39 is an approximation: it must still mostly agree in direction."""
    cosines = []
    for seed in range(60):
        rng = np.random.default_rng(1000 + seed)
        q = rng.uniform(-np.pi, np.pi, ROBOT.nq)
        obstacles = aimed_obstacles(rng, q)
        xdot_d = rng.normal(0, 0.5, 3)
        exact = evaluate(q, obstacles, xdot_d).gradient
        paper = evaluate(
            q, obstacles, xdot_d, CollidabilityParams(phi_max_rad=1.0, gradient='paper')
        ).gradient
        if np.linalg.norm(exact) > 1e-9:
            cosines.append(paper @ exact / (np.linalg.norm(paper) * np.linalg.norm(exact)))
    assert np.median(cosines) > 0.5


# --- transition 'smooth': C1 across the collision-cone boundary --------------------------------

SMOOTH = CollidabilityParams(phi_max_rad=1.0, transition='smooth', transition_band_rad=0.3)


def in_band(result, params, margin=1e-3):
    """Pairs strictly inside (-band, 0), a margin away from 0 (band_eff may be smaller)."""
    phi = result.pairs.miss_angle_rad
    region = result.pairs.region
    return (region == Region.CONE) & (phi < -margin) & (phi > -params.transition_band_rad)


@pytest.mark.parametrize('seed', range(25))
def test_smooth_exact_gradient_matches_finite_differences_in_the_band(seed):
    rng = np.random.default_rng(1000 + seed)
    # Scenes with a pair inside the band and none within 1e-3 rad of a kink (0, phi_max and
    # the band's edge -band; the edge -alpha/2, where it is nearer, is not avoided: it is C1).
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, ROBOT.nq)
        obstacles = aimed_obstacles(rng, q)
        xdot_d = rng.normal(0, 0.5, 3)
        result = evaluate(q, obstacles, xdot_d, SMOOTH)
        phi = result.pairs.miss_angle_rad
        edge_far = np.all(np.abs(phi + SMOOTH.transition_band_rad) > 1e-3)
        if np.any(in_band(result, SMOOTH)) and far_from_region_boundaries(result) and edge_far:
            break
    assert np.any(in_band(result, SMOOTH))
    fd = finite_difference(q, obstacles, xdot_d, SMOOTH)
    assert np.all(np.abs(fd - result.gradient) <= FD_TOL * (1.0 + np.abs(fd).max()))


@pytest.mark.parametrize('seed', range(10))
def test_smooth_equals_paper_outside_the_band(seed):
    """Values of the pairs outside the band; the gradient when every pair is outside it.

    A scene of six spheres has some pair in the band (it did in 10 of 10 seeds), so the
    gradient is compared on a second scene of one or two spheres, redrawn until none of its
    pairs is in the band and one is in the spline (the smooth transition leaves the spline's
    gradient as it is: a gradient that is not 0).
    """
    rng = np.random.default_rng(2000 + seed)
    q = rng.uniform(-np.pi, np.pi, ROBOT.nq)
    obstacles = aimed_obstacles(rng, q, count=6)
    xdot_d = rng.normal(0, 0.5, 3)
    paper = evaluate(q, obstacles, xdot_d, PARAMS)
    smooth = evaluate(q, obstacles, xdot_d, SMOOTH)
    outside = ~in_band(paper, SMOOTH, margin=0.0)
    assert np.array_equal(paper.pairs.region, smooth.pairs.region)
    assert np.array_equal(paper.pairs.value[outside], smooth.pairs.value[outside])
    for _ in range(500):
        q = rng.uniform(-np.pi, np.pi, ROBOT.nq)
        obstacles = aimed_obstacles(rng, q, count=int(rng.integers(1, 3)))
        xdot_d = rng.normal(0, 0.5, 3)
        paper = evaluate(q, obstacles, xdot_d, PARAMS)
        spline = paper.pairs.region == Region.SPLINE
        if not np.any(in_band(paper, SMOOTH, margin=0.0)) and np.any(spline):
            break
    else:
        pytest.fail('no scene with every pair outside the band in 500 draws')
    smooth = evaluate(q, obstacles, xdot_d, SMOOTH)
    assert np.array_equal(paper.pairs.value, smooth.pairs.value)
    assert np.any(paper.gradient != 0.0)
    assert np.array_equal(paper.gradient, smooth.gradient)


def boundary_angle(x_c, params):
    """Rotation of the head-on velocity about z at which the pair crosses phi = 0 (bisection)."""
    low, high = 0.0, 1.5  # phi < 0 at low (head on), > 0 at high
    for _ in range(80):
        mid = 0.5 * (low + high)
        result, _, _ = single_pair(x_c, rotate_about_z(-x_c, mid), params=params)
        if result.pairs.miss_angle_rad[0, 0] <= 0.0:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


@pytest.mark.parametrize(
    'x_c', [np.array([0.0, 1.5, 0.0]), np.array([0.4, 1.2, 0.3]), np.array([-0.6, 0.9, -0.5])]
)
def test_gradient_continuous_across_cone_boundary_for_smooth_and_jumps_for_paper(x_c):
    def gradient_at(angle, params):
        result, _, _ = single_pair(x_c, rotate_about_z(-x_c, angle), params=params)
        return result.gradient, result.pairs.miss_angle_rad[0, 0]

    angle = boundary_angle(x_c, PARAMS)
    delta = 1e-6
    jumps = {}
    for name, params in (('paper', PARAMS), ('smooth', SMOOTH)):
        inside, phi_in = gradient_at(angle - delta, params)
        outside, phi_out = gradient_at(angle + delta, params)
        assert phi_in < 0.0 < phi_out
        # Scale: the gradient's size a little way off the boundary, on the spline side.
        scale = np.linalg.norm(gradient_at(angle + 0.05, params)[0])
        jumps[name] = np.linalg.norm(inside - outside) / scale
    assert jumps['smooth'] < 1e-3
    assert jumps['paper'] > 0.1


def test_smooth_value_continuous_and_gradient_without_spike_along_the_miss_angle():
    x_c = np.array([0.0, 1.5, 0.0])
    angles = np.linspace(0.0, 1.0, 4001)
    norms = {}
    for name, params in (('paper', PARAMS), ('smooth', SMOOTH)):
        grads = []
        for angle in angles:
            result, _, _ = single_pair(x_c, rotate_about_z(-x_c, angle), params=params)
            grads.append(result.gradient)
        grads = np.array(grads)
        # Largest change of the gradient between neighbouring angles, relative to its size.
        norms[name] = np.max(np.linalg.norm(np.diff(grads, axis=0), axis=1)) / np.max(
            np.linalg.norm(grads, axis=1)
        )
    # Smooth: steps of the order of the angular resolution; paper: a jump of order one.
    assert norms['smooth'] < 0.05
    assert norms['paper'] > 5 * norms['smooth']


@pytest.mark.parametrize(
    'kwargs',
    [
        {'transition': 'cubic'},
        {'transition': 'smooth', 'gradient': 'paper'},
        {'transition_band_rad': 0.0},
        {'transition_band_rad': float('nan')},
    ],
)
def test_transition_validated(kwargs):
    with pytest.raises(ConfigError):
        CollidabilityParams(**kwargs)
