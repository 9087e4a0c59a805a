"""One writer per sweep directory: a lock on ``DIR/.lock`` while runs or contacts are added.

Two ``collidability_sweep`` calls on the same ``--out`` would both append the same runs to
``results.csv`` (or ``contacts.csv``): each resumes from what the files held at its start. The
lock (``fcntl.flock``, which the kernel releases when the process ends, even when it is killed)
makes the second call stop at once with a one-line error. The lock is re-entrant within a
process (the CLI holds it over a run and its report, :func:`.runner.run_sweep` takes it again).
Where ``fcntl`` is missing (not POSIX) no lock is taken.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
import os
from pathlib import Path

from ..core.exceptions import ConfigError

__all__ = ['LOCK_FILE', 'writing']

LOCK_FILE = '.lock'
_HELD: set[Path] = set()  # the directories this process holds


@contextmanager
def writing(out: Path, flag: str = '--out') -> Iterator[None]:
    """Hold ``out``'s lock for the block (``out`` must exist); it holds this process's id.

    Raises:
        ConfigError: another process holds it (named ``flag``, the option that gave ``out``,
            with that process's id).
    """
    directory = Path(out).resolve()
    try:
        import fcntl  # noqa: PLC0415 (POSIX only)
    except ImportError:
        fcntl = None
    if fcntl is None or directory in _HELD:
        yield
        return
    with (directory / LOCK_FILE).open('a+') as stream:
        try:
            fcntl.flock(stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            stream.seek(0)
            holder = stream.read().strip() or '?'
            raise ConfigError(
                flag,
                str(out),
                f'a directory no other collidability_sweep is writing (process {holder} is); '
                f'wait for it to end or use another {flag}',
            ) from None
        stream.seek(0)
        stream.truncate()
        stream.write(f'{os.getpid()}\n')
        stream.flush()
        _HELD.add(directory)
        try:
            yield
        finally:
            _HELD.discard(directory)
            fcntl.flock(stream.fileno(), fcntl.LOCK_UN)
