"""Safety filter: a hard distance constraint on the robot's real geometry, after the law.

The paper's laws shape the null-space motion only; when the null space cannot carry a link out
of a sphere's way nothing stops the contact. The filter holds a control barrier function on
the signed distance ``d`` between every collision object of the URDF (its convex hull, which
contains the mesh, so a hull distance is a lower bound of the mesh distance) and every
obstacle sphere within the influence distance ``d_i``:

    ddot >= -gamma (d - d_s)        with  ddot = n^T (v_O - J_p v+)

where ``n`` is the unit normal from the robot's witness point to the sphere, ``J_p`` the point
Jacobian at the witness point, ``v_O`` the sphere's velocity and ``v+`` the joint velocity of
the next control sample. ``d_s`` is the margin kept. For the kinematic law ``v+`` is the
command itself; for the dynamic law it is the semi-implicit Euler step of the paper's
dynamics, ``v+ = v + T M^-1 (tau - N)``, so the same row is linear in tau.

Why this form for the torque law (and not an exponential CBF on ``dddot``): on the sampled
plant the next position follows from the next velocity, so the first-order barrier on ``v+``
is of relative degree one in tau and needs neither ``Jdot_p v`` nor the dropped curvature
term. Held at every sample it keeps the approach speed below ``gamma (d - d_s)``, so from one
sample to the next the allowed approach speed shrinks by about ``gamma`` times the approach
speed times T: the braking it asks grows with gamma and the approach speed, not with 1/T.

The filtered command is the closest one to the law's in a task-weighted norm,

    min  1/2 w_t |J dx|^2 + 1/2 w_n |(I - J^+ J) dx|^2 + 1/2 eps |dx|^2

(``dx`` the change of qdot, or of the joint acceleration ``M^-1 dtau`` for the torque law),
subject to the safety rows and the law's own bounds (velocity or torque, the joint-limit
rows): the null-space motion gives way first, the task only when it must (OSCBF's split).
When no command within the bounds satisfies every row, the rows become soft (DAQP's soft
constraints: the smallest violation within the hard bounds) and the step reports
``infeasible``; the bounds are never broken.

What it does not guarantee: a sphere that approaches faster than the arm can retreat
(bounded speed or torque), a sphere the tracker sees late, and the linearisation error of
one control period (keep ``d_s`` above the distance a point moves in one period).
"""

from __future__ import annotations

from dataclasses import dataclass

from .exceptions import ConfigError

__all__ = ['SafetyConfig']


@dataclass(frozen=True)
class SafetyConfig:
    """Parameters of the safety filter.

    Attributes:
        influence_distance_m: d_i: pairs farther apart are not constrained [m].
        margin_m: d_s: the distance the filter keeps [m] (>= 0, < d_i).
        gain_per_s: gamma of the barrier ``ddot >= -gamma (d - d_s)`` [1/s].
        task_weight: w_t of the change of the task motion in the cost (>= w_n = 1: the null
            space gives way first).
        plane: Also keep every collision object on the free side of the controller's keep-out
            plane (when one is configured), with the same barrier.
    """

    influence_distance_m: float = 0.3
    margin_m: float = 0.02
    gain_per_s: float = 5.0
    task_weight: float = 100.0
    plane: bool = True

    def __post_init__(self) -> None:
        for name in ('influence_distance_m', 'margin_m', 'gain_per_s', 'task_weight'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ConfigError(f'safety.{name}', value, 'a finite number')
            object.__setattr__(self, name, float(value))
        if not 0.0 < self.influence_distance_m < 10.0:
            raise ConfigError(
                'safety.influence_distance_m', self.influence_distance_m, 'a number in (0, 10) [m]'
            )
        if not 0.0 <= self.margin_m < self.influence_distance_m:
            raise ConfigError(
                'safety.margin_m',
                self.margin_m,
                f'a number >= 0 and < safety.influence_distance_m ({self.influence_distance_m:g}) '
                '[m]',
            )
        if not 0.0 < self.gain_per_s < 1e4:
            raise ConfigError('safety.gain_per_s', self.gain_per_s, 'a number in (0, 1e4) [1/s]')
        if not 1.0 <= self.task_weight < 1e8:
            raise ConfigError('safety.task_weight', self.task_weight, 'a number in [1, 1e8)')
        if not isinstance(self.plane, bool):
            raise ConfigError('safety.plane', self.plane, 'true or false')
