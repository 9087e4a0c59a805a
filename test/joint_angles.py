"""One angle per joint from a run's positions (shared by the judge and the recording tests)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ['angles_of']


def angles_of(q_run: np.ndarray, continuous: Sequence[bool]) -> np.ndarray:
    """The run's positions (T, nq) as one angle per joint (T, n), n = ``len(continuous)``.

    As they are when there is one column per joint; otherwise each continuous joint's
    Pinocchio (cos, sin) pair becomes its angle (atan2).
    """
    q_run = np.atleast_2d(np.asarray(q_run, float))
    if q_run.shape[1] == len(continuous):
        return q_run
    columns, k = [], 0
    for is_continuous in continuous:
        if is_continuous:
            columns.append(np.arctan2(q_run[:, k + 1], q_run[:, k]))
            k += 2
        else:
            columns.append(q_run[:, k])
            k += 1
    return np.column_stack(columns)
