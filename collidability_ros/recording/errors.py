"""Errors of the MCAP recording layer.

Every problem with a recording file (not MCAP, unsupported encoding, unknown type, corrupt data)
is reported as :class:`RecordingError`, whose message names the file and the problem, never as a
raw exception of the ``mcap`` or ``rosbags`` libraries.
"""

from __future__ import annotations

from os import PathLike

from collidability_ros.core.exceptions import CollidabilityError

__all__ = ['RecordingError', 'RecoveryWarning']


class RecordingError(CollidabilityError):
    """A recording cannot be written or read.

    Attributes:
        path: The recording file concerned, or None when the problem is not tied to a file
            (e.g. an unknown ROS type name).
        problem: Human-readable description of what is wrong.
    """

    def __init__(self, problem: str, path: str | PathLike[str] | None = None):
        self.path = None if path is None else str(path)
        self.problem = problem
        super().__init__(f'{self.path}: {problem}' if self.path is not None else problem)


class RecoveryWarning(UserWarning):
    """A recording was not closed properly (recorder killed); only part of it could be read."""
