"""Wire-level helpers of the recording layer: stamps from raw CDR, ``/clock``, telemetry.

The messages of the system's topics are built and parsed by
:mod:`collidability_ros.messages.conversions` (one definition for the nodes, the simulator's
recording and the report); this module adds what only recording and replay need.
"""

from __future__ import annotations

import struct

import numpy as np

from collidability_ros.messages import telemetry

__all__ = ['header_stamp_ns', 'clock_msg', 'telemetry_from_msg']

# Types whose CDR payload starts with a std_msgs/Header (stamp first), or with a Time.
_STAMP_FIRST = frozenset(
    {
        'sensor_msgs/msg/JointState',
        'geometry_msgs/msg/PointStamped',
        'geometry_msgs/msg/WrenchStamped',
        'diagnostic_msgs/msg/DiagnosticArray',
        'visualization_msgs/msg/Marker',
        'rosgraph_msgs/msg/Clock',
        'std_msgs/msg/Header',
    }
)


def header_stamp_ns(type_name: str, cdr: bytes) -> int | None:
    """Header stamp [ns] read from the CDR bytes without decoding, None if the type has none.

    A MarkerArray gives its first marker's stamp (None when empty).
    """
    offset = 4
    if type_name == 'visualization_msgs/msg/MarkerArray':
        if len(cdr) < 16:
            return None
        offset = 8
    elif type_name not in _STAMP_FIRST or len(cdr) < 12:
        return None
    fmt = '<iI' if cdr[1] & 1 else '>iI'
    sec, nanosec = struct.unpack_from(fmt, cdr, offset)
    return sec * 1_000_000_000 + nanosec


def clock_msg(t_ns: int):
    """rosgraph_msgs/Clock at ``t_ns`` [ns] (a message class of the active runtime)."""
    from collidability_ros.messages.conversions import time_msg  # needs a runtime, as Clock does
    from collidability_ros.runtime.msgs import Clock

    return Clock(clock=time_msg(int(t_ns)))


def telemetry_from_msg(msg) -> telemetry.Telemetry:
    """Decode a ``~/telemetry`` Float64MultiArray (any object with the ROS field names).

    Raises:
        InputError: The layout is not that of :mod:`collidability_ros.telemetry`.
    """
    dims = [(d.label, int(d.size), int(d.stride)) for d in msg.layout.dim]
    # A fresh writable copy: the telemetry arrays are views of it, never of the message's buffer.
    return telemetry.unpack(dims, np.array(msg.data, dtype=float))
