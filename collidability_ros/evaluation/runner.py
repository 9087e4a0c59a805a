"""Runs of a sweep: one (scene, law, measure, gain factor) per run, resumable, any executor.

Each run builds a :class:`~collidability_ros.core.config.scenario.Scenario` from the law's base
file and the scene (start configuration, path, spheres, duration) and simulates it in process
(:func:`collidability_ros.core.simulation.simulator.simulate`, no recording, no figures). Its row
holds the scene's descriptors, the run's metrics
(:func:`~collidability_ros.core.simulation.metrics. compute_metrics`, whatever fields it has), the
wall and CPU time of the simulation (``wall_s``, ``cpu_s``: the CPU time of the worker process,
which a loaded machine does not inflate) and
the effort split of the law:

- dynamic: ``tau_R_norm_integral = int |tau_R| dt`` (task torque, posture-dependent) and
  ``tau_N_applied_norm_integral = int |Sat tau_N| dt`` (avoidance and manipulability) [N m s];
- kinematic: ``qdot_R_norm_integral`` and ``qdot_N_applied_norm_integral``, the same split of
  the commanded joint speed [rad];
- both: ``max_command_jump``, the largest change of the command between two consecutive ticks
  after the second (|.| over the joints; [N m] or [rad/s]), which shows the one-tick bursts of
  a gradient jump (the step into the second tick is the backward difference's start-up).

The extra over 'none' needs the pair of runs and is computed by :mod:`.analysis`.

A ``_safe`` label runs the same with the safety filter on (:func:`build_scenario`); the
``neo`` label runs NEO instead of the controller on the same plant and scene
(:func:`.neo.simulate_neo`, its own counts in :data:`PEER_COLUMNS`), and is skipped with one
line where roboticstoolbox does not import (:func:`run_sweep`'s ``log``).

Rows are appended to ``results.csv`` as each run ends (and flushed), so an interrupted sweep
loses at most the runs in flight; a second call with the same directory skips the runs already
there. Results do not depend on the executor or the number of workers: every run is a function
of (sweep file, seed, scene, law, measure, factor) alone.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
import concurrent.futures as cf
import contextlib
import csv
import dataclasses
import functools
import json
import math
import multiprocessing
from pathlib import Path
import subprocess
import sys
import time
from typing import Any, TextIO

import numpy as np

from ..core.config.scenario import Scenario
from ..core.exceptions import CollidabilityError, ConfigError
from ..core.laws.safety import SafetyConfig
from ..core.simulation.metrics import RunMetrics, compute_metrics
from ..core.simulation.simulator import simulate
from .out_lock import writing
from .scenes import MEASURE_VARIANTS, Scene, SweepSpec, load_sweep, sample_scene

__all__ = [
    'RESULTS_FILE',
    'MANIFEST_FILE',
    'KEY_COLUMNS',
    'TIMING_COLUMNS',
    'PEER_COLUMNS',
    'RunKey',
    'repository_root',
    'repo_relative',
    'source_version',
    'planned_runs',
    'build_scenario',
    'run_one',
    'record_commit',
    'results_as_completed',
    'read_rows',
    'Progress',
    'WORKER_DASK_CONFIG',
    'local_cluster',
    'run_sweep',
]

RESULTS_FILE = 'results.csv'
MANIFEST_FILE = 'sweep.json'
KEY_COLUMNS = ('scene', 'law', 'measure', 'alpha_factor')
# Columns that measure the machine, not the run (left out when comparing executors).
TIMING_COLUMNS = ('wall_s', 'cpu_s', 'controller_step_us_median')


@dataclasses.dataclass(frozen=True)
class RunKey:
    """One run of a sweep."""

    scene: int
    law: str
    measure: str
    alpha_factor: float

    def as_strings(self) -> tuple[str, str, str, str]:
        """The key as it reads in ``results.csv``."""
        return (str(self.scene), self.law, self.measure, repr(self.alpha_factor))


def planned_runs(spec: SweepSpec, scenes: int) -> list[RunKey]:
    """Every run of ``scenes`` scenes, scene-major.

    Labels that do not depend on the gain (``none``, ``none_safe``, a peer) run once, at
    factor 1; a peer runs only with the laws it has (``neo``: kinematic).
    """
    keys = []
    for k in range(scenes):
        for law in spec.laws:
            for measure in spec.measures:
                variant = MEASURE_VARIANTS[measure]
                if law not in variant.laws:
                    continue
                factors = (1.0,) if variant.alpha_free else spec.alpha_factors
                keys.extend(RunKey(k, law, measure, f) for f in factors)
    return keys


def build_scenario(spec: SweepSpec, scene: Scene, key: RunKey) -> Scenario:
    """The law's base scenario with the scene's start, path and spheres and the run's measure.

    Only the typed settings change; ``Scenario.values`` keeps the base file's raw values.
    The safety filter is on for a ``_safe`` label (the base file's ``SafetyConfig``, else the
    defaults) and off otherwise, whatever the base file says. A peer's scenario is the
    ``none`` one (plant, bounds, rates and spheres; the peer replaces the controller).
    """
    base = spec.base_scenario(key.law)
    variant = MEASURE_VARIANTS[key.measure]
    measure, transition = variant.measure, variant.transition
    cfg = base.controller.controller
    safety = None
    if variant.safe:
        safety = cfg.safety if cfg.safety is not None else SafetyConfig()
    # The label decides the transition whatever the base file says ('collidability' is the
    # paper's measure); the band is the sweep's.
    collidability = dataclasses.replace(
        cfg.collidability, transition=transition, transition_band_rad=spec.transition_band_rad
    )
    controller = dataclasses.replace(
        cfg,
        measure=measure,
        alpha_measure=cfg.alpha_measure * key.alpha_factor,
        trajectory=scene.trajectory(key.law),
        collidability=collidability,
        safety=safety,
    )
    plant = dataclasses.replace(
        base.plant,
        q0=np.array(scene.q0),
        v0=np.zeros(base.plant.robot.nv),
        duration_s=scene.duration_s,
    )
    return dataclasses.replace(
        base,
        name=f'{spec.name}_{scene.index:05d}',
        tracker=dataclasses.replace(base.tracker, scripted=scene.obstacles),
        controller=dataclasses.replace(base.controller, controller=controller),
        plant=plant,
    )


def _norm(x: np.ndarray) -> float:
    """``float(np.linalg.norm(x))`` of a float vector, as numpy computes it, without its checks."""
    x = x.ravel(order='K')
    return math.sqrt(x.dot(x))


class _EffortSplit:
    """Accumulates the law's split of the command over the ticks (``on_tick`` of simulate)."""

    def __init__(self) -> None:
        self.task = 0.0
        self.null = 0.0
        self.max_jump = 0.0
        self._ticks = 0
        self._previous: np.ndarray | None = None

    def from_series(self, command: np.ndarray, qdot_N: np.ndarray) -> None:
        """The same sums from a velocity run's series (a peer: task part = command - qdot_N)."""
        self.task = float(np.sum(np.linalg.norm(command - qdot_N, axis=1)))
        self.null = float(np.sum(np.linalg.norm(qdot_N, axis=1)))
        if len(command) > 2:
            self.max_jump = float(np.max(np.linalg.norm(command[2:] - command[1:-1], axis=1)))

    def __call__(self, out, state, obstacles, step_us) -> None:
        law = out.law
        if hasattr(law, 'tau_R'):
            task, null = law.tau_R, law.tau_N_applied
        else:
            task, null = law.qdot_R, law.qdot_N_applied
        self.task += _norm(task)
        self.null += _norm(null)
        # From the third tick: gdot is 0 at the first (no previous g), so the step from the
        # first tick to the second is the start-up of the backward difference, not a burst.
        if self._ticks >= 2:
            self.max_jump = max(self.max_jump, _norm(out.command - self._previous))
        self._ticks += 1
        self._previous = out.command.copy()


