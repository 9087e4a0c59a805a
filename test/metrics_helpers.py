"""Comparing a report's metrics.json with the simulator's metrics (shared by several tests)."""

from __future__ import annotations

import math

import pytest

#: Metrics measured in wall time: they differ between any two runs.
WALL_TIME_METRICS = {'controller_step_us_median'}


def assert_same_metrics(written: dict, expected: dict, rtol: float = 1e-9) -> None:
    """``written`` (a report's metrics.json) equals ``expected`` (``compute_metrics().as_dict()``).

    Same keys; booleans equal, NaN where NaN, numbers to ``rtol`` relative (the report rebuilds
    the run from a recording); wall-time metrics are left out.
    """
    assert written.keys() == expected.keys()
    for key in expected.keys() - WALL_TIME_METRICS:
        if isinstance(expected[key], bool):
            assert written[key] == expected[key], key
        elif math.isnan(expected[key]):
            assert math.isnan(written[key]), key
        else:
            assert written[key] == pytest.approx(expected[key], rel=rtol, abs=1e-12), key
