"""Joint limits of a robot, one entry per velocity degree of freedom.

Pinocchio stores position limits per configuration coordinate (``nq``) and velocity/effort
limits per velocity coordinate (``nv``). The control laws work per velocity DoF, so
:class:`JointLimits` holds every limit in velocity order, shape (nv,), and
:func:`joint_positions` gives the matching joint coordinate per velocity DoF: the joint angle
[rad] or the displacement [m] of a 1-DoF joint, and ``atan2(sin, cos)`` for a continuous
(unbounded revolute) joint, whose Pinocchio configuration is the pair ``(cos, sin)``
(``nq = 2, nv = 1``). Continuous joints have no position limit: ``lower = -inf``,
``upper = +inf``.

Supported joint kinds: every joint with ``nq == nv == 1`` (revolute about any axis, prismatic,
the ``RX``/``RY``/``RZ``/``PX``/... specialisations) and every joint with ``nq == 2, nv == 1``
(the continuous ``RUBX``/``RUBY``/``RUBZ``/unaligned ones), which covers the Panda, the UR5, the
Kinova of example-robot-data and the paper arm. Other joints (free flyer, spherical, planar)
raise :class:`~collidability_ros.core.exceptions.ModelError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from collidability_ros.core.exceptions import ConfigError, ModelError

__all__ = [
    'JointLimits',
    'joint_positions',
    'continuous_joint_mask',
    'limits_from_model',
]


def _vector(name: str, value, n: int | None) -> np.ndarray:
    """``value`` as a read-only float array of shape (n,) (any n when None), or ConfigError."""
    try:
        x = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(name, value, 'a list of numbers') from None
    if x.ndim != 1 or x.size == 0 or (n is not None and x.size != n):
        raise ConfigError(name, value, f'{n if n is not None else "a non-empty list of"} numbers')
    x.setflags(write=False)
    return x


@dataclass(frozen=True)
class JointLimits:
    """Per velocity-DoF limits, shape (nv,) each, in model (velocity) order.

    Attributes:
        lower_rad: Position lower bound [rad, or m for a prismatic joint]; ``-inf`` for a
            continuous joint (or a joint without a lower bound).
        upper_rad: Position upper bound [rad or m]; ``+inf`` for a continuous joint.
        velocity_rad_s: Velocity limit [rad/s or m/s], finite and > 0.
        effort_nm: Effort limit [N m or N], finite and > 0.

    Validated on construction: equal (nv,) shapes, no NaN, ``lower <= upper``, ``lower < +inf``,
    ``upper > -inf``, velocity and effort finite and > 0. The arrays are stored read-only.
    """

    lower_rad: np.ndarray
    upper_rad: np.ndarray
    velocity_rad_s: np.ndarray
    effort_nm: np.ndarray

    def __post_init__(self) -> None:
        lower = _vector('joint_limits.lower_rad', self.lower_rad, None)
        n = lower.size
        upper = _vector('joint_limits.upper_rad', self.upper_rad, n)
        velocity = _vector('joint_limits.velocity_rad_s', self.velocity_rad_s, n)
        effort = _vector('joint_limits.effort_nm', self.effort_nm, n)
        if np.isnan(lower).any() or (lower == np.inf).any():
            raise ConfigError('joint_limits.lower_rad', lower, 'numbers < +inf (-inf: none)')
        if np.isnan(upper).any() or (upper == -np.inf).any():
            raise ConfigError('joint_limits.upper_rad', upper, 'numbers > -inf (+inf: none)')
        if not (lower <= upper).all():
            bad = np.flatnonzero(~(lower <= upper)).tolist()
            raise ConfigError(
                'joint_limits.lower_rad', lower, f'lower <= upper per joint (violated at {bad})'
            )
        for name, x, unit in (
            ('joint_limits.velocity_rad_s', velocity, '[rad/s]'),
            ('joint_limits.effort_nm', effort, '[N m]'),
        ):
            if not (np.isfinite(x).all() and (x > 0.0).all()):
                raise ConfigError(name, x, f'finite numbers > 0 {unit}')
        object.__setattr__(self, 'lower_rad', lower)
        object.__setattr__(self, 'upper_rad', upper)
        object.__setattr__(self, 'velocity_rad_s', velocity)
        object.__setattr__(self, 'effort_nm', effort)

    @property
    def nv(self) -> int:
        """Number of velocity DoF the limits describe."""
        return int(self.lower_rad.size)

    @property
    def position_bounded(self) -> np.ndarray:
        """True per DoF where at least one position bound is finite, shape (nv,)."""
        return np.isfinite(self.lower_rad) | np.isfinite(self.upper_rad)


def _joint_kinds(model: pin.Model) -> list[tuple[int, int, int]]:
    """(idx_q, idx_v, nq) per actuated joint; ModelError for an unsupported joint kind."""
    kinds = []
    for joint in model.joints[1:]:
        if joint.nv == 1 and joint.nq in (1, 2):
            kinds.append((joint.idx_q, joint.idx_v, joint.nq))
        else:
            raise ModelError(
                f'unsupported joint kind {joint.shortname()} (nq={joint.nq}, nv={joint.nv}): '
                'joint limits support 1-DoF revolute/prismatic and continuous joints'
            )
    return kinds


def continuous_joint_mask(model: pin.Model) -> np.ndarray:
    """True per velocity DoF where the joint is continuous (``nq = 2, nv = 1``), shape (nv,)."""
    mask = np.zeros(model.nv, dtype=bool)
    for _, idx_v, nq in _joint_kinds(model):
        mask[idx_v] = nq == 2
    return mask


def joint_positions(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """Joint coordinates per velocity DoF, shape (nv,).

    ``q[idx_q]`` for a 1-DoF revolute or prismatic joint [rad or m]; ``atan2(sin, cos)`` in
    (-pi, pi] for a continuous joint, whose configuration is ``(cos, sin) = q[idx_q:idx_q+2]``.

    Raises:
        ModelError: the model has a joint with more than one velocity DoF.
    """
    q = np.asarray(q, dtype=float)
    out = np.empty(model.nv)
    for idx_q, idx_v, nq in _joint_kinds(model):
        if nq == 1:
            out[idx_v] = q[idx_q]
        else:
            out[idx_v] = np.arctan2(q[idx_q + 1], q[idx_q])
    return out


def limits_from_model(model: pin.Model) -> JointLimits:
    """The limits stored in a Pinocchio model (as parsed from its URDF), in velocity order.

    Position limits come from ``model.lowerPositionLimit``/``upperPositionLimit`` at each
    joint's ``idx_q`` (1-DoF joints); continuous joints get ``(-inf, +inf)``. Velocity and
    effort from ``model.velocityLimit``/``effortLimit``. No override and no check that the URDF
    gave a limit at all (a URDF without ``<limit>`` yields 0 velocity and fails validation):
    the robot loader adds parameter overrides on top.
    """
    lower = np.full(model.nv, -np.inf)
    upper = np.full(model.nv, np.inf)
    for idx_q, idx_v, nq in _joint_kinds(model):
        if nq == 1:
            lower[idx_v] = model.lowerPositionLimit[idx_q]
            upper[idx_v] = model.upperPositionLimit[idx_q]
    return JointLimits(
        lower_rad=lower,
        upper_rad=upper,
        velocity_rad_s=np.array(model.velocityLimit, dtype=float),
        effort_nm=np.array(model.effortLimit, dtype=float),
    )