@functools.lru_cache(maxsize=16)
def _scene(spec: SweepSpec, seed: int, index: int) -> Scene:
    """Scene ``index``, sampled once per process for its runs (they arrive scene by scene)."""
    return sample_scene(spec, seed, index)


def run_one(spec: SweepSpec, seed: int, key: RunKey) -> dict[str, Any]:
    """Simulate one run and return its row (``status`` 'error' with the message on failure)."""
    row: dict[str, Any] = dict(zip(KEY_COLUMNS, key.as_strings(), strict=True))
    peer = MEASURE_VARIANTS[key.measure].peer
    try:
        scene = _scene(spec, seed, key.scene)
        row.update(scene.describe())
        scenario = build_scenario(spec, scene, key)
        split = _EffortSplit()
        started, started_cpu = time.perf_counter(), time.process_time()
        # The row keeps the minima of the clearances alone: resolve only what they need.
        if peer == 'neo':
            from .neo import simulate_neo

            result, peer_stats = simulate_neo(scenario, minimum_only=True)
            split.from_series(result.command, result.qdot_N)
            row.update(peer_stats)
        else:
            result = simulate(scenario, on_tick=split, minimum_only=True)
        row['wall_s'] = time.perf_counter() - started
        row['cpu_s'] = time.process_time() - started_cpu
    except (CollidabilityError, ImportError) as err:
        row.update(status='error', error=str(err).replace('\n', ' '))
        return row
    dt = result.info.control_period_s
    prefix = 'tau' if key.law == 'dynamic' else 'qdot'
    row.update(status='ok', error='', ticks=result.ticks)
    metrics = compute_metrics(result).as_dict()
    row.update(metrics)
    # Per-obstacle metrics (``<metric>.<sphere>``) also as their minimum over the spheres.
    per_obstacle: dict[str, list[float]] = {}
    for name, value in metrics.items():
        if '.' in name:
            per_obstacle.setdefault(name.split('.', 1)[0], []).append(value)
    for name, values in per_obstacle.items():
        finite = [v for v in values if math.isfinite(v)]
        row[name] = min(finite) if finite else math.nan
    row[f'{prefix}_R_norm_integral'] = split.task * dt
    row[f'{prefix}_N_applied_norm_integral'] = split.null * dt
    row['max_command_jump'] = split.max_jump
    return row


