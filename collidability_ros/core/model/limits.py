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

Command bounds from the limits (issue 8): both laws turn the position limits into per-joint
bounds on their command, computed by :func:`velocity_bounds` and :func:`acceleration_bounds`
(one compiled loop, :func:`._kernels.joint_limit_bounds`). With the upper limit ``U``, the
margin ``m`` [rad] (at most a quarter of the range), the braking deceleration ``b`` [rad/s^2],
the control period ``dt`` [s] and the velocity limit ``v_max``, the distance to the margin is
``d = U - m - θ`` and

    hi = min(v_max, sqrt(2 b d), d / dt)     if d >= 0        (braking profile)
    hi = 0                                   if U - m < θ <= U   (in the margin: no closer)
    hi = -min(v_max, sqrt(2 b e), e / dt)    if θ > U, e = θ - U  (beyond the limit: back)

and the mirror image at the lower limit; a non-finite limit (continuous joint) leaves
``[-v_max, v_max]``. Properties (tested): ``lo <= hi``; inside the limits ``lo <= 0 <= hi``;
``θ + q̇ dt`` stays inside ``[L, U]`` for every ``q̇`` in ``[lo, hi]`` (the ``d / dt`` term);
the ``sqrt(2 b d)`` term makes a joint arrive at the margin with a velocity it can lose at the
deceleration ``b``.

