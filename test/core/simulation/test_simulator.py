"""Closed-loop outcomes of the paper scenarios, in process."""

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.measures.conventional import clearance_series, clearances
from collidability_ros.core.model.obstacles import SphereObstacles
from collidability_ros.core.model.robot import RobotModel, paper_arm_urdf_path
from collidability_ros.core.simulation.metrics import compute_metrics
from collidability_ros.core.simulation.simulator import (
    chain_points,
    simulate,
)

CONFIG = Path(__file__).resolve().parents[3] / 'config'


@pytest.fixture(scope='module', params=['kinematic', 'dynamic'])
def paper_runs(request):
    """Both measures on one paper scenario, full length."""
    runs = {}
    for measure in ('collidability', 'conventional'):
        scenario = load_scenario(
            CONFIG / f'paper_{request.param}.yaml', {'redundancy_controller': {'measure': measure}}
        )
        result = simulate(scenario)
        runs[measure] = (result, compute_metrics(result))
    return request.param, runs


def test_bounds_hold_and_nothing_collides(paper_runs):
    law, runs = paper_runs
    for result, metrics in runs.values():
        assert not metrics.collided and metrics.min_clearance_m > 0.05
        if law == 'kinematic':
            assert metrics.max_joint_speed_ratio <= 1.0 + 1e-9
        else:
            assert metrics.max_joint_torque_ratio <= 1.0 + 1e-9
        # The command never exceeds the bound, tick by tick.
        bound = (
            result.info.velocity_limit_rad_s if law == 'kinematic' else result.info.torque_limit_nm
        )
        assert np.all(np.abs(result.command) <= np.asarray(bound) * (1 + 1e-9))


#: Largest end-effector tracking error [m] per (law, measure), 3-4x above the runs' (measured:
#: kinematic 1.24e-4 and 1.77e-4 m, dynamic 3.02e-4 m; the dynamic law with the conventional
#: measure 5.70e-3 m, its bound 1.75x: these in-process runs are deterministic).
MAX_TRACKING_M = {
    ('kinematic', 'collidability'): 5e-4,
    ('kinematic', 'conventional'): 6e-4,
    ('dynamic', 'collidability'): 1e-3,
    ('dynamic', 'conventional'): 1e-2,
}


def test_end_effector_tracks_the_path(paper_runs):
    law, runs = paper_runs
    for measure, (result, metrics) in runs.items():
        assert metrics.max_tracking_error_m < MAX_TRACKING_M[law, measure], measure
        # At the end (measured: 1.4e-7 to 4.3e-5 m).
        assert np.linalg.norm(result.x_e[-1] - result.x_d[-1]) < 2e-4, measure


def test_collidability_needs_less_nullspace_motion(paper_runs):
    """The paper's claim, measured: less self-motion for the same avoidance.

    The same avoidance: both runs keep the arm at least 0.15 m from the spheres (measured:
    0.161 m, the start's clearance, in either law with either measure); the self-motion is
    then 0.30-0.31 of the conventional measure's (measured).
    """
    _, runs = paper_runs
    for measure, (_, metrics) in runs.items():
        assert not metrics.collided and metrics.min_clearance_m > 0.15, measure
    ours = runs['collidability'][1].nullspace_speed_integral
    theirs = runs['conventional'][1].nullspace_speed_integral
    assert ours < 0.5 * theirs


def test_obstacles_without_avoidance_would_collide():
    """The scenario is meaningful: with the measure switched off, the arm hits an obstacle."""
    scenario = load_scenario(
        CONFIG / 'paper_kinematic.yaml', {'redundancy_controller': {'measure': 'none'}}
    )
    assert compute_metrics(simulate(scenario)).collided


def test_runs_are_deterministic():
    scenario = load_scenario(
        CONFIG / 'paper_dynamic.yaml', {'simulated_plant': {'duration_s': 0.3}}
    )
    first, second = simulate(scenario), simulate(scenario)
    assert np.array_equal(first.q, second.q) and np.array_equal(first.command, second.command)


def test_tracking_converges_without_obstacles_for_both_laws():
    # Without a measure the obstacles play no part; start with a joint velocity error.
    for law in ('kinematic', 'dynamic'):
        overrides = {
            'redundancy_controller': {'measure': 'none'},
            'simulated_plant': {'initial_velocity_rad_s': [0.3]},
        }
        result = simulate(load_scenario(CONFIG / f'paper_{law}.yaml', overrides))
        error = np.linalg.norm(result.x_d - result.x_e, axis=1)
        assert error[-1] < 1e-3


ARM = RobotModel.from_urdf(paper_arm_urdf_path(), 'ee', None)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    ticks=st.integers(1, 4),
    spheres=st.integers(0, 3),
    inside=st.floats(0.0, 1.0),
)
def test_clearance_series_is_the_conventional_clearances_tick_by_tick(
    seed, ticks, spheres, inside
):
    """The same numbers, bit for bit, as clearances() of every tick, deep penetrations too."""
    rng = np.random.default_rng(seed)
    data = ARM.create_data()
    kins, obstacles = [], []
    for _ in range(ticks):
        kin = ARM.ellipsoid_kinematics(data, rng.uniform(-np.pi, np.pi, ARM.nq))
        # Spheres anywhere near the arm, a share of them centred inside a link ellipsoid.
        p = rng.uniform(-4.0, 4.0, (spheres, 3))
        deep = rng.random(spheres) < inside
        links = rng.integers(0, len(kin.a), spheres)
        p[deep] = kin.p_WC[links[deep]] + rng.normal(scale=0.02, size=(int(deep.sum()), 3))
        kins.append(kin)
        obstacles.append(
            SphereObstacles(p, np.zeros((spheres, 3)), rng.uniform(0.05, 0.5, spheres))
        )
    series = clearance_series(*_run_arrays(kins, obstacles))
    expected = [clearances(k, o).distance_m for k, o in zip(kins, obstacles, strict=True)]
    assert np.array_equal(series, np.array(expected).reshape(ticks, len(ARM.a), spheres))


def _run_arrays(kins, obstacles):
    """The arguments of ellipsoid_clearance_series for these ticks."""
    T, N = len(kins), obstacles[0].count
    return (
        np.array([k.p_WC for k in kins]),
        np.array([k.R_WE for k in kins]),
        ARM.a,
        ARM.b,
        np.array([o.p_WO for o in obstacles]).reshape(T, N, 3),
        np.array([o.radius for o in obstacles]).reshape(T, N),
    )


def test_recorded_poses_and_clearances_are_those_of_the_recorded_configuration():
    """The per-tick drawing chain, ellipsoid poses and clearances, recomputed from q alone."""
    scenario = load_scenario(
        CONFIG / 'paper_kinematic.yaml', {'simulated_plant': {'duration_s': 0.2}}
    )
    result = simulate(scenario)
    robot = scenario.plant.robot
    data, draw = robot.create_data(), robot.create_data()
    radius = scenario.tracker.scripted.radius
    for k in range(result.ticks):
        q = robot.configuration(result.q[k])
        kin = robot.ellipsoid_kinematics(data, q)
        assert np.array_equal(result.p_WC[k], kin.p_WC)
        assert np.array_equal(result.R_WE[k], kin.R_WE)
        assert np.array_equal(result.chain_W[k], chain_points(robot, draw, q))
        obstacles = SphereObstacles(result.obstacle_p_W[k], result.obstacle_v_W[k], radius)
        assert np.array_equal(result.clearance_m[k], clearances(kin, obstacles).distance_m)