def _run_task(args: tuple[SweepSpec, int, RunKey]) -> dict[str, Any]:
    return run_one(*args)


# --- the results file ---------------------------------------------------------------------------

_SCENE_COLUMNS = (
    'n_obstacles',
    'path_length_m',
    'path_duration_s',
    'min_miss_distance_m',
    'redraws',
    'redraws_collision',
    'redraws_singular',
    'redraws_limit',
)
# NEO's own counts (:func:`.neo.simulate_neo`), in sweeps with the ``neo`` measure.
PEER_COLUMNS = ('neo_qp_failed_ticks', 'neo_active_ticks', 'neo_slack_norm_max')
_SPLIT_COLUMNS = (
    'qdot_R_norm_integral',
    'qdot_N_applied_norm_integral',
    'tau_R_norm_integral',
    'tau_N_applied_norm_integral',
    'max_command_jump',
)


def _columns(spec: SweepSpec) -> list[str]:
    metric_fields = []
    for f in dataclasses.fields(RunMetrics):
        metric_fields.append(f.name)
        if str(f.type).startswith('tuple'):
            # Per-obstacle metric: the minimum over the spheres, then one column a sphere.
            spheres = range(int(spec.obstacle_count.high))
            metric_fields.extend(f'{f.name}.sphere{j}' for j in spheres)
    peers = [c for m in spec.measures if MEASURE_VARIANTS[m].peer for c in PEER_COLUMNS]
    return [
        *KEY_COLUMNS,
        'status',
        'error',
        *_SCENE_COLUMNS,
        'ticks',
        'wall_s',
        'cpu_s',
        *metric_fields,
        *_SPLIT_COLUMNS,
        *dict.fromkeys(peers),
    ]


def _format(value: Any) -> str:
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, float | np.floating):
        return repr(float(value))
    return str(value)


def read_rows(path: Path) -> list[dict[str, str]]:
    """The complete rows of a results file (a line cut short by an interruption is dropped)."""
    if not path.is_file():
        return []
    text = path.read_text()
    if text and not text.endswith('\n'):
        text = text[: text.rfind('\n') + 1]
    lines = text.splitlines(keepends=True)
    return list(csv.DictReader(lines))


def _open_results(
    path: Path, spec: SweepSpec
) -> tuple[TextIO, csv.DictWriter, set[tuple[str, ...]]]:
    """The results file opened for appending, its writer and the keys already done."""
    rows = read_rows(path)
    if path.is_file():
        # Drop a torn last line (interrupted write) before appending.
        text = path.read_text()
        if text and not text.endswith('\n'):
            path.write_text(text[: text.rfind('\n') + 1])
    if rows or (path.is_file() and path.stat().st_size > 0):
        with path.open() as f:
            columns = next(csv.reader(f))
        stream = path.open('a', newline='')
        writer = csv.DictWriter(stream, columns, extrasaction='ignore', restval='')
    else:
        stream = path.open('w', newline='')
        writer = csv.DictWriter(stream, _columns(spec), extrasaction='ignore', restval='')
        writer.writeheader()
        stream.flush()
    done = {tuple(r[c] for c in KEY_COLUMNS) for r in rows}
    return stream, writer, done


