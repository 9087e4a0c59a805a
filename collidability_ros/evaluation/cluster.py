"""A dask.distributed cluster of real ``dask scheduler`` and ``dask worker`` processes.

What a sweep on several machines runs, reduced to one machine: a scheduler process and
worker processes started from the command line (one thread each, a nanny each, the sweep's
worker settings through the environment), the sweep given ``--scheduler tcp://HOST:PORT``.
On a real cluster, the same by hand::

    dask scheduler --host 10.0.0.5 --port 8786 --no-dashboard
    # on every worker machine (same repository and environment), with the settings of
    # runner.WORKER_DASK_CONFIG (see worker_environment):
    DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL=1s \
    DASK_DISTRIBUTED__ADMIN__SYSTEM_MONITOR__INTERVAL=10s \
    DASK_DISTRIBUTED__WORKER__MEMORY__MONITOR_INTERVAL=1s \
        dask worker tcp://10.0.0.5:8786 --nthreads 1 --nworkers $(nproc) --no-dashboard
    collidability_sweep config/sweeps/panda.yaml --out results/sweeps/panda --scenes 1000 \
        --scheduler tcp://10.0.0.5:8786

:func:`process_cluster` starts that on one host (the tests and ``bench/bench_sweep.py`` use it
on loopback with free ports) and always ends the processes it started.
"""

from __future__ import annotations

from collections.abc import Iterator
import contextlib
from dataclasses import dataclass, field
import os
from pathlib import Path
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from typing import Any

from ..core.exceptions import ConfigError
from .runner import WORKER_DASK_CONFIG

__all__ = ['worker_environment', 'dask_command', 'ProcessCluster', 'process_cluster']

_ADDRESS = re.compile(r'Scheduler at:\s+(tcp://\S+)')


def worker_environment(config: dict[str, Any] | None = None) -> dict[str, str]:
    """The ``DASK_*`` environment variables that set ``config`` in a ``dask worker`` process.

    Default: :data:`~.runner.WORKER_DASK_CONFIG`, what :func:`~.runner.local_cluster` gives its
    workers.
    """
    config = WORKER_DASK_CONFIG if config is None else config
    env = {}
    for key, value in config.items():
        parts = [part.upper().replace('-', '_') for part in key.split('.')]
        env['DASK_' + '__'.join(parts)] = str(value)
    return env


def dask_command(python: str | None = None) -> list[str]:
    """The ``dask`` command of the environment of ``python`` (default: this one)."""
    python = sys.executable if python is None else python
    script = Path(python).parent / 'dask'
    return [str(script)] if script.is_file() else [python, '-m', 'dask']


class _Output:
    """Drains a process's output on a thread (a full pipe would block it), keeps the tail."""

    def __init__(self, stream) -> None:
        self.lines: queue.Queue[str] = queue.Queue()
        self.tail: list[str] = []
        self._thread = threading.Thread(target=self._drain, args=(stream,), daemon=True)
        self._thread.start()

    def _drain(self, stream) -> None:
        for line in stream:
            self.lines.put(line)
            self.tail = [*self.tail[-19:], line]
        stream.close()


@dataclass
class ProcessCluster:
    """A running scheduler and its worker processes.

    Attributes:
        address: ``tcp://HOST:PORT`` of the scheduler.
        processes: The ``subprocess.Popen`` of the scheduler, then of each worker (each the
            leader of its own process group, its nanny's worker process included).
    """

    address: str
    processes: list[subprocess.Popen] = field(default_factory=list)


def _start(command: list[str], env: dict[str, str]) -> tuple[subprocess.Popen, _Output]:
    process = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        start_new_session=True,
    )
    return process, _Output(process.stdout)


def _end(process: subprocess.Popen, timeout_s: float = 15.0) -> None:
    """SIGTERM to the process's group, SIGKILL if it is still there after ``timeout_s``."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        if process.poll() is not None:
            break
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(timeout_s)
    # The nanny's worker process is in the same group: end what is left of it.
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(process.pid, signal.SIGKILL)


@contextlib.contextmanager
def process_cluster(
    workers: int = 2,
    host: str = '127.0.0.1',
    timeout_s: float = 120.0,
    python: str | None = None,
    pythonpath: str | Path | None = None,
) -> Iterator[ProcessCluster]:
    """Start ``dask scheduler`` and ``workers`` ``dask worker`` processes on ``host``.

    The scheduler listens on a free port (``--port 0``); each worker has one thread, a nanny
    and :func:`worker_environment`. Yields once every worker has joined the scheduler (waited
    for, at most ``timeout_s``); every process is ended on exit, whatever happened.
    ``python``: the environment's interpreter (its ``dask``); ``pythonpath``: a directory put
    first on the processes' ``PYTHONPATH`` (e.g. for functions ``client.run`` sends by name).

    Raises:
        ConfigError: dask.distributed is not installed, or the cluster did not come up within
            ``timeout_s`` (with the tail of the processes' output).
    """
    try:
        from distributed import Client
    except ImportError as err:
        raise ConfigError(
            'process_cluster',
            workers,
            "dask.distributed installed (pip install 'dask[distributed]')",
        ) from err
    if not isinstance(workers, int) or workers < 1:
        raise ConfigError('workers', workers, 'a whole number >= 1')
    dask = dask_command(python)
    env = {**os.environ, **worker_environment()}
    if pythonpath is not None:
        env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(pythonpath), env.get('PYTHONPATH')]))
    started: list[tuple[subprocess.Popen, _Output]] = []
    deadline = time.monotonic() + timeout_s
    try:
        scheduler = _start(
            [*dask, 'scheduler', '--host', host, '--port', '0', '--no-dashboard'], env
        )
        started.append(scheduler)
        address = None
        # Its log line 'Scheduler at: tcp://...' (waited for on the drained output).
        while address is None and time.monotonic() < deadline:
            try:
                line = scheduler[1].lines.get(timeout=1.0)
            except queue.Empty:
                if scheduler[0].poll() is not None:
                    break
                continue
            match = _ADDRESS.search(line)
            address = match.group(1) if match else None
        if address is None:
            raise ConfigError(
                'dask scheduler', ''.join(scheduler[1].tail)[-2000:], 'a scheduler address'
            )
        for i in range(workers):
            command = [
                *dask,
                'worker',
                address,
                '--host',
                host,
                '--nthreads',
                '1',
                '--nworkers',
                '1',
                '--no-dashboard',
                '--name',
                f'sweep-worker-{i}',
            ]
            started.append(_start(command, env))
        with Client(address, timeout=max(deadline - time.monotonic(), 1.0)) as client:
            try:
                client.wait_for_workers(workers, timeout=max(deadline - time.monotonic(), 1.0))
            except TimeoutError as err:
                tails = '\n'.join(''.join(out.tail) for _, out in started[1:])
                raise ConfigError('dask worker', tails[-2000:], f'{workers} workers') from err
        yield ProcessCluster(address, [p for p, _ in started])
    finally:
        for process, _ in reversed(started):
            _end(process)
