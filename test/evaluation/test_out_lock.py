"""One writer per sweep directory (evaluation/out_lock.py), across real processes.

The other process (``sweep_helpers.directory_held``, or a one-shot try) reports whether it
holds the lock on its stdout, so no sleep orders the processes.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from sweep_helpers import directory_held

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.evaluation.out_lock import LOCK_FILE, writing

TRY = """
import sys
from collidability_ros.core.exceptions import ConfigError
from collidability_ros.evaluation.out_lock import writing
try:
    with writing(sys.argv[1]):
        print('held')
except ConfigError:
    print('refused')
"""


def _try(directory) -> str:
    """'held' or 'refused': another process's attempt at ``directory``'s lock."""
    return subprocess.run(
        [sys.executable, '-c', TRY, str(directory)], capture_output=True, text=True, check=True
    ).stdout.strip()


def test_a_second_writer_is_refused_with_the_holders_process_id(tmp_path):
    with directory_held(tmp_path) as holder:
        with pytest.raises(ConfigError, match=rf"'--out'.*process {holder.pid} is"):
            with writing(tmp_path):
                pass


def test_the_lock_is_free_once_its_holder_ends_even_killed(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, '-c', TRY.replace("print('held')", "print('held', flush=True); input()"),
         str(tmp_path)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert holder.stdout.readline().strip() == 'held'
    assert _try(tmp_path) == 'refused'
    holder.kill()
    holder.communicate()
    with writing(tmp_path):
        assert (tmp_path / LOCK_FILE).read_text().strip() == str(os.getpid())


def test_another_directory_is_not_held(tmp_path):
    (tmp_path / 'a').mkdir()
    (tmp_path / 'b').mkdir()
    with directory_held(tmp_path / 'a'):
        assert _try(tmp_path / 'b') == 'held'
        assert _try(tmp_path / 'a') == 'refused'


def test_a_process_that_holds_a_directory_may_take_it_again(tmp_path):
    """Re-entrant in one process (the CLI over run_sweep); held until the outer block ends."""
    with writing(tmp_path):
        with writing(tmp_path):
            pass
        assert _try(tmp_path) == 'refused'
    assert _try(tmp_path) == 'held'
