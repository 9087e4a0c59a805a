"""Simulated arm: Pinocchio forward dynamics integrated at a fixed time step.

Two modes:

- ``torque``: the command is a joint torque τ [N m]. With viscous damping D and an optional
  external wrench at the end effector, ``a = ABA(q, v, τ - D v, f_ext)``, then semi-implicit
  (symplectic) Euler on the configuration manifold, as in Pinocchio's
  ``examples/simulation-pendulum.py``:  ``v += a dt;  q = integrate(q, v dt)``.
- ``velocity``: the command is a joint velocity θdot [rad/s], tracked exactly (an ideal
  velocity-controlled arm): ``v = θdot;  q = integrate(q, v dt)``. The reported torque is the
  inverse-dynamics torque that realises the step; external wrenches are then ignored (the ideal
  velocity loop rejects them).

Bounds are enforced at the plant: the commanded torque (torque mode) or velocity (velocity
mode) is clipped to its bound, and so is the integrated velocity in torque mode (a velocity
bound stands for a hard actuator limit); every clip is reported in :class:`PlantState`.

The plant owns a copy of the model (its gravity is a plant parameter, the caller's model is
never modified) and its own data. Stepping is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from collidability_ros.core._checks import (
    finite_vector,
    joint_vector,
    positive_vector,
    set_positive_field,
)
from collidability_ros.core.exceptions import ConfigError, InputError, ModelError

__all__ = ['PlantConfig', 'PlantState', 'EndEffectorWrench', 'Plant']

PlantMode = Literal['torque', 'velocity']


@dataclass(frozen=True)
class PlantConfig:
    """Parameters of the simulated arm.

    Attributes:
        time_step_s: Integration step dt [s] > 0.
        mode: ``'torque'`` (command τ [N m]) or ``'velocity'`` (command θdot [rad/s]).
        gravity_m_s2: Gravity vector in W [m/s^2].
        joint_damping_nm_s_per_rad: Viscous damping D >= 0 [N m s/rad], scalar or per joint.
        torque_limit_nm: τ_max [N m] > 0, scalar or per joint, or None (unbounded).
        velocity_limit_rad_s: θdot_max [rad/s] > 0, scalar or per joint, or None (unbounded).
    """

    time_step_s: float = 1e-3
    mode: PlantMode = 'torque'
    gravity_m_s2: tuple[float, float, float] = (0.0, 0.0, -9.81)
    joint_damping_nm_s_per_rad: float | tuple[float, ...] = 0.0
    torque_limit_nm: tuple[float, ...] | None = None
    velocity_limit_rad_s: tuple[float, ...] | None = None

    def __post_init__(self):
        """Validate; store vectors as tuples so that the config is hashable."""
        set_positive_field(self, 'time_step_s', '[s]')
        if self.mode not in ('torque', 'velocity'):
            raise ConfigError('mode', self.mode, "'torque' or 'velocity'")
        gravity = finite_vector('gravity_m_s2', self.gravity_m_s2, 3)
        object.__setattr__(self, 'gravity_m_s2', tuple(gravity.tolist()))
        damping = np.atleast_1d(np.asarray(self.joint_damping_nm_s_per_rad, dtype=float))
        if damping.ndim != 1 or not (np.isfinite(damping).all() and (damping >= 0.0).all()):
            raise ConfigError(
                'joint_damping_nm_s_per_rad', self.joint_damping_nm_s_per_rad, 'values >= 0'
            )
        scalar = np.ndim(self.joint_damping_nm_s_per_rad) == 0
        damping = float(damping[0]) if scalar else tuple(damping.tolist())
        object.__setattr__(self, 'joint_damping_nm_s_per_rad', damping)
        for name, unit in (('torque_limit_nm', '[N m]'), ('velocity_limit_rad_s', '[rad/s]')):
            if getattr(self, name) is not None:
                limits = positive_vector(name, np.atleast_1d(getattr(self, name)), unit)
                object.__setattr__(self, name, tuple(limits.tolist()))


@dataclass(frozen=True)
class EndEffectorWrench:
    """External wrench applied at the end-effector frame origin E.

    Attributes:
        force_n: Force, shape (3,) [N].
        torque_nm: Moment about E, shape (3,) [N m].
        expressed_in: ``'world'`` (axes of W) or ``'ee'`` (axes of the end-effector frame).
    """

    force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    expressed_in: Literal['world', 'ee'] = 'world'

    def __post_init__(self):
        """Validate; store vectors as tuples."""
        if self.expressed_in not in ('world', 'ee'):
            raise InputError('expressed_in', self.expressed_in, "must be 'world' or 'ee'")
        for name in ('force_n', 'torque_nm'):
            try:
                x = finite_vector(name, getattr(self, name), 3)
            except ConfigError as err:
                raise InputError(name, getattr(self, name), 'expected 3 finite values') from err
            object.__setattr__(self, name, tuple(x.tolist()))


@dataclass(frozen=True)
class PlantState:
    """State of the plant after a step.

    Attributes:
        t: Simulated time [s].
        q: Joint configuration, shape (nq,) [rad].
        v: Joint velocity, shape (nv,) [rad/s].
        a: Joint acceleration of the last step, shape (nv,) [rad/s^2].
        tau_applied: Joint torque that acted in the last step (after clipping, before damping
            and external forces), shape (nv,) [N m].
        torque_clipped: Torque mode: the torque command was clipped to its bound. Velocity
            mode: the inverse-dynamics torque of the step exceeds the bound (reported only;
            the ideal velocity loop is not limited by it).
        velocity_clipped: The velocity (command or integrated) was clipped in the last step.
        excess: Largest relative excess over an enforced bound in the last step (``|x| /
            bound - 1``; 0 within them): how far past its bound a clipped value was (velocity
            mode: the velocity bound only).
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau_applied: np.ndarray
    torque_clipped: bool = False
    velocity_clipped: bool = False
    excess: float = 0.0

    @property
    def clipped(self) -> bool:
        """True when anything was clipped or over its bound in the last step."""
        return self.torque_clipped or self.velocity_clipped


