"""The NEO peer in the sweep: the same arm, its dampers, the same scene, path and judge.

RTB's Panda is the arm the sweep judges, NEO's collision dampers are the rate of the distance,
and a ``neo`` run is judged on the same scene, path and meshes as the package's laws.

Needs roboticstoolbox (``.venv-bench``, ``bash bench/setup_bench_env.sh``); skipped elsewhere.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from sweep_helpers import write_panda_sweep

from collidability_ros.core.simulation.simulator import simulate
from collidability_ros.evaluation.runner import RunKey, build_scenario, run_one
from collidability_ros.evaluation.scenes import base_scenario, load_sweep, sample_scene

BENCH_ONLY = (
    'the NEO peer needs the bench-only roboticstoolbox stack: run in .venv-bench '
    '(bench/setup_bench_env.sh)'
)
rtb = pytest.importorskip('roboticstoolbox', reason=BENCH_ONLY)
sg = pytest.importorskip('spatialgeometry', reason=BENCH_ONLY)
sm = pytest.importorskip('spatialmath', reason=BENCH_ONLY)
neo = pytest.importorskip('collidability_ros.evaluation.neo')


@pytest.fixture(scope='module')
def spec(tmp_path_factory):
    return load_sweep(write_panda_sweep(tmp_path_factory.mktemp('neo')))


@pytest.fixture(scope='module')
def robot(spec):
    return base_scenario(spec.base_for('kinematic')).controller.robot


def test_rtb_panda_has_the_joints_limits_and_end_effector_of_the_judged_panda(robot):
    panda = rtb.models.Panda()
    assert robot.joint_names == tuple(f'panda_joint{i}' for i in range(1, 8))
    assert panda.n == 7
    assert np.allclose(panda.qlim[:, :7], [robot.limits.lower_rad, robot.limits.upper_rad])
    assert np.allclose(panda.qdlim[:7], robot.limits.velocity_rad_s)
    data = robot.create_data()
    rng = np.random.default_rng(3)
    for q in rng.uniform(robot.limits.lower_rad, robot.limits.upper_rad, (25, 7)):
        pin.framesForwardKinematics(robot.model, data, q)
        # Same pose of the end-effector frame (RTB: hand + tool; e-r-d: panda_hand_tcp).
        assert np.allclose(panda.fkine(q).A, data.oMf[robot.ee_frame_id].homogeneous, atol=1e-12)
    assert neo.compare_models(robot, rng.uniform(-1, 1, (3, 7)))['jacobian'] < 1e-12


def _distance(panda, link_col, sphere, q):
    panda.q = q
    panda._update_link_tf(q)
    panda.update()
    return link_col.closest_point(sphere, 10.0)


@pytest.mark.parametrize('link_name', ['panda_link3', 'panda_link4', 'panda_link6'])
def test_collision_damper_rows_are_the_rate_of_the_distance(link_name):
    # Row = -d(d)/dq and rhs = xi (d - d_s) / (d_i - d_s) + n^T v_O: central differences of
    # coal's distance between RTB's own link shapes and the sphere, pair by pair in the order
    # of the rows (links from panda_link1, their shapes, pairs within d_i).
    panda = rtb.models.Panda()
    rng = np.random.default_rng(len(link_name))
    q = panda.qr + rng.uniform(-0.3, 0.3, 7)
    panda.q = q
    panda._update_link_tf(q)
    panda.update()
    start, link = panda.link_dict['panda_link1'], panda.link_dict[link_name]
    centre = panda.fkine(q, end=link).t + np.array([0.05, 0.17, 0.02])
    sphere = sg.Sphere(radius=0.04, pose=sm.SE3(centre))
    sphere.v = np.array([0.1, -0.2, 0.05, 0.0, 0.0, 0.0])
    A, b = neo.collision_dampers(panda, q, [sphere], start, link)
    links, _, _ = panda.get_path(start=start, end=link)
    pairs = [
        c for lk in links for c in lk.collision if _distance(panda, c, sphere, q)[0] is not None
    ]
    pairs = [c for c in pairs if _distance(panda, c, sphere, q)[0] < neo.COLLISION_DI_M]
    assert len(b) == len(pairs) >= len(link.collision)
    h = 1e-6
    for row, rhs, link_col in zip(A, b, pairs, strict=True):
        d, p_link, p_obstacle = _distance(panda, link_col, sphere, q)
        gradient = np.array(
            [
                (
                    _distance(panda, link_col, sphere, q + h * e)[0]
                    - _distance(panda, link_col, sphere, q - h * e)[0]
                )
                / (2 * h)
                for e in np.eye(7)
            ]
        )
        assert np.allclose(row, -gradient, atol=1e-6)
        normal = (p_obstacle - p_link) / d
        expected = (
            neo.COLLISION_XI * (d - neo.COLLISION_DS_M) / (neo.COLLISION_DI_M - neo.COLLISION_DS_M)
            + normal @ sphere.v[:3]
        )
        assert rhs == pytest.approx(expected)


def test_neo_runs_the_same_scene_path_and_plant_as_the_laws(spec):
    key = RunKey(0, 'kinematic', 'neo', 1.0)
    scene = sample_scene(spec, 0, 0)
    scenario = build_scenario(spec, scene, key)
    result, stats = neo.simulate_neo(scenario)
    reference = simulate(build_scenario(spec, scene, RunKey(0, 'kinematic', 'none', 1.0)))
    assert result.ticks == reference.ticks
    assert np.array_equal(result.t_s, reference.t_s)
    # The same path x_d(t) and the same spheres at every tick, from the same start.
    assert np.allclose(result.x_d, reference.x_d, atol=1e-12)
    assert np.allclose(result.obstacle_p_W, reference.obstacle_p_W, atol=1e-12)
    assert np.allclose(result.q[0], reference.q[0])
    # The plant moved as commanded (velocity mode: q integrates the held command).
    dt = result.info.control_period_s
    assert np.allclose(np.diff(result.q, axis=0), result.command[:-1] * dt, atol=1e-9)
    # The QP's speed bound is the kinematic base file's (the plant clamped nothing).
    bound = np.asarray(scenario.controller.controller.kinematic.velocity_limit_rad_s)
    assert np.all(np.abs(result.command) <= bound * (1 + 1e-6))
    assert stats['neo_qp_failed_ticks'] == int(np.sum(result.infeasible))


def test_neo_row_is_judged_by_the_sweep_metrics(spec):
    row = run_one(spec, 0, RunKey(1, 'kinematic', 'neo', 1.0))
    assert row['status'] == 'ok', row['error']
    none = run_one(spec, 0, RunKey(1, 'kinematic', 'none', 1.0))
    for column in ('min_clearance_m', 'collided', 'joint_speed_integral', 'max_tracking_error_m'):
        assert column in row and column in none
    assert np.isfinite(row['min_clearance_m']) and row['ticks'] == none['ticks']
    assert row['max_joint_speed_ratio'] <= 1.0 + 1e-6
    assert row['qdot_N_applied_norm_integral'] == pytest.approx(row['nullspace_speed_integral'])
    for column in ('neo_qp_failed_ticks', 'neo_active_ticks', 'neo_slack_norm_max'):
        assert column in row


def test_neo_follows_the_path_when_the_spheres_pass_far(tmp_path):
    # Spheres 3-4 m off the aimed link never come within d_i of a link: the task alone.
    spec = load_sweep(write_panda_sweep(tmp_path, obstacles={'miss_distance_m': [3.0, 4.0]}))
    for k in range(2):
        row = run_one(spec, 1, RunKey(k, 'kinematic', 'neo', 1.0))
        assert row['status'] == 'ok', row['error']
        assert row['neo_active_ticks'] == 0 and row['neo_qp_failed_ticks'] == 0
        assert row['max_tracking_error_m'] < 0.005, k
        assert not row['collided']


def test_neo_refuses_an_arm_other_than_the_panda(tmp_path):
    from sweep_helpers import write_sweep

    spec = load_sweep(write_sweep(tmp_path, measures=['neo']))
    row = run_one(spec, 0, RunKey(0, 'kinematic', 'neo', 1.0))
    assert row['status'] == 'error' and 'Panda' in row['error']
