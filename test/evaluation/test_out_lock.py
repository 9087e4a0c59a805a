"""One writer per sweep directory (evaluation/out_lock.py), across real processes.

The holder prints its line only once it holds the lock and then waits on its stdin, so no sleep
orders the two processes.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.evaluation.out_lock import LOCK_FILE, writing

HOLD = """
import sys
from collidability_ros.evaluation.out_lock import writing
with writing(sys.argv[1]):
    print('held', flush=True)
    sys.stdin.read()
"""


def _holder(directory):
    holder = subprocess.Popen(
        [sys.executable, '-c', HOLD, str(directory)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout.readline().strip() == 'held'
    return holder


def test_a_second_writer_is_refused_with_the_holders_process_id(tmp_path):
    holder = _holder(tmp_path)
    try:
        with pytest.raises(ConfigError, match=rf"'--out'.*process {holder.pid} is"):
            with writing(tmp_path):
                pass
    finally:
        holder.communicate('')
    assert holder.returncode == 0


def test_the_lock_is_free_once_its_holder_ends_even_killed(tmp_path):
    holder = _holder(tmp_path)
    holder.kill()
    holder.communicate()
    with writing(tmp_path):
        assert (tmp_path / LOCK_FILE).read_text().strip() == str(os.getpid())


def test_another_directory_is_not_held(tmp_path):
    (tmp_path / 'a').mkdir()
    (tmp_path / 'b').mkdir()
    holder = _holder(tmp_path / 'a')
    try:
        with writing(tmp_path / 'b'):
            pass
    finally:
        holder.communicate('')