class Plant:
    """A simulated arm stepping Pinocchio dynamics (see the module docstring).

    Args:
        model: Robot model; copied (with the configured gravity), never modified.
        config: Plant parameters.
        q0: Initial configuration, shape (nq,) [rad].
        v0: Initial velocity, shape (nv,) [rad/s]; zero when None.
        ee_frame: Name or index of the frame where an :class:`EndEffectorWrench` acts.
    """

    def __init__(
        self,
        model: pin.Model,
        config: PlantConfig,
        q0: np.ndarray,
        v0: np.ndarray | None = None,
        ee_frame: str | int = 'ee',
    ):
        """Copy the model, set its gravity, size the per-joint parameters and the state."""
        self.config = config
        self.model = model.copy()
        self.model.gravity = pin.Motion(np.array(config.gravity_m_s2), np.zeros(3))
        self.data = self.model.createData()
        nv = self.model.nv
        self.ee_frame_id = _frame_id(self.model, ee_frame)
        self._damping = _per_joint('joint_damping_nm_s_per_rad', config, nv)
        self._tau_max = _per_joint('torque_limit_nm', config, nv)
        self._v_max = _per_joint('velocity_limit_rad_s', config, nv)
        self.reset(q0, v0)

    def reset(self, q0: np.ndarray, v0: np.ndarray | None = None) -> PlantState:
        """Restart at t = 0 from (q0, v0) [rad, rad/s] (v0 = 0 when None)."""
        nq, nv = self.model.nq, self.model.nv
        q = np.array(q0, dtype=float)
        v = np.zeros(nv) if v0 is None else np.array(v0, dtype=float)
        if q.shape != (nq,) or v.shape != (nv,):
            raise InputError('q0, v0', (q.shape, v.shape), f'need shapes ({nq},), ({nv},)')
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise InputError('q0, v0', (q, v), 'must be finite')
        self._steps = 0
        self._state = PlantState(0.0, q, v, np.zeros(nv), np.zeros(nv))
        return self._state

    @property
    def state(self) -> PlantState:
        """The current state (immutable snapshot)."""
        return self._state

    def step(self, command: np.ndarray, wrench: EndEffectorWrench | None = None) -> PlantState:
        """Advance one time step under ``command`` (τ [N m] or θdot [rad/s] by mode).

        Args:
            command: Joint torque (torque mode) or joint velocity (velocity mode), shape (nv,).
            wrench: External wrench at the end effector during the step (torque mode only).

        Raises:
            InputError: the command has the wrong shape or is not finite.
        """
        command = joint_vector('command', command, self.model.nv)
        if not np.isfinite(command).all():
            raise InputError('command', command, 'must be finite')
        if self.config.mode == 'torque':
            state = self._torque_step(command, wrench)
        else:
            state = self._velocity_step(command)
        self._state = state
        return state

    def external_torque(self, q: np.ndarray, wrench: EndEffectorWrench) -> np.ndarray:
        """Joint torque ``J^T w`` [N m] equivalent to ``wrench`` at configuration q."""
        pin.computeJointJacobians(self.model, self.data, q)
        frame = pin.LOCAL if wrench.expressed_in == 'ee' else pin.LOCAL_WORLD_ALIGNED
        J = pin.getFrameJacobian(self.model, self.data, self.ee_frame_id, frame)
        return J.T @ np.concatenate([wrench.force_n, wrench.torque_nm])

    def _torque_step(self, tau_cmd: np.ndarray, wrench: EndEffectorWrench | None) -> PlantState:
        """Semi-implicit Euler step of ``M a + N = τ - D v + J^T w``."""
        dt = self.config.time_step_s
        s = self._state
        tau = _clip(tau_cmd, self._tau_max)
        tau_net = tau - self._damping * s.v
        if wrench is None:
            a = pin.aba(self.model, self.data, s.q, s.v, tau_net)
        else:
            a = pin.aba(self.model, self.data, s.q, s.v, tau_net, self._fext(s.q, wrench))
        v_unclipped = s.v + a * dt
        v = _clip(v_unclipped, self._v_max)
        q = pin.integrate(self.model, s.q, v * dt)
        torque_clipped, velocity_clipped = tau is not tau_cmd, v is not v_unclipped
        excess = 0.0  # nothing over a bound unless something was clipped
        if torque_clipped or velocity_clipped:
            excess = max(_excess(tau_cmd, self._tau_max), _excess(v_unclipped, self._v_max))
        return self._advance(q, v, a.copy(), tau, torque_clipped, velocity_clipped, excess)

    def _velocity_step(self, qdot_cmd: np.ndarray) -> PlantState:
        """Exact tracking of the (clipped) velocity command; torque from inverse dynamics."""
        dt = self.config.time_step_s
        s = self._state
        v = _clip(qdot_cmd, self._v_max)
        a = (v - s.v) / dt
        tau = pin.rnea(self.model, self.data, s.q, s.v, a) + self._damping * s.v
        over = self._tau_max is not None and bool(np.any(np.abs(tau) > self._tau_max))
        q = pin.integrate(self.model, s.q, v * dt)
        clipped = v is not qdot_cmd
        # Only the velocity bound is enforced here (the torque one is reported).
        excess = _excess(qdot_cmd, self._v_max) if clipped else 0.0
        return self._advance(q, v, a, tau.copy(), over, clipped, excess)

    def _advance(self, q, v, a, tau, torque_clipped, velocity_clipped, excess) -> PlantState:
        """New state at t = (steps + 1) dt (no accumulated floating-point drift of t)."""
        self._steps += 1
        t = self._steps * self.config.time_step_s
        return PlantState(
            t, q, v, a, tau, bool(torque_clipped), bool(velocity_clipped), float(excess)
        )

    def _fext(self, q: np.ndarray, wrench: EndEffectorWrench) -> list:
        """The wrench as Pinocchio external forces, one per joint, in local joint frames."""
        frame = self.model.frames[self.ee_frame_id]
        f = np.array(wrench.force_n)
        m = np.array(wrench.torque_nm)
        if wrench.expressed_in == 'world':
            pin.forwardKinematics(self.model, self.data, q)
            R_WE = pin.updateFramePlacement(self.model, self.data, self.ee_frame_id).rotation
            f, m = R_WE.T @ f, R_WE.T @ m
        fext = [pin.Force.Zero() for _ in range(self.model.njoints)]
        fext[frame.parentJoint] = frame.placement.act(pin.Force(f, m))
        return fext


