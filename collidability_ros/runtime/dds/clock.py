"""rclpy-compatible time types: ``Time``, ``Duration``, ``ClockType``, ``Clock``, ``ROSClock``.

All values are integer nanoseconds internally (``nanoseconds`` [ns]); ``seconds=`` arguments
are in [s]. A :class:`ROSClock` reads the wall clock unless ROS time is active
(``use_sim_time``), then it returns the last ``/clock`` value.
"""

from __future__ import annotations

from enum import IntEnum
from functools import total_ordering
import time as _time

from collidability_ros.core.exceptions import InputError

__all__ = ['ClockType', 'Duration', 'Time', 'Clock', 'ROSClock', 'Infinite']

_NS = 1_000_000_000


class ClockType(IntEnum):
    """Clock kinds (values as rcl/time.h)."""

    UNINITIALIZED = 0
    ROS_TIME = 1
    SYSTEM_TIME = 2
    STEADY_TIME = 3


def _to_ns(seconds: float, nanoseconds: int) -> int:
    return int(round(seconds * _NS)) + int(nanoseconds)


@total_ordering
class Duration:
    """A signed span of time, as ``rclpy.duration.Duration``."""

    __slots__ = ('_nanoseconds',)

    def __init__(self, *, seconds: float = 0, nanoseconds: int = 0):
        self._nanoseconds = _to_ns(seconds, nanoseconds)

    @property
    def nanoseconds(self) -> int:
        """Duration [ns]."""
        return self._nanoseconds

    def to_msg(self):
        """``builtin_interfaces/msg/Duration`` (sec floored, nanosec in [0, 1e9))."""
        from collidability_ros.runtime.dds.interfaces import get_message

        sec, nanosec = divmod(self._nanoseconds, _NS)
        return get_message('builtin_interfaces/msg/Duration')(sec=sec, nanosec=nanosec)

    @classmethod
    def from_msg(cls, msg) -> Duration:
        """From a ``builtin_interfaces/msg/Duration``."""
        return cls(seconds=msg.sec, nanoseconds=msg.nanosec)

    def __eq__(self, other):
        return isinstance(other, Duration) and self._nanoseconds == other._nanoseconds

    def __lt__(self, other):
        if not isinstance(other, Duration):
            return NotImplemented
        return self._nanoseconds < other._nanoseconds

    def __hash__(self):
        return hash(self._nanoseconds)

    def __add__(self, other):
        if isinstance(other, Duration):
            return Duration(nanoseconds=self._nanoseconds + other._nanoseconds)
        return NotImplemented

    def __sub__(self, other):
        if isinstance(other, Duration):
            return Duration(nanoseconds=self._nanoseconds - other._nanoseconds)
        return NotImplemented

    def __mul__(self, factor):
        if isinstance(factor, (int, float)):
            return Duration(nanoseconds=int(self._nanoseconds * factor))
        return NotImplemented

    __rmul__ = __mul__

    def __repr__(self):
        return f'Duration(nanoseconds={self._nanoseconds})'


#: An infinite duration (as ``rclpy.duration.Infinite``).
Infinite = Duration(nanoseconds=2**63 - 1)


@total_ordering
class Time:
    """A point in time of one clock type, as ``rclpy.time.Time``."""

    __slots__ = ('_nanoseconds', '_clock_type')

    def __init__(
        self, *, seconds: float = 0, nanoseconds: int = 0, clock_type=ClockType.SYSTEM_TIME
    ):
        ns = _to_ns(seconds, nanoseconds)
        if ns < 0:
            raise InputError('nanoseconds', ns, 'Time must be >= 0')
        self._nanoseconds = ns
        self._clock_type = ClockType(clock_type)

    @classmethod
    def _trusted(cls, ns: int, clock_type: ClockType) -> Time:
        """A Time from values known to be valid (a clock's reading): no checks, per message."""
        time = object.__new__(cls)
        time._nanoseconds, time._clock_type = ns, clock_type
        return time

    @property
    def nanoseconds(self) -> int:
        """Time since the clock's epoch [ns]."""
        return self._nanoseconds

    @property
    def clock_type(self) -> ClockType:
        """The clock this time belongs to."""
        return self._clock_type

    def seconds_nanoseconds(self) -> tuple[int, int]:
        """``(sec, nanosec)`` with nanosec in [0, 1e9)."""
        return divmod(self._nanoseconds, _NS)

    def to_msg(self):
        """``builtin_interfaces/msg/Time``."""
        from collidability_ros.runtime.dds.interfaces import get_message

        sec, nanosec = divmod(self._nanoseconds, _NS)
        return get_message('builtin_interfaces/msg/Time')(sec=sec, nanosec=nanosec)

    @classmethod
    def from_msg(cls, msg, clock_type=ClockType.ROS_TIME) -> Time:
        """From a ``builtin_interfaces/msg/Time``."""
        return cls(seconds=msg.sec, nanoseconds=msg.nanosec, clock_type=clock_type)

    def _check(self, other):
        if other._clock_type != self._clock_type:
            raise TypeError("Can't compare times with different clock types")

    def __add__(self, other):
        if isinstance(other, Duration):
            return Time(
                nanoseconds=self._nanoseconds + other.nanoseconds, clock_type=self._clock_type
            )
        return NotImplemented

    __radd__ = __add__

    def __sub__(self, other):
        if isinstance(other, Time):
            self._check(other)
            return Duration(nanoseconds=self._nanoseconds - other._nanoseconds)
        if isinstance(other, Duration):
            return Time(
                nanoseconds=self._nanoseconds - other.nanoseconds, clock_type=self._clock_type
            )
        return NotImplemented

    def __eq__(self, other):
        if not isinstance(other, Time):
            return NotImplemented
        self._check(other)
        return self._nanoseconds == other._nanoseconds

    def __lt__(self, other):
        if not isinstance(other, Time):
            return NotImplemented
        self._check(other)
        return self._nanoseconds < other._nanoseconds

    def __hash__(self):
        return hash((self._nanoseconds, self._clock_type))

    def __repr__(self):
        return f'Time(nanoseconds={self._nanoseconds}, clock_type={self._clock_type.name})'


class Clock:
    """A clock of a given type, as ``rclpy.clock.Clock``."""

    def __init__(self, *, clock_type=ClockType.SYSTEM_TIME):
        self._clock_type = ClockType(clock_type)

    @property
    def clock_type(self) -> ClockType:
        """The clock kind."""
        return self._clock_type

    def now_ns(self) -> int:
        """Current time [ns] (fast path, no Time object)."""
        if self._clock_type == ClockType.STEADY_TIME:
            return _time.monotonic_ns()
        return _time.time_ns()

    def now(self) -> Time:
        """Current time of this clock."""
        return Time._trusted(self.now_ns(), self._clock_type)


class ROSClock(Clock):
    """ROS time: wall clock, or the simulated time of ``/clock`` when active."""

    def __init__(self):
        super().__init__(clock_type=ClockType.ROS_TIME)
        self._active = False
        self._override_ns = 0

    @property
    def ros_time_is_active(self) -> bool:
        """True while the clock follows ``/clock`` (``use_sim_time``)."""
        return self._active

    def _set_ros_time_is_active(self, enabled: bool) -> None:
        self._active = bool(enabled)

    def set_ros_time_override(self, time: Time) -> None:
        """Set the simulated time (used by the ``/clock`` subscription)."""
        self._override_ns = time.nanoseconds

    def now_ns(self) -> int:
        """Current ROS time [ns]."""
        return self._override_ns if self._active else _time.time_ns()
