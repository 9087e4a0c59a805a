"""The controller node's latest inputs, their problems, and what a control period does with them.

:class:`ControlInputs` keeps the newest joint state (stamp [ns], ``q`` [rad], ``v`` [rad/s]),
the newest obstacle state (stamp [ns], spheres) and the problems the inputs have now, by key
(``joint_states``, ``joint_states_stale``, ``obstacles``, ``obstacles_stale``, ``control``;
each with a text naming it). For the joint state stamped ``t_ns``, :meth:`ControlInputs.decide`
says what to publish:

- :data:`WAIT`: lockstep, no obstacle state yet (the plant re-publishes until there is one);
- :data:`SAFE`: the safe command, while a problem lasts: no obstacles (realtime), obstacles
  older than ``obstacle_timeout_s`` [s] at the control time, a bad or stale joint state;
- :data:`CONTROL`: the law, at control time ``t_s`` [s] counted from the epoch (0 in lockstep;
  realtime: the stamp of the first state acted on), with the obstacles on that clock.

:func:`warm_up` runs a probe period before the first real one, so that it is not slow.

:class:`PeriodCounts` (``ControlInputs.counts``) counts the periods between two diagnostics;
:meth:`ControlInputs.status` is the diagnostics level and message.
"""

from __future__ import annotations

from dataclasses import dataclass
import time

import numpy as np

from ..commands.live_command import status_code
from ..exceptions import CollidabilityError, InputError, NumericalError
from ..model.obstacles import SphereObstacles
from .controller import ControllerOutput, RedundancyController

__all__ = [
    'ControlInputs',
    'Decision',
    'ControlStep',
    'PeriodCounts',
    'warm_up',
    'WAIT',
    'SAFE',
    'CONTROL',
]

#: :attr:`Decision.action`: publish nothing / the safe command / the law's command.
WAIT = 'wait'
SAFE = 'safe'
CONTROL = 'control'


@dataclass(frozen=True)
class Decision:
    """What to publish for one joint state.

    Attributes:
        action: :data:`WAIT`, :data:`SAFE` or :data:`CONTROL`.
        problem: Key of a problem this decision raised (to be warned about), or None.
        t_s: :data:`CONTROL`: the control time [s].
        obstacles: :data:`CONTROL`: the obstacles, stamped on the control clock.
    """

    action: str
    problem: str | None = None
    t_s: float = 0.0
    obstacles: SphereObstacles | None = None


@dataclass(frozen=True)
class ControlStep:
    """A law step: its output and how long it took [us] (wall clock, ``perf_counter``)."""

    out: ControllerOutput
    step_us: float

    @property
    def scaled(self) -> bool:
        """The bounds scaled the task or the null-space motion."""
        return self.out.task_scale < 1.0 or self.out.null_scale < 1.0

    def status_code(self, stale_command: bool) -> int:
        """The live-command status of this step (``stale_command``: the live twist is stale)."""
        out = self.out
        safety = 0 if out.safety is None else out.safety.status
        task_scaled, joint_bound = out.task_scale < 1.0, bool(out.saturated_joints)
        return status_code(False, stale_command, task_scaled, joint_bound, safety)


