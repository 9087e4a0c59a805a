"""Joint positions (one angle per velocity DoF, as ROS carries them) <-> Pinocchio's q.

Every interface of the package (parameters, ``joint_states``, commands, recordings, reports)
speaks joint positions: one number per velocity degree of freedom, an angle [rad] for a
revolute or continuous joint, a displacement [m] for a prismatic one, in the model's velocity
order. Pinocchio stores a continuous joint as the pair ``(cos, sin)`` (``nq = 2, nv = 1``); that
form stays inside the core. :func:`configuration` and :func:`positions` convert, and
``positions(configuration(x)) == x`` for angles in (-pi, pi] (continuous angles are wrapped).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import InputError
from .limits import continuous_joint_mask, joint_positions

__all__ = ['configuration', 'positions', 'has_continuous_joints']


def has_continuous_joints(model: pin.Model) -> bool:
    """True when some joint is continuous (then ``nq > nv``)."""
    return model.nq != model.nv


def positions(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Joint positions per velocity DoF of a configuration, shape (nv,) [rad or m]."""
    if model.nq == model.nv:
        return np.array(q, dtype=float)
    return joint_positions(model, q)


def configuration(model: pin.Model, x: Sequence[float] | np.ndarray) -> np.ndarray:
    """The Pinocchio configuration q, shape (nq,), of joint positions ``x``, shape (nv,).

    Raises:
        InputError: ``x`` does not hold ``nv`` finite values.
    """
    x = np.asarray(x, dtype=float)
    if x.shape != (model.nv,) or not np.isfinite(x).all():
        raise InputError('joint positions', x, f'expected {model.nv} finite values')
    if model.nq == model.nv:
        return x.copy()
    q = np.empty(model.nq)
    continuous = continuous_joint_mask(model)
    for joint in model.joints[1:]:
        idx_q, idx_v = joint.idx_q, joint.idx_v
        if continuous[idx_v]:
            q[idx_q], q[idx_q + 1] = np.cos(x[idx_v]), np.sin(x[idx_v])
        else:
            q[idx_q] = x[idx_v]
    return q
