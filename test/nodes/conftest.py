"""Fixtures of the node tests (helpers live in node_helpers.py)."""

from __future__ import annotations

from node_helpers import Proc, new_domain
import pytest


@pytest.fixture
def procs():
    """``start(args, domain) -> Proc``; every process started is killed at teardown."""
    started: list[Proc] = []

    def start(args: list[str], domain: int) -> Proc:
        proc = Proc(args, domain)
        started.append(proc)
        return proc

    yield start
    for proc in started:
        proc.stop()


@pytest.fixture
def domain():
    """A ROS_DOMAIN_ID of the test's own."""
    return new_domain()
