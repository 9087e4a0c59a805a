"""Run results: save/load round trip and metrics against their definitions."""

from pathlib import Path

import numpy as np
import pytest

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.simulation.metrics import compute_metrics
from collidability_ros.core.simulation.run_result import RunResult
from collidability_ros.core.simulation.simulator import simulate

CONFIG = Path(__file__).resolve().parents[3] / 'config'


@pytest.fixture(scope='module')
def short_run():
    scenario = load_scenario(
        CONFIG / 'paper_kinematic.yaml', {'simulated_plant': {'duration_s': 0.2}}
    )
    return simulate(scenario)


def test_save_load_round_trip(short_run, tmp_path):
    short_run.save(tmp_path / 'run.npz')
    loaded = RunResult.load(tmp_path / 'run.npz')
    assert loaded.info == short_run.info
    assert np.array_equal(loaded.q, short_run.q) and np.array_equal(loaded.R_WE, short_run.R_WE)
    assert np.array_equal(loaded.robot_clearance_m, short_run.robot_clearance_m, equal_nan=True)


def test_files_without_the_later_fields_still_load(short_run, tmp_path):
    short_run.save(tmp_path / 'run.npz')
    with np.load(tmp_path / 'run.npz') as npz:
        older = {k: npz[k] for k in npz.files if k != 'robot_clearance_m'}
    np.savez_compressed(tmp_path / 'old.npz', **older)
    loaded = RunResult.load(tmp_path / 'old.npz')
    assert loaded.robot_clearance_m.size == 0 and loaded.ticks == short_run.ticks


def test_metrics_follow_their_definitions(short_run):
    metrics = compute_metrics(short_run)
    dt = short_run.info.control_period_s
    assert metrics.joint_speed_integral == pytest.approx(
        np.linalg.norm(short_run.qdot, axis=1).sum() * dt
    )
    bound = np.asarray(short_run.info.velocity_limit_rad_s)
    assert metrics.max_joint_speed_ratio == pytest.approx(
        np.max(np.abs(short_run.command) / bound)
    )
    assert metrics.min_ellipsoid_clearance_m == pytest.approx(short_run.clearance_m.min())
    # The robot's own geometry (the paper arm's cylinders) lies inside its ellipsoids.
    assert metrics.min_clearance_m == pytest.approx(np.nanmin(short_run.robot_clearance_m))
    assert metrics.min_clearance_m >= metrics.min_ellipsoid_clearance_m
    assert metrics.collided == (metrics.min_clearance_m <= 0)
    assert metrics.max_joint_limit_excess_rad == 0.0 and metrics.plant_clamp_steps == 0
    assert np.isnan(metrics.max_joint_torque_ratio)
