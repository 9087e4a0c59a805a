"""A sequence of end-effector goals, each sent at a time or on arrival at the previous one.

:class:`TargetSequence` is the pure state machine of the ``target_sequencer`` node: given the
time since the sequence started and the measured end-effector position, it says which goal is
current. Goal ``i + 1`` follows goal ``i`` at its ``time_s`` (seconds since the start), or,
with ``time_s < 0``, once the end effector is within ``tolerance_m`` of goal ``i``. The
sequence is done when the end effector is within the tolerance of the last goal (arrival is
judged on the position only).

Each goal carries an orientation (quaternion ``x, y, z, w`` in world) or none: a goal without
one is sent with :attr:`TargetSequence.hold_xyzw`, the end effector's orientation at the first
joint state (set by the node), so that the orientation task (``task.orientation: true``) holds
the hand instead of turning it to the world's identity.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from collidability_ros.core.exceptions import ConfigError

__all__ = ['Target', 'TargetSequence', 'SequencerSettings', 'sequencer_settings', 'UNSET_XYZW']

#: ``targets.<name>.orientation_xyzw`` default: no orientation of its own (hold the start one).
UNSET_XYZW = (0.0, 0.0, 0.0, 0.0)
#: A given quaternion's norm may differ from 1 by this much (then it is normalised).
_UNIT_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Target:
    """One goal.

    Attributes:
        name: Its name (for logs).
        p_W: Goal position in world [m], shape (3,).
        time_s: Time since the start when it is sent [s]; < 0: on arrival at the previous one.
        xyzw: Goal orientation in world, unit quaternion ``(x, y, z, w)`` (normalised here), or
            None: the sequence's held orientation.
    """

    name: str
    p_W: tuple[float, float, float]
    time_s: float = -1.0
    xyzw: tuple[float, float, float, float] | None = None

    def __post_init__(self):
        """Finite position of three values, finite time, a unit quaternion or None."""
        if len(self.p_W) != 3 or not all(math.isfinite(x) for x in self.p_W):
            raise ConfigError(f'targets.{self.name}.position_m', self.p_W, '3 finite values [m]')
        if not math.isfinite(self.time_s):
            raise ConfigError(f'targets.{self.name}.time_s', self.time_s, 'a finite time [s]')
        if self.xyzw is not None:
            q = tuple(float(x) for x in self.xyzw)
            norm = math.sqrt(sum(x * x for x in q)) if all(map(math.isfinite, q)) else math.nan
            if len(q) != 4 or not abs(norm - 1.0) <= _UNIT_TOLERANCE:
                raise ConfigError(
                    f'targets.{self.name}.orientation_xyzw',
                    self.xyzw,
                    f'4 finite values x, y, z, w of norm 1 (within {_UNIT_TOLERANCE:g}), or '
                    f'{list(UNSET_XYZW)} to hold the start orientation',
                )
            object.__setattr__(self, 'xyzw', tuple(x / norm for x in q))


class TargetSequence:
    """Which goal is current (see the module docstring).

    Args:
        targets: The goals, in order (at least one).
        tolerance_m: Arrival tolerance [m] > 0.
    """

    def __init__(self, targets: list[Target], tolerance_m: float):
        if not targets:
            raise ConfigError('targets', [], 'at least one target name')
        if not (math.isfinite(tolerance_m) and tolerance_m > 0.0):
            raise ConfigError('tolerance_m', tolerance_m, 'a finite distance > 0 [m]')
        self.targets = tuple(targets)
        self.tolerance_m = tolerance_m
        self.index = 0
        self.reached: list[bool] = [False] * len(targets)
        #: Orientation (x, y, z, w) of the goals without their own (None until the node sets
        #: it to the end effector's at the first joint state).
        self.hold_xyzw: tuple[float, float, float, float] | None = None

    @property
    def current(self) -> Target:
        """The goal being sent."""
        return self.targets[self.index]

    @property
    def current_xyzw(self) -> tuple[float, float, float, float] | None:
        """Orientation sent with the current goal: its own, else the held one."""
        own = self.current.xyzw
        return own if own is not None else self.hold_xyzw

    @property
    def done(self) -> bool:
        """Every goal was reached (the last one is)."""
        return self.reached[-1]

    def update(self, t_s: float, p_WE: np.ndarray) -> bool:
        """Advance with time ``t_s`` [s] since the start and the end effector at ``p_WE`` [m].

        Returns True when the current goal changed.
        """
        changed = False
        while True:
            here = np.linalg.norm(np.asarray(p_WE) - self.current.p_W) <= self.tolerance_m
            if here:
                self.reached[self.index] = True
            if self.index + 1 >= len(self.targets):
                return changed
            nxt = self.targets[self.index + 1]
            due = t_s >= nxt.time_s if nxt.time_s >= 0.0 else self.reached[self.index]
            if not due:
                return changed
            self.index += 1
            changed = True


@dataclass(frozen=True)
class SequencerSettings:
    """``target_sequencer`` node settings.

    Attributes:
        robot: The robot model (its end-effector frame judges arrival).
        targets: The goals.
        tolerance_m: Arrival tolerance [m].
        topic: Topic of the goals.
        frame_id: ``header.frame_id`` of the goals.
        republish_rate_hz: Re-send rate of the current goal [Hz].
        exit_when_done: Exit once the last goal is reached.
    """

    robot: object
    targets: tuple[Target, ...]
    tolerance_m: float
    topic: str
    frame_id: str
    republish_rate_hz: float
    exit_when_done: bool


def sequencer_settings(p: dict, base_dir=None) -> SequencerSettings:
    """Settings from resolved :data:`~.params.SEQUENCER` values."""
    from collidability_ros.core.config.params import SEQUENCER
    from collidability_ros.core.config.scenario import robot_from_params

    names = p['targets.names'] or ()
    if not names:
        raise ConfigError(f'{SEQUENCER.node}.targets.names', names, 'at least one goal name')
    targets = []
    for n in names:
        xyzw = tuple(p.get(f'targets.{n}.orientation_xyzw', UNSET_XYZW))
        own = None if xyzw == UNSET_XYZW else xyzw
        targets.append(
            Target(n, tuple(p[f'targets.{n}.position_m']), p[f'targets.{n}.time_s'], own)
        )
    return SequencerSettings(
        robot=robot_from_params(p, SEQUENCER.node, base_dir),
        targets=tuple(targets),
        tolerance_m=p['tolerance_m'],
        topic=p['topic'],
        frame_id=p['frame_id'],
        republish_rate_hz=p['republish_rate_hz'],
        exit_when_done=p['exit_when_done'],
    )