def _excess(x: np.ndarray, bound: np.ndarray | None) -> float:
    """Largest ``|x| / bound - 1`` over the joints, 0 within the bound or without one."""
    if bound is None:
        return 0.0
    return max(0.0, float(np.max(np.abs(x) / bound)) - 1.0)


def _clip(x: np.ndarray, bound: np.ndarray | None) -> np.ndarray:
    """X clipped to [-bound, bound]; the same object when nothing had to change."""
    if bound is None or np.all(np.abs(x) <= bound):
        return x
    return np.clip(x, -bound, bound)


def _per_joint(name: str, config: PlantConfig, nv: int) -> np.ndarray | None:
    """A per-joint config entry broadcast to shape (nv,), None when unset."""
    value = getattr(config, name)
    if value is None:
        return None
    x = np.asarray(value, dtype=float)
    if x.size == 1:
        return np.full(nv, float(x.reshape(-1)[0]))
    if x.shape != (nv,):
        raise ConfigError(name, value, f'a scalar or {nv} values (one per joint)')
    return x


def _frame_id(model: pin.Model, frame: str | int) -> int:
    """Index of a frame given by name or index, or ModelError listing the frames."""
    names = [f.name for f in model.frames]
    if isinstance(frame, str):
        if not model.existFrame(frame):
            raise ModelError(f'unknown end-effector frame {frame!r}', name=frame, valid=names)
        return model.getFrameId(frame)
    if not 0 <= frame < model.nframes:
        raise ModelError(f'frame index {frame} out of range', name=str(frame), valid=names)
    return int(frame)
