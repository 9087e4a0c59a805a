"""Synthetic runs for the plot tests: a 4-link arm in a tilted plane, two moving spheres."""

from __future__ import annotations

import numpy as np

from collidability_ros.core.simulation.run_result import RunInfo, RunResult

_LINK_M = 1.0
_SEMI_AXES_M = (0.5, 0.1)
_RADIUS_M = (0.3, 0.25)
_TILT_RAD = 0.3  # the arm plane is the x-y plane rotated about x, so the runs are 3D


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance [m] from points p (..., 3) to segments a-b (..., 3)."""
    ab = b - a
    s = np.clip(np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[..., None] * ab), axis=-1)


def make_run(
    ticks: int = 100, law: str = 'kinematic', dt: float = 0.01, wiggle: float = 0.1
) -> RunResult:
    """A run whose geometry is consistent: chain, ellipsoids and EE from the same angles.

    The joints move at constant rates plus a sinusoid of amplitude ``wiggle`` [rad].
    """
    t = np.arange(ticks) * dt
    n, L, N = 4, 4, 2
    w = 2.0 * np.pi * np.array([1.0, 1.5, 2.0, 2.5])  # [rad/s]
    q = np.array([0.2, 0.6, -0.4, 0.5]) + np.outer(t, [0.5, -0.3, 0.4, -0.6])
    q += wiggle * np.sin(np.outer(t, w))
    qdot = np.array([0.5, -0.3, 0.4, -0.6]) + wiggle * w * np.cos(np.outer(t, w))
    phi = np.cumsum(q, axis=1)  # absolute link angles in the arm plane
    R_tilt = _rot_x(_TILT_RAD)
    u_P = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=-1)  # (T, L, 3)
    w_P = np.stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)], axis=-1)
    u_W, w_W = u_P @ R_tilt.T, w_P @ R_tilt.T
    chain_W = np.concatenate([np.zeros((ticks, 1, 3)), np.cumsum(_LINK_M * u_W, axis=1)], axis=1)
    p_WC = 0.5 * (chain_W[:, :-1] + chain_W[:, 1:])
    R_WE = np.stack([u_W, w_W, np.broadcast_to(R_tilt[:, 2], u_W.shape)], axis=-1)
    x_e = chain_W[:, -1]
    x_d = x_e + 0.01
    obstacle_v_W = np.array([[0.0, -0.5, 0.0], [0.4, 0.0, 0.0]])
    obstacle_p_W = np.array([[1.5, 2.0, 0.3], [-0.5, 1.5, 0.0]]) + t[:, None, None] * obstacle_v_W
    radius = np.array(_RADIUS_M)
    d = _segment_distance(
        obstacle_p_W[:, None, :, :], chain_W[:, :-1, None, :], chain_W[:, 1:, None, :]
    )
    clearance = d - radius - _SEMI_AXES_M[1]
    torque_limit = (300.0,) * n if law == 'dynamic' else ()
    tau_raw = 350.0 * np.sin(np.outer(t * 4.0, [1.0, 0.8, 0.6, 0.4]))
    tau = np.clip(tau_raw, -300.0, 300.0)
    info = RunInfo(
        name='synthetic',
        law=law,
        measure='collidability',
        joint_names=tuple(f'joint{i + 1}' for i in range(n)),
        link_names=tuple(f'link{i + 1}' for i in range(L)),
        obstacle_names=('sphere1', 'sphere2'),
        velocity_limit_rad_s=(3.0,) * n,
        torque_limit_nm=torque_limit,
        control_period_s=dt,
    )
    return RunResult(
        info=info,
        t_s=t,
        q=q,
        qdot=qdot,
        tau=tau,
        command=tau_raw if law == 'dynamic' else 1.2 * qdot,
        qdot_N=0.3 * qdot,
        x_d=x_d,
        x_e=x_e,
        obstacle_p_W=obstacle_p_W,
        obstacle_v_W=np.broadcast_to(obstacle_v_W, (ticks, N, 3)).copy(),
        obstacle_radius_m=radius,
        measure_value=1.0 / np.maximum(clearance.min(axis=(1, 2)), 0.05),
        manipulability=np.ones(ticks),
        pair_region=np.zeros((ticks, L, N), dtype=np.int8),
        pair_distance_m=clearance.copy(),
        clearance_m=clearance,
        task_scale=np.ones(ticks),
        null_scale=np.clip(1.5 - t, 0.0, 1.0),
        damping=np.zeros(ticks),
        infeasible=t > 0.9 * t[-1] if ticks else np.zeros(0, bool),
        chain_W=chain_W,
        p_WC=p_WC,
        R_WE=R_WE,
        semi_axes_m=np.tile(_SEMI_AXES_M, (L, 1)),
    )
