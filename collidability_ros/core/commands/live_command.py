"""Live end-effector commands (MoveIt Servo style): twist shaping, online path to a goal, status.

:class:`LiveMotion` holds the desired end-effector motion (position ``p`` [m], velocity ``v``
[m/s], acceleration ``a`` [m/s^2], world frame) and advances it one control period at a time:

- **twist** input: the commanded velocity (clamped to ``max_speed_m_s``) is approached with
  ``|v_k+1 - v_k| <= max_acceleration_m_s2 dt`` per period. A twist older than ``timeout_s``
  (judged on its stamp against the control time) commands zero velocity: the desired motion
  decelerates to rest within the same bound, a smooth halt, never a jump.
- **pose** input: an online generator moves the desired position along the straight line to
  the goal: the velocity aims along ``goal - p`` with the largest speed that can still stop at
  the goal under the acceleration bound in discrete time (``v_max(d) = a dt (sqrt(1/4 + 2 d /
  (a dt^2)) - 1/2)``), capped at ``max_speed_m_s``, and is reached within the acceleration
  bound. From rest the path is exactly the straight line; a goal that pre-empts a motion
  starts from the current desired position and velocity (both continuous: per period the
  position moves at most ``max_speed dt`` and the velocity changes at most ``a dt``), the
  sideways velocity is braked within the bound and the path joins the line to the new goal.
  The goal is taken exactly once the remaining step is within one period's bounds.
- no input (hold): zero velocity, reached within the bound.
- **angular** part of a twist (world-frame angular velocity ``w`` [rad/s], used by the
  orientation task): clamped to ``max_angular_speed_rad_s`` and shaped as the linear part, with
  ``|w_k+1 - w_k| <= alpha dt`` where ``alpha = max_acceleration_m_s2 max_angular_speed_rad_s /
  max_speed_m_s`` (:attr:`LiveLimits.max_angular_acceleration_rad_s2`: the same time to full
  speed as the linear part, 0.25 s and 4 rad/s^2 by default); the desired orientation turns by
  ``R_k+1 = exp3(w_k+1 dt) R_k``. A stale twist, a goal or hold bring ``w`` to rest within the
  same bound; a pose goal's orientation is taken at once (``w`` set to zero with it).

Acceleration is piecewise constant per period (it may jump between periods: the dynamic law
gets ``xddot_d`` of bounded magnitude, not a jerk-limited one).

Status codes (:data:`STATUS`) mirror MoveIt Servo's ``StatusCode`` (moveit/moveit2,
moveit_ros/moveit_servo/include/moveit_servo/utils/datatypes.hpp: INVALID -1, NO_WARNING 0,
DECELERATE_FOR_APPROACHING_SINGULARITY 1, HALT_FOR_SINGULARITY 2,
DECELERATE_FOR_LEAVING_SINGULARITY 3, DECELERATE_FOR_COLLISION 4, HALT_FOR_COLLISION 5,
JOINT_BOUND 6); 7 and 8 are ours (Servo has no code for them).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
import pinocchio as pin

from collidability_ros.core.exceptions import ConfigError

__all__ = [
    'STATUS',
    'STATUS_TEXT',
    'COMMAND_TYPE_TWIST',
    'COMMAND_TYPE_POSE',
    'LiveLimits',
    'LiveMotion',
    'LiveTrajectory',
    'status_code',
    'clamp_norm',
    'stopping_speed',
    'fixed_frames',
]

#: Servo's CommandType numbering (datatypes.hpp: JOINT_JOG 0, TWIST 1, POSE 2).
COMMAND_TYPE_TWIST = 1
COMMAND_TYPE_POSE = 2

#: Our status codes: Servo's meanings where they match, 7 and 8 our own.
STATUS = {
    'INVALID': -1,  # no valid joint_states / obstacles: the safe command is published
    'NO_WARNING': 0,
    'DECELERATE_FOR_COLLISION': 4,  # the safety filter changed the command (core/laws/safety.py)
    'HALT_FOR_COLLISION': 5,  # no command within the bounds keeps every pair clear: the least
    # violation within them
    'JOINT_BOUND': 6,  # a joint command is saturated at a velocity/torque/position bound
    'STALE_COMMAND': 7,  # the live twist is older than command_in.timeout_s: decelerating
    'TASK_SCALED': 8,  # the bounds scaled the end-effector task (infeasible task, Sat / SNS)
}
STATUS_TEXT = {
    -1: 'invalid input: safe command',
    0: 'no warning',
    4: 'decelerating for collision',
    5: 'halted for collision',
    6: 'joint bound',
    7: 'stale command: decelerating to rest',
    8: 'infeasible task: scaled',
}


def status_code(
    safe: bool, stale: bool, task_scaled: bool, joint_bound: bool, safety: int = 0
) -> int:
    """The status of one control period, the most severe first.

    ``safety``: the safety filter's own code (0, 4 or 5, :mod:`.safety`) of the period.
    """
    if safe:
        return STATUS['INVALID']
    if safety == STATUS['HALT_FOR_COLLISION']:
        return safety
    if stale:
        return STATUS['STALE_COMMAND']
    if safety == STATUS['DECELERATE_FOR_COLLISION']:
        return safety
    if task_scaled:
        return STATUS['TASK_SCALED']
    if joint_bound:
        return STATUS['JOINT_BOUND']
    return STATUS['NO_WARNING']


@dataclass(frozen=True)
class LiveLimits:
    """Bounds of the desired end-effector motion of live commands.

    Attributes:
        max_speed_m_s: Speed bound [m/s] > 0.
        max_angular_speed_rad_s: Angular speed bound [rad/s] > 0 (twists are clamped to it).
        max_acceleration_m_s2: Acceleration bound [m/s^2] > 0.
        timeout_s: Twist staleness bound [s] > 0.
        goal_tolerance_m: A goal is reached within this distance [m] > 0.
    """

    max_speed_m_s: float = 0.25
    max_angular_speed_rad_s: float = 1.0
    max_acceleration_m_s2: float = 1.0
    timeout_s: float = 0.1
    goal_tolerance_m: float = 1e-3

    def __post_init__(self):
        """Every bound finite and > 0."""
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if not (isinstance(value, float) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f'command_in.{name}', value, 'a finite float > 0')

    @property
    def max_angular_acceleration_rad_s2(self) -> float:
        """Angular acceleration bound [rad/s^2]: the linear part's time to full speed."""
        return self.max_acceleration_m_s2 * self.max_angular_speed_rad_s / self.max_speed_m_s


