"""Fixtures of the recording tests (helpers live in recording_helpers.py)."""

from __future__ import annotations

import pytest


@pytest.fixture
def mcap_path(tmp_path):
    """Path of a not yet existing ``.mcap`` file in the test's temporary directory."""
    return tmp_path / 'run.mcap'
