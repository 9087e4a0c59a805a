"""Run results: save/load round trip and metrics against their definitions."""

from pathlib import Path

import numpy as np
import pytest

from collidability_ros.core.config import load_scenario
from collidability_ros.core.metrics import compute_metrics
from collidability_ros.core.run_result import RunResult
from collidability_ros.core.simulation import simulate

CONFIG = Path(__file__).resolve().parents[2] / 'config'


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
    assert metrics.min_clearance_m == pytest.approx(short_run.clearance_m.min())
    assert metrics.collided == (short_run.clearance_m.min() <= 0)
    assert np.isnan(metrics.max_joint_torque_ratio)