def clamp_norm(x: np.ndarray, limit: float) -> np.ndarray:
    """``x`` scaled down to Euclidean norm ``limit`` if longer."""
    n = float(np.linalg.norm(x))
    return x if n <= limit else x * (limit / n)


def stopping_speed(distance_m: float, a_m_s2: float, dt_s: float) -> float:
    """Largest speed [m/s] that stops within ``distance_m`` with per-period decrements a dt.

    With speed s and steps p += v dt after each decrement, stopping from s = k a dt covers
    a dt^2 k (k + 1) / 2; solved for k (real-valued).
    """
    step = a_m_s2 * dt_s
    return step * (math.sqrt(0.25 + 2.0 * max(distance_m, 0.0) / (a_m_s2 * dt_s**2)) - 0.5)


def fixed_frames(model: pin.Model) -> dict[str, pin.SE3]:
    """Placement in world of every frame of ``model`` fixed to the world.

    A frame is fixed to the world when its parent joint is the universe joint (joint 0): the
    URDF's root link (``panda_link0``, ``base_link``), the ``universe`` frame and any link
    welded to them. Its placement is then constant.
    """
    return {f.name: pin.SE3(f.placement) for f in model.frames if f.parentJoint == 0}


class LiveMotion:
    """Desired end-effector motion driven by live twists or goals (see the module docstring).

    Args:
        limits: Speed, acceleration and timeout bounds.
        p_WE: Start position [m], world frame, shape (3,).
        R_WE: Start orientation in world (3, 3), or None: no desired orientation is kept
            (``R`` stays None until a goal sets one; the angular velocity is still shaped).
    """

    def __init__(self, limits: LiveLimits, p_WE: np.ndarray, R_WE: np.ndarray | None = None):
        self.limits = limits
        self.p = np.array(p_WE, dtype=float)
        self.v = np.zeros(3)
        self.a = np.zeros(3)
        self.R = None if R_WE is None else np.array(R_WE, dtype=float)
        self.w = np.zeros(3)
        self.mode = 'hold'
        self._twist: tuple[np.ndarray, np.ndarray, float] | None = None
        self.goal: np.ndarray | None = None
        self.stale = False

    def set_twist(self, v_W: np.ndarray, stamp_s: float, w_W: np.ndarray | None = None) -> None:
        """A twist issued at control time ``stamp_s``: linear [m/s], angular [rad/s], world."""
        lim = self.limits
        w = np.zeros(3) if w_W is None else np.array(w_W, dtype=float)
        self.mode = 'twist'
        self._twist = (
            clamp_norm(np.array(v_W, dtype=float), lim.max_speed_m_s),
            clamp_norm(w, lim.max_angular_speed_rad_s),
            stamp_s,
        )

    def set_orientation(self, R_WE: np.ndarray) -> None:
        """A goal orientation in world (3, 3): taken at once, the angular velocity with it."""
        self.R = np.array(R_WE, dtype=float)
        self.w = np.zeros(3)

    def set_goal(self, p_W: np.ndarray) -> None:
        """A goal position [m], world frame: pre-empts any motion from the current state."""
        self.mode = 'pose'
        self.goal = np.array(p_W, dtype=float)

    @property
    def goal_reached(self) -> bool:
        """A goal is set and the desired position is on it, at rest."""
        if self.goal is None:
            return False
        near = np.linalg.norm(self.goal - self.p) <= self.limits.goal_tolerance_m
        return bool(near and not np.any(self.v))

    def advance(self, t_s: float, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One period of ``dt_s`` [s] ending at control time ``t_s``: ``(p, v, a)``."""
        lim = self.limits
        dv_max = lim.max_acceleration_m_s2 * dt_s
        self.stale = False
        w_target = np.zeros(3)
        if self.mode == 'twist' and self._twist is not None:
            v_cmd, w_cmd, stamp_s = self._twist
            self.stale = t_s - stamp_s > lim.timeout_s
            if not self.stale:
                w_target = w_cmd
        self._turn(w_target, dt_s)
        if self.mode == 'pose' and self.goal is not None:
            delta = self.goal - self.p
            d = float(np.linalg.norm(delta))
            speed = min(lim.max_speed_m_s, stopping_speed(d, lim.max_acceleration_m_s2, dt_s))
            v_target = delta * (speed / d) if d > 0.0 else np.zeros(3)
            # last step: land on the goal at rest if one period's bounds allow it
            if d <= lim.max_speed_m_s * dt_s and np.linalg.norm(self.v) <= dv_max:
                if np.linalg.norm(delta / dt_s - self.v) <= dv_max or d == 0.0:
                    v_new = np.zeros(3)
                    self.a = (v_new - self.v) / dt_s
                    self.p, self.v = self.goal.copy(), v_new
                    return self.p.copy(), self.v.copy(), self.a.copy()
        elif self.mode == 'twist' and self._twist is not None:
            v_target = np.zeros(3) if self.stale else v_cmd
        else:
            v_target = np.zeros(3)
        v_new = self.v + clamp_norm(v_target - self.v, dv_max)
        v_new = clamp_norm(v_new, lim.max_speed_m_s)
        self.a = (v_new - self.v) / dt_s
        self.v = v_new
        self.p = self.p + v_new * dt_s
        return self.p.copy(), self.v.copy(), self.a.copy()

    def _turn(self, w_target: np.ndarray, dt_s: float) -> None:
        """The angular velocity one bounded step towards ``w_target``; the orientation turns."""
        lim = self.limits
        dw = clamp_norm(w_target - self.w, lim.max_angular_acceleration_rad_s2 * dt_s)
        self.w = clamp_norm(self.w + dw, lim.max_angular_speed_rad_s)
        if self.R is not None and np.any(self.w):
            self.R = pin.exp3(self.w * dt_s) @ self.R


class LiveTrajectory:
    """A live :class:`LiveMotion` where the controller expects a trajectory spec.

    The controller calls :meth:`build` with the end-effector position of its first state (so
    the motion starts where the arm is) and then ``sample(t)`` once per control step with
    nondecreasing times; each new time advances the motion by one period.

    Args:
        limits: Bounds of the motion.
        period_s: The control period [s].
    """

    start_time_s = 0.0

    def __init__(self, limits: LiveLimits, period_s: float, smoothing_time_s: float = 0.0):
        self.limits = limits
        self.period_s = period_s
        # Two identical first-order lags in series (a critically damped filter) on the desired
        # position: their kernel is >= 0 and sums to 1, so the output stays on the planned
        # line, within its speed and acceleration bounds, and its acceleration is continuous
        # (steps of at most 2 a_max alpha / (e dt)). 0: unfiltered.
        self.smoothing_time_s = smoothing_time_s
        self._alpha = 1.0 - math.exp(-period_s / smoothing_time_s) if smoothing_time_s else 1.0
        self._stages: list[np.ndarray] | None = None
        #: Orientation in W (3, 3) the next :meth:`build` starts from (the node sets it to the
        #: arm's at the first step when the orientation task is on; None: not kept).
        self.R_start: np.ndarray | None = None
        self.reset()

    def reset(self) -> None:
        """Unanchored again (the next :meth:`build` starts a new motion)."""
        self.motion: LiveMotion | None = None
        self._t_s: float | None = None
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def R_WE_d(self) -> np.ndarray | None:
        """Desired end-effector orientation in W (3, 3) of the orientation task.

        The start orientation turned by the angular twists, or the last goal orientation set
        (None: not kept; the controller then holds the orientation of its first step).
        """
        return self.R_start if self.motion is None else self.motion.R

    @R_WE_d.setter
    def R_WE_d(self, R_WE: np.ndarray) -> None:
        """A goal orientation, taken at once (before anchoring: the start orientation)."""
        if self.motion is None:
            self.R_start = np.array(R_WE, dtype=float)
        else:
            self.motion.set_orientation(R_WE)

    @property
    def omega_WE_d(self) -> np.ndarray:
        """Desired angular velocity in W [rad/s] (shaped angular twist), shape (3,)."""
        return np.zeros(3) if self.motion is None else self.motion.w.copy()

    def build(self, p_WE: np.ndarray) -> LiveTrajectory:
        """Anchor at ``p_WE`` [m] and :attr:`R_start` (the arm's at the first step), at rest."""
        self.motion = LiveMotion(self.limits, p_WE, self.R_start)
        self._t_s = None
        self._last = (self.motion.p.copy(), np.zeros(3), np.zeros(3))
        self._stages = [self.motion.p.copy(), self.motion.p.copy()]
        return self

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x_d, xdot_d, xddot_d) at control time ``t_s`` (one period past the previous one)."""
        if self.motion is None:
            raise ConfigError('command_in', 'unanchored', 'build(p_WE) before sample(t)')
        if self._t_s is None or t_s > self._t_s:
            if self._t_s is not None:
                planned = self.motion.advance(t_s, self.period_s)
                self._last = planned if self._alpha == 1.0 else self._filtered(planned[0])
            self._t_s = t_s
        return self._last

    def _filtered(self, p_planned: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One period of the two lags on the planned position: ``(p, v, a)`` of the output."""
        dt, (first, second) = self.period_s, self._stages
        first += self._alpha * (p_planned - first)
        p_prev, v_prev = second.copy(), self._last[1]
        second += self._alpha * (first - second)
        v = (second - p_prev) / dt
        return second.copy(), v, (v - v_prev) / dt