Dynamic law: with the plant's semi-implicit Euler step ``v' = v + a dt, θ' = θ + v' dt`` at the
control period, the same velocity bounds applied to ``v'`` give the acceleration bounds
``[(lo - v) / dt, (hi - v) / dt]``: any acceleration within them keeps ``θ'`` inside the limits
and ``|v'| <= v_max``. They are recursively feasible with bounded deceleration: from a state
that met them, the next bounds ask for at most ``2 b`` of deceleration while ``v >= 2 b dt``
and at most ``(1 + sqrt(5)) b`` in the last periods before the margin (where ``d / dt`` binds),
so a joint can always stop before its limit if the torques can produce that deceleration
(choose ``b`` accordingly, see :mod:`.dynamic_law`).
"""

from __future__ import annotations

from dataclasses import dataclass
import weakref

import numpy as np
import pinocchio as pin

from collidability_ros.core._compiled import call_kernel, lazy_kernels
from collidability_ros.core.exceptions import ConfigError, ModelError

__all__ = [
    'JointLimits',
    'JointLimitConfig',
    'joint_positions',
    'joint_position_index',
    'continuous_joint_mask',
    'limits_from_model',
    'velocity_bounds',
    'acceleration_bounds',
    'joint_range_gradient',
]

kernels = lazy_kernels(__package__)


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


@dataclass(frozen=True)
class JointLimitConfig:
    """How the control laws use the position limits (parameters ``joint_limits.*``).

    Attributes:
        enabled: Bound the command by the position limits (else by the velocity or torque
            limits only, as the paper does).
        position_margin_rad: m >= 0 [rad or m], the distance from each limit where a joint must
            have stopped (at most a quarter of the joint's range is used).
        braking_deceleration_rad_s2: b > 0 [rad/s^2], the deceleration of the braking profile
            ``sqrt(2 b d)``; for the dynamic law the torques must be able to produce about
            2-3 b (module docstring).
    """

    enabled: bool = True
    position_margin_rad: float = 0.05
    braking_deceleration_rad_s2: float = 5.0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ConfigError('joint_limits.enabled', self.enabled, 'true or false')
        margin = _scalar('joint_limits.position_margin_rad', self.position_margin_rad)
        if not (np.isfinite(margin) and margin >= 0.0):
            raise ConfigError('joint_limits.position_margin_rad', margin, 'a number >= 0 [rad]')
        name = 'joint_limits.braking_deceleration_rad_s2'
        decel = _scalar(name, self.braking_deceleration_rad_s2)
        if not (np.isfinite(decel) and decel > 0.0):
            raise ConfigError(name, decel, 'a number > 0 [rad/s^2]')
        object.__setattr__(self, 'position_margin_rad', margin)
        object.__setattr__(self, 'braking_deceleration_rad_s2', decel)


def _scalar(name: str, value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ConfigError(name, value, 'a number') from None


def _joint_kinds(model: pin.Model) -> tuple[tuple[int, int, int], ...]:
    """(idx_q, idx_v, nq) per actuated joint; ModelError for an unsupported joint kind.

    Read once per model object (its joints do not change) and kept while the model lives: the
    control loop asks for them every tick.
    """
    cached = _KINDS.get(id(model))
    if cached is not None and cached[0]() is model:
        return cached[1]
    kinds = []
    for joint in model.joints[1:]:
        if joint.nv == 1 and joint.nq in (1, 2):
            kinds.append((joint.idx_q, joint.idx_v, joint.nq))
        else:
            raise ModelError(
                f'unsupported joint kind {joint.shortname()} (nq={joint.nq}, nv={joint.nv}): '
                'joint limits support 1-DoF revolute/prismatic and continuous joints'
            )
    key = id(model)
    _KINDS[key] = (weakref.ref(model, lambda _ref: _KINDS.pop(key, None)), tuple(kinds))
    return _KINDS[key][1]


# Joint kinds by model object (id, with a weak reference that drops the entry with the model).
_KINDS: dict[int, tuple[weakref.ref, tuple[tuple[int, int, int], ...]]] = {}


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


def joint_position_index(model: pin.Model) -> np.ndarray:
    """Index into q of each velocity DoF's coordinate, shape (nv,) (int).

    ``q[joint_position_index(model)]`` equals :func:`joint_positions` on 1-DoF joints without
    its Python loop (the hot path); for a continuous joint it picks the cosine, which only
    joints without position limits have, so the bounds never read it.
    """
    index = np.empty(model.nv, dtype=np.intp)
    for idx_q, idx_v, _ in _joint_kinds(model):
        index[idx_v] = idx_q
    index.setflags(write=False)
    return index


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


def velocity_bounds(
    limits: JointLimits,
    theta: np.ndarray,
    velocity_limit: np.ndarray,
    dt: float,
    config: JointLimitConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint velocity bounds ``(lo, hi)`` [rad/s] of the kinematic law (module docstring).

    Args:
        limits: Position limits (their ``velocity_rad_s`` is not used: see ``velocity_limit``).
        theta: Joint coordinates per velocity DoF, shape (nv,) [rad] (any value for joints
            without position limits).
        velocity_limit: v_max > 0 per joint, shape (nv,) [rad/s].
        dt: Control period [s] > 0: one period of the command never crosses a limit.
        config: Margin and braking deceleration.
    """
    return _bounds(limits, theta, theta, velocity_limit, dt, config, False)


def acceleration_bounds(
    limits: JointLimits,
    theta: np.ndarray,
    v: np.ndarray,
    dt: float,
    config: JointLimitConfig,
    velocity_limit: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Joint acceleration bounds ``(lo, hi)`` [rad/s^2] of the dynamic law (module docstring).

    Any acceleration within them, integrated by ``v' = v + a dt, θ' = θ + v' dt``, keeps
    ``θ'`` inside the limits and ``|v'| <= v_max``.

    Args:
        limits: Position limits; ``velocity_rad_s`` is v_max unless ``velocity_limit`` is given.
        theta: Joint coordinates per velocity DoF, shape (nv,) [rad].
        v: Joint velocities, shape (nv,) [rad/s].
        dt: Control period [s] > 0.
        config: Margin and braking deceleration.
        velocity_limit: v_max per joint [rad/s]; None for ``limits.velocity_rad_s``.
    """
    v_max = limits.velocity_rad_s if velocity_limit is None else velocity_limit
    return _bounds(limits, theta, v, v_max, dt, config, True)


def _bounds(limits, theta, v, v_max, dt, config, accel):
    n = limits.nv
    if theta.shape != (n,) or v.shape != (n,) or np.shape(v_max) != (n,):
        raise ConfigError('joint_limits', (theta.shape, v.shape, np.shape(v_max)), f'({n},)')
    lo, hi = np.empty(n), np.empty(n)
    args = (theta, v, limits.lower_rad, limits.upper_rad, v_max)
    call_kernel(
        kernels().joint_limit_bounds,
        args,
        config.position_margin_rad,
        config.braking_deceleration_rad_s2,
        float(dt),
        accel,
        lo,
        hi,
    )
    return lo, hi


def joint_range_gradient(limits: JointLimits, theta: np.ndarray) -> np.ndarray:
    """Gradient of Liégeois' joint-range criterion, shape (nv,) [1/rad].

    ``H_jl(θ) = -1/(2 n) Σ_i ((θ_i - θ_mid,i) / (U_i - L_i))^2`` over the n joints with both
    limits finite (0 for the others, e.g. continuous joints), maximal at mid-range; so
    ``g += α_jl ∇H_jl`` with α_jl > 0 pushes joints towards the middle of their range
    (A. Liégeois, IEEE SMC 1977).
    """
    bounded = np.isfinite(limits.lower_rad) & np.isfinite(limits.upper_rad)
    n = int(bounded.sum())
    grad = np.zeros(limits.nv)
    if n == 0:
        return grad
    lower, upper = limits.lower_rad[bounded], limits.upper_rad[bounded]
    span = np.maximum(upper - lower, 1e-9)
    grad[bounded] = -(theta[bounded] - 0.5 * (lower + upper)) / (n * span * span)
    return grad