class ControlInputs:
    """The controller's latest inputs and their current problems (see the module docstring).

    Args:
        lockstep: Lockstep timing (control time is the stamp itself; obstacles awaited).
        joint_state_timeout_s: Age [s] beyond which the joint state is stale.
        obstacle_timeout_s: Age [s] at the control time beyond which the obstacles are stale.
    """

    def __init__(self, lockstep: bool, joint_state_timeout_s: float, obstacle_timeout_s: float):
        self.lockstep = lockstep
        self.joint_state_timeout_s = joint_state_timeout_s
        self.obstacle_timeout_s = obstacle_timeout_s
        self.state: tuple[int, np.ndarray, np.ndarray] | None = None
        self.obstacles: tuple[int, SphereObstacles] | None = None
        self.problems: dict[str, str] = {}
        self.epoch_ns: int | None = 0 if lockstep else None
        self.counts = PeriodCounts()  # since the last diagnostics
        self._shifted: tuple[tuple[int, int], SphereObstacles] | None = None

    def set_state(self, t_ns: int, q: np.ndarray, v: np.ndarray) -> None:
        """A valid joint state stamped ``t_ns`` [ns]: the latest one."""
        self.problems.pop('joint_states', None)
        self.state = (t_ns, q, v)

    def set_obstacles(self, obstacles: tuple[int, SphereObstacles] | None) -> None:
        """A valid obstacle state (stamp [ns], spheres), or None after a malformed one."""
        if obstacles is not None:
            self.problems.pop('obstacles', None)
        self.obstacles = obstacles

    @property
    def q(self) -> np.ndarray | None:
        """The latest joint configuration [rad], or None before the first state."""
        return None if self.state is None else self.state[1]

    def safe_command(self, controller: RedundancyController) -> np.ndarray | None:
        """The safe command of ``controller``'s law, or None (dynamic law, no state yet).

        Zero velocity [rad/s] (kinematic law), or gravity compensation with damping [N m] at
        the latest state (dynamic law; without a state, the plant's watchdog holds the arm).
        """
        if controller.config.law == 'kinematic':
            return np.zeros(controller.robot.nv)
        if self.state is None:
            return None
        return controller.safe_command(self.state[1], self.state[2])

    def check_state_age(self, now_ns: int) -> bool:
        """True (problem ``joint_states_stale`` raised) if the state is stale at ``now_ns``."""
        age_s = (now_ns - self.state[0]) * 1e-9
        if age_s > self.joint_state_timeout_s:
            self.problems['joint_states_stale'] = (
                f'stale joint_states: {age_s:.3f} s old '
                f'(joint_state_timeout_s {self.joint_state_timeout_s})'
            )
            return True
        self.problems.pop('joint_states_stale', None)
        return False

    def decide(self, t_ns: int) -> Decision:
        """What to publish for the latest joint state, stamped ``t_ns`` [ns]."""
        if self.obstacles is None:
            raised = None
            if not self.lockstep and 'obstacles' not in self.problems:
                self.problems['obstacles'] = 'no obstacles yet'
                raised = 'obstacles'
            if 'obstacles' in self.problems:  # else (lockstep) wait for the first state
                return Decision(SAFE, raised)
            return Decision(WAIT)
        obs_ns, spheres = self.obstacles
        age_s = (t_ns - obs_ns) * 1e-9
        if age_s > self.obstacle_timeout_s:
            self.problems['obstacles_stale'] = (
                f'stale obstacles: {age_s:.3f} s old at the control time '
                f'(obstacle_timeout_s {self.obstacle_timeout_s})'
            )
            return Decision(SAFE, 'obstacles_stale')
        self.problems.pop('obstacles_stale', None)
        if any(k.startswith('joint_states') for k in self.problems):  # last state is bad
            return Decision(SAFE)
        if self.epoch_ns is None:
            self.epoch_ns = t_ns
        key = (obs_ns, self.epoch_ns)
        if self._shifted is None or self._shifted[0] != key:  # a new state: on its stamp
            stamp_s = (obs_ns - self.epoch_ns) * 1e-9
            shifted = SphereObstacles(spheres.p_WO, spheres.v_WO, spheres.radius, stamp_s)
            self._shifted = (key, shifted)
        return Decision(CONTROL, t_s=(t_ns - self.epoch_ns) * 1e-9, obstacles=self._shifted[1])

    def control(self, controller: RedundancyController, decision: Decision) -> ControlStep | None:
        """Run the law for a :data:`CONTROL` decision on the latest state.

        Returns:
            The step, or None when it failed (problem ``control`` raised; the law's
            InputError or NumericalError named in its text).
        """
        _, q, v = self.state
        start = time.perf_counter_ns()
        try:
            out = controller.step(decision.t_s, q, v, decision.obstacles)
        except (InputError, NumericalError) as err:
            self.problems['control'] = f'control step failed: {err}'
            return None
        step_us = (time.perf_counter_ns() - start) * 1e-3
        self.problems.pop('control', None)
        return ControlStep(out, step_us)

    def status(self, scaled_periods: int) -> tuple[str, str]:
        """Diagnostics level and message: problems first, then saturation, then progress."""
        if self.problems:
            return 'ERROR', '; '.join(self.problems.values())
        if scaled_periods:
            return 'WARN', 'saturating: task or null-space motion scaled'
        if self.state is None:
            return 'OK', 'waiting for joint_states'
        return 'OK', 'tracking'


def warm_up(controller: RedundancyController) -> CollidabilityError | None:
    """A probe period on the neutral configuration, then a reset: compiled kernels load now.

    The probe is one sphere 0.1 m in radius, far from the arm. Returns the error of a failed
    probe step (the first real step will then be slow), else None.
    """
    robot = controller.robot
    probe = SphereObstacles([[10.0, 10.0, 10.0]], [[0.1, 0.0, 0.0]], [0.1])
    error = None
    try:
        controller.step(0.0, robot.neutral(), np.zeros(robot.nv), probe)
    except CollidabilityError as err:
        error = err
    controller.reset()
    return error


class PeriodCounts:
    """Control periods since the last diagnostics: law steps, safe ones, scaled ones.

    ``step_us_max`` is the longest law step [us]; ``safety_slowed`` and ``safety_halted`` count
    the steps whose command the safety filter changed, and those where no command within the
    bounds kept every pair clear (with the filter on).
    """

    def __init__(self) -> None:
        self.values: dict[str, float] = {}
        self.take()

    def stepped(self, step: ControlStep) -> None:
        """A law step."""
        v = self.values
        v['steps'] += 1
        v['scaled'] += int(step.scaled)
        v['step_us_max'] = max(v['step_us_max'], step.step_us)
        safety = step.out.safety
        if safety is not None:
            v['safety_slowed'] += int(safety.changed)
            v['safety_halted'] += int(safety.infeasible)

    def safe(self) -> None:
        """A safe command was published."""
        self.values['safe'] += 1

    def take(self) -> dict[str, float]:
        """The counts so far (``steps``, ``safe``, ``scaled``, ``step_us_max``); then zero."""
        taken = self.values
        self.values = {
            'steps': 0,
            'safe': 0,
            'scaled': 0,
            'step_us_max': 0.0,
            'safety_slowed': 0,
            'safety_halted': 0,
        }
        return taken
