"""Closed-loop outcomes of the paper scenarios, in process."""

from pathlib import Path

import numpy as np
import pytest

from collidability_ros.core.config import load_scenario
from collidability_ros.core.metrics import compute_metrics
from collidability_ros.core.simulation import simulate

CONFIG = Path(__file__).resolve().parents[2] / 'config'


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


def test_end_effector_tracks_the_path(paper_runs):
    _, runs = paper_runs
    for result, metrics in runs.values():
        assert metrics.max_tracking_error_m < 0.01
        assert np.linalg.norm(result.x_e[-1] - result.x_d[-1]) < 1e-3


def test_collidability_needs_less_nullspace_motion(paper_runs):
    """The paper's claim, measured: less self-motion for the same avoidance."""
    _, runs = paper_runs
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
