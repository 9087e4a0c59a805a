"""Summary numbers of a run, from its time series alone."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .run_result import RunResult

__all__ = ['RunMetrics', 'compute_metrics']


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run (``metrics.json``).

    Ratios are taken from what the controller commanded, before any clipping by the plant, so
    that the plant cannot hide a violation. Integrals are sums over control ticks times the
    control period.

    Attributes:
        max_joint_speed_ratio: max over time and joints of ``|qdot_i| / qdot_max_i`` (the
            command for the kinematic law, the measured velocity for the dynamic law).
        max_joint_torque_ratio: max of ``|tau_i| / tau_max_i`` of the command (dynamic law;
            NaN for the kinematic law).
        max_tracking_error_m: max of ``|x_d - x_e|`` [m].
        min_clearance_m: Smallest exact link-obstacle distance over pairs and time [m].
        collided: ``min_clearance_m <= 0``.
        nullspace_speed_integral: ``int |qdot_N| dt`` [rad].
        joint_speed_integral: ``int |qdot| dt`` [rad].
        torque_norm_integral: ``int |tau| dt`` [N m s].
        min_task_scale: Smallest primary-task scale.
        controller_step_us_median: Median wall time of a controller step [us].
    """

    max_joint_speed_ratio: float
    max_joint_torque_ratio: float
    max_tracking_error_m: float
    min_clearance_m: float
    collided: bool
    nullspace_speed_integral: float
    joint_speed_integral: float
    torque_norm_integral: float
    min_task_scale: float
    controller_step_us_median: float

    def as_dict(self) -> dict:
        """Plain JSON-serialisable values."""
        return {
            k: (bool(v) if isinstance(v, bool | np.bool_) else float(v))
            for k, v in asdict(self).items()
        }


def _integral(x: np.ndarray, dt: float) -> float:
    return float(np.sum(np.linalg.norm(x, axis=1)) * dt)


def compute_metrics(result: RunResult) -> RunMetrics:
    """Metrics of a run."""
    info = result.info
    dt = info.control_period_s
    speed = result.command if info.law == 'kinematic' else result.qdot
    speed_ratio = float(np.max(np.abs(speed) / np.asarray(info.velocity_limit_rad_s)))
    if info.law == 'dynamic':
        torque_ratio = float(np.max(np.abs(result.command) / np.asarray(info.torque_limit_nm)))
    else:
        torque_ratio = float('nan')
    clearance = result.clearance_m
    min_clearance = float(np.min(clearance)) if clearance.size else float('inf')
    steps = result.controller_step_us
    return RunMetrics(
        max_joint_speed_ratio=speed_ratio,
        max_joint_torque_ratio=torque_ratio,
        max_tracking_error_m=float(np.max(np.linalg.norm(result.x_d - result.x_e, axis=1))),
        min_clearance_m=min_clearance,
        collided=min_clearance <= 0.0,
        nullspace_speed_integral=_integral(result.qdot_N, dt),
        joint_speed_integral=_integral(result.qdot, dt),
        torque_norm_integral=_integral(result.tau, dt),
        min_task_scale=float(np.min(result.task_scale)),
        controller_step_us_median=float(np.median(steps)) if steps.size else float('nan'),
    )