def repository_root() -> Path:
    """The checkout this package runs from (the directory above the package)."""
    return Path(__file__).resolve().parents[2]


def repo_relative(path: str | Path) -> str:
    """``path`` relative to the repository (POSIX), else ``<outside>/<its name>``.

    What the sweep records of a path: never an absolute path of the machine it ran on.
    """
    resolved = Path(path).resolve()
    try:
        return resolved.relative_to(repository_root()).as_posix()
    except ValueError:
        return f'<outside>/{resolved.name}'


def source_version() -> dict[str, Any]:
    """The repository's version: ``commit`` (HEAD) and ``modified``.

    ``modified``: the package or ``config/`` differ from that commit. Both None outside a git
    checkout.
    """
    root = str(repository_root())
    try:
        commit = subprocess.run(
            ['git', '-C', root, 'rev-parse', 'HEAD'],
            capture_output=True,
            text=True,
            timeout=30,
            check=True,
        ).stdout.strip()
        status = subprocess.run(
            ['git', '-C', root, 'status', '--porcelain', '--untracked-files=no', '--'],
            capture_output=True,
            text=True,
            timeout=30,
            check=True,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return {'commit': None, 'modified': None}
    changed = [line[3:] for line in status.splitlines()]
    modified = any(c.startswith(('collidability_ros/', 'config/')) for c in changed)
    return {'commit': commit, 'modified': modified}


def _check_manifest(out: Path, spec: SweepSpec, seed: int) -> None:
    """Write the sweep's identity, or check that a resumed sweep is the same sweep.

    ``sweep.json``: the sweep file's (merged) content, its repository-relative path, the
    seed, the base files, and ``commits``: every repository version that added runs (with
    ``modified``: the package or config/ differed from that commit; :func:`record_commit`
    adds them).
    """
    manifest = {
        'sweep': spec.raw,
        'sweep_file': repo_relative(spec.path),
        'seed': seed,
        'base_files': {law: repo_relative(spec.base_for(law)) for law in spec.laws},
        'commits': [],
    }
    path = out / MANIFEST_FILE
    if path.is_file():
        previous = json.loads(path.read_text())
        for name in ('sweep', 'seed'):
            if previous.get(name) != manifest[name]:
                raise ConfigError(
                    f'--out {out}',
                    name,
                    f'a directory of the same sweep (its {name} differs from {MANIFEST_FILE}); '
                    'use a new --out',
                )
        # A sweep run one law at a time (--law) records each law's base file as it comes.
        recorded = previous.setdefault('base_files', {})
        changed = not manifest['base_files'].items() <= recorded.items()
        recorded.update(manifest['base_files'])
        if changed:
            path.write_text(json.dumps(previous, indent=2, default=str) + '\n')
        return
    path.write_text(json.dumps(manifest, indent=2, default=str) + '\n')


def record_commit(out: Path, field: str = 'commits') -> None:
    """Add this repository version to ``field`` of ``out``'s ``sweep.json`` (if not there).

    Called by a call that adds rows: ``commits`` for runs, ``contacts_commits`` for located
    contacts (:func:`.contacts.sweep_contacts`). Nothing happens without a ``sweep.json``.
    """
    path = Path(out) / MANIFEST_FILE
    if not path.is_file():
        return
    manifest = json.loads(path.read_text())
    versions = manifest.setdefault(field, [])
    version = source_version()
    if version not in versions:
        versions.append(version)
        path.write_text(json.dumps(manifest, indent=2, default=str) + '\n')


def _peer_runs(spec: SweepSpec, todo: list[RunKey], log: Callable[[str], None]) -> list[RunKey]:
    """``todo`` less the runs of a peer that cannot run here (one line each in ``log``).

    Raises:
        ConfigError: A peer on an arm it does not model (``neo``: the Panda only).
    """
    peers = sorted({MEASURE_VARIANTS[k.measure].peer for k in todo} - {None})
    for peer in peers:
        from . import neo

        neo.check_panda(spec.base_scenario('kinematic').controller.robot)
        reason = neo.unavailable_reason()
        if reason is None:
            continue
        skipped = [k for k in todo if MEASURE_VARIANTS[k.measure].peer == peer]
        todo = [k for k in todo if MEASURE_VARIANTS[k.measure].peer != peer]
        log(
            f"collidability_sweep: skipping the {len(skipped)} '{peer}' runs: {reason}; run "
            'with .venv-bench/bin/collidability_sweep (bash bench/setup_bench_env.sh) to '
            'add them'
        )
    return todo


def _stderr_line(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


# --- progress -----------------------------------------------------------------------------------


class Progress:
    """A one-line progress bar on a text stream: done/total, rate and time left."""

    def __init__(self, total: int, done: int = 0, stream: TextIO | None = None, width: int = 30):
        self.total, self.done, self.width = total, done, width
        self.stream = sys.stderr if stream is None else stream
        self._start_done = done
        self._start = time.perf_counter()
        self._last = -math.inf

    def update(self, count: int = 1, force: bool = False) -> None:
        self.done += count
        now = time.perf_counter()
        if not force and now - self._last < 0.5 and self.done < self.total:
            return
        self._last = now
        elapsed = max(now - self._start, 1e-9)
        rate = (self.done - self._start_done) / elapsed
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        filled = int(self.width * self.done / max(self.total, 1))
        bar = '#' * filled + '.' * (self.width - filled)
        eta = f'{left / 60:.1f} min' if math.isfinite(left) else '?'
        self.stream.write(
            f'\r[{bar}] {self.done}/{self.total} runs, {rate:.2f} runs/s, {eta} left  '
        )
        if self.done >= self.total:
            self.stream.write('\n')
        self.stream.flush()


# --- the sweep ----------------------------------------------------------------------------------


# dask settings for the workers of a sweep: the worker's event-loop thread wakes for its periodic
# callbacks (statistical profiler every 10 ms, event-loop health tick every 20 ms, system monitor
# every 500 ms, memory monitor every 100 ms by default). Each wake-up takes the GIL from the
# run's thread (a few hundred GIL hand-offs a run) and the callbacks' own CPU counts against the
# run: measured with the same runs alternating between a 2-process pool and 2-worker
# LocalClusters (docs/evaluation.md, "Throughput"), 1.20x the pool's CPU per run with dask's
# defaults, 1.13x with the profiler off, 1.05x with these. Diagnostics only: none of them
# changes what a worker computes; the memory limits still act, once a second.
WORKER_DASK_CONFIG: dict[str, Any] = {
    'distributed.worker.profile.enabled': False,
    'distributed.admin.tick.interval': '1s',
    'distributed.admin.system-monitor.interval': '10s',
    'distributed.worker.memory.monitor-interval': '1s',
}


def local_cluster(workers: int, **kwargs: Any):
    """A dask ``LocalCluster`` of ``workers`` one-thread worker processes for a sweep.

    Its workers (and nannies) get :data:`WORKER_DASK_CONFIG`; ``kwargs`` go to
    ``LocalCluster`` (default: no dashboard). For workers started with ``dask worker``, set the
    same through the environment: ``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False``,
    ``DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL=1s``,
    ``DASK_DISTRIBUTED__ADMIN__SYSTEM_MONITOR__INTERVAL=10s``,
    ``DASK_DISTRIBUTED__WORKER__MEMORY__MONITOR_INTERVAL=1s``.
    """
    if not isinstance(workers, int) or workers < 1:
        raise ConfigError('workers', workers, 'a whole number >= 1')
    try:
        import dask
        from distributed import LocalCluster
    except ImportError as err:
        raise ConfigError(
            'local_cluster',
            workers,
            "dask.distributed installed (pip install 'dask[distributed]')",
        ) from err
    options = {'dashboard_address': None, **kwargs}
    # The nannies copy the configuration current at their creation into their worker processes.
    with dask.config.set(WORKER_DASK_CONFIG):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, **options)


def _stop_new_workers(before: set) -> None:
    """Terminate this process's worker processes started since ``before`` was taken.

    ``ProcessPoolExecutor.shutdown(wait=False)`` leaves a worker that is running a task to
    finish it (and, when the parent was stopped by a signal, to go on with the queued ones):
    an interrupted sweep would keep both cores busy for runs it never writes.
    """
    for child in _children() - before:
        child.terminate()
    for child in _children() - before:
        child.join(timeout=5.0)


def _children() -> set:
    """The live worker processes of this process (see :func:`_stop_new_workers`)."""
    return set(multiprocessing.active_children())


def _executor(workers: int, scheduler: str | None):
    """ProcessPoolExecutor, or a dask.distributed client's executor (and the client)."""
    if scheduler is None:
        context = multiprocessing.get_context('spawn')
        return cf.ProcessPoolExecutor(max_workers=workers, mp_context=context), None
    try:
        from distributed import Client
    except ImportError as err:
        raise ConfigError(
            '--scheduler',
            scheduler,
            "dask.distributed installed (pip install 'dask[distributed]')",
        ) from err
    client = scheduler if not isinstance(scheduler, str) else Client(scheduler)
    return client.get_executor(pure=False), (None if client is scheduler else client)


def run_sweep(
    spec: SweepSpec | str | Path,
    out: Path,
    scenes: int,
    seed: int = 0,
    workers: int = 1,
    scheduler: Any = None,
    progress: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    limit: int | None = None,
    laws: tuple[str, ...] | None = None,
    log: Callable[[str], None] | None = None,
) -> Path:
    """Run every missing run of ``scenes`` scenes into ``out/results.csv``; return that path.

    Args:
        spec: The sweep (or its file).
        out: Output directory (created; resumed if it holds the same sweep and seed).
        scenes: Number of scenes (0 .. scenes - 1).
        seed: Seed of the scenes.
        workers: Worker processes of the default executor (1: in this process, no pool).
        scheduler: ``tcp://HOST:PORT`` of a dask.distributed scheduler, or a
            ``distributed.Client`` (its executor is used; the client is not closed).
        progress: Draw the progress bar on stderr.
        on_row: Called in this process with each row once it is written.
        limit: Stop after this many new runs (e.g. to split a sweep in parts).
        laws: Run only these of the sweep's laws (default: all).
        log: Where the one-line notices go (a peer's runs skipped because it cannot run in
            this process); default: stderr.
    """
    if not isinstance(spec, SweepSpec):
        spec = load_sweep(spec)
    if laws:
        for law in laws:
            if law not in spec.laws:
                raise ConfigError('--law', law, ' or '.join(spec.laws))
        base = tuple(spec.base_for(law) for law in laws)
        spec = dataclasses.replace(spec, laws=tuple(laws), base=base)
    if not isinstance(scenes, int) or scenes < 1:
        raise ConfigError('--scenes', scenes, 'a whole number >= 1')
    if not isinstance(workers, int) or workers < 1:
        raise ConfigError('--workers', workers, 'a whole number >= 1')
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with writing(out):
        _check_manifest(out, spec, seed)
        path = out / RESULTS_FILE
        stream, writer, done = _open_results(path, spec)
        try:
            todo = [k for k in planned_runs(spec, scenes) if k.as_strings() not in done]
            todo = _peer_runs(spec, todo, log or _stderr_line)
            if limit is not None:
                todo = todo[:limit]
            bar = Progress(len(todo)) if progress else None
            _execute(spec, seed, todo, workers, scheduler, stream, writer, bar, on_row, out)
        finally:
            stream.close()
    return path


def _execute(
    spec, seed, todo: Iterable[RunKey], workers, scheduler, stream, writer, bar, on_row, out
):  # fmt: skip
    """Run ``todo``, each row written as it comes; the first one records the commit."""
    calls = [((spec, seed, key),) for key in todo]
    with contextlib.closing(results_as_completed(_run_task, calls, workers, scheduler)) as rows:
        for count, row in enumerate(rows):
            writer.writerow({k: _format(v) for k, v in row.items()})
            stream.flush()
            if count == 0:
                record_commit(out)
            if bar is not None:
                bar.update()
            if on_row is not None:
                on_row(row)


def results_as_completed(
    fn: Callable, calls: list[tuple], workers: int = 1, scheduler=None
) -> Iterator[Any]:
    """``fn(*args)`` for each ``args`` of ``calls``, yielded as they finish.

    In this process, in order, when ``workers`` is 1 (or there is one call) and no
    ``scheduler``; else in :func:`_executor`'s pool. Interrupted (Ctrl-C, SIGTERM, a failed
    call, or the caller's loop raising; close the generator, e.g. ``contextlib.closing``): the
    queued calls are dropped and the pool's workers stopped at once; the calls in flight are
    lost, whatever the caller wrote stays (a sweep's next call resumes).
    """
    if not calls:
        return
    if scheduler is None and (workers == 1 or len(calls) < 2):
        for args in calls:
            yield fn(*args)
        return
    before = _children()
    executor, client = _executor(workers, scheduler)
    finished, futures = False, []
    try:
        futures = [executor.submit(fn, *args) for args in calls]
        for future in cf.as_completed(futures):
            yield future.result()
        finished = True
    finally:
        for future in futures if not finished else ():
            future.cancel()
        if isinstance(executor, cf.ProcessPoolExecutor):
            executor.shutdown(wait=finished, cancel_futures=not finished)
            if not finished:
                _stop_new_workers(before)
        else:
            executor.shutdown(wait=finished)
        if client is not None:
            client.close()
