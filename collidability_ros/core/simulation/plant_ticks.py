"""The simulated plant as its node drives it: ticks of ``steps_per_joint_state`` plant steps.

A tick lasts ``tick_ns`` [ns], ``steps_per_joint_state`` integer plant periods
(:func:`~collidability_ros.core.simulation.simulator.period_ns` of the plant rate); tick ``k``
starts at ``k tick_ns`` of simulated time, as in
:func:`~collidability_ros.core.simulation.simulator.simulate`. A tick applies one command (joint
velocity [rad/s] or torque [N m], by the plant's mode) and the latest end-effector wrench for all
its steps. The safe command is zero velocity, or gravity compensation with damping
(``safe_damping_nm_s_per_rad`` [N m s/rad]) within the torque bound. A bound the controller left
to the plant (a relative excess over it above rounding, 1e-9) is reported as a warning text for
each step that had it.
"""

from __future__ import annotations

import numpy as np

from ..config.scenario import PlantSettings
from ..laws.dynamic_law import gravity_compensation_with_damping
from ..plant.plant import EndEffectorWrench, Plant
from .simulator import period_ns

__all__ = ['PlantTicks']

#: Relative excess over a bound below which a clip is rounding at the bound, not worth a warning.
ROUNDING = 1e-9


class PlantTicks:
    """The node's plant, its tick counter and its safe command.

    Args:
        settings: The plant node's settings (model, plant parameters, start state, rates,
            ``duration_s`` [s]: 0 for an unbounded run).

    Attributes:
        plant: The integrated plant (its ``state`` is the latest).
        tick_ns: Length of a tick [ns].
        ticks: Ticks of a run of ``duration_s`` (the one at 0 included), or None if unbounded.
        k: Ticks applied so far.
        wrench: The end-effector wrench acting on every step, or None.
    """

    def __init__(self, settings: PlantSettings):
        s = self.settings = settings
        self.plant = Plant(s.robot.model, s.plant, s.q0, s.v0, s.robot.ee_frame)
        self._safe_data = self.plant.model.createData()
        self.tick_ns = period_ns(1.0 / s.plant.time_step_s) * s.steps_per_joint_state
        duration_ns = int(round(s.duration_s * 1e9))
        self.ticks = duration_ns // self.tick_ns + 1 if s.duration_s > 0.0 else None
        self.k = 0
        self.wrench: EndEffectorWrench | None = None

    @property
    def t_ns(self) -> int:
        """Simulated time [ns] at the start of tick ``k``."""
        return self.k * self.tick_ns

    @property
    def finished(self) -> bool:
        """A bounded run has applied all its ticks."""
        return self.ticks is not None and self.k >= self.ticks

    def safe_command(self) -> np.ndarray:
        """Zero velocity, or gravity compensation with damping at the current state [N m]."""
        s, state = self.settings, self.plant.state
        if s.plant.mode == 'velocity':
            return np.zeros(s.robot.nv)
        limit = s.plant.torque_limit_nm or (np.inf,)
        return gravity_compensation_with_damping(
            self.plant.model,
            self._safe_data,
            state.q,
            state.v,
            s.safe_damping_nm_s_per_rad,
            limit,
        ).tau

    def advance(self, command: np.ndarray) -> list[str]:
        """Apply ``command`` for one tick; the clip warnings of its steps (often none)."""
        warnings = []
        for _ in range(self.settings.steps_per_joint_state):
            state = self.plant.step(command, self.wrench)
            if state.excess > ROUNDING:
                what = (
                    'torque to its bound (torque_limit_nm)'
                    if state.torque_clipped and self.settings.plant.mode == 'torque'
                    else 'velocity to its bound (velocity_limit_rad_s)'
                )
                warnings.append(
                    f'clipped the joint {what}, {100 * state.excess:.3g} % over it; the '
                    'controller should keep it'
                )
        self.k += 1
        return warnings
