"""Sweep runner: identical results for any workers and executor, resume without loss."""

from __future__ import annotations

import io
import json
import os
from pathlib import Path

import numpy as np
import pytest
from sweep_helpers import directory_held, write_sweep

from collidability_ros.cli.sweep import main
from collidability_ros.core.exceptions import ConfigError
from collidability_ros.evaluation.cluster import process_cluster, worker_environment
from collidability_ros.evaluation.runner import (
    KEY_COLUMNS,
    MANIFEST_FILE,
    RESULTS_FILE,
    TIMING_COLUMNS,
    WORKER_DASK_CONFIG,
    Progress,
    local_cluster,
    planned_runs,
    read_rows,
    run_sweep,
    source_version,
)
from collidability_ros.evaluation.scenes import load_sweep

SCENES = 2


def comparable(path):
    """Rows without the machine's timings, in key order."""
    rows = [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in read_rows(path)]
    return sorted(rows, key=lambda r: tuple(r[c] for c in KEY_COLUMNS))


@pytest.fixture(scope='module')
def sweep_file(tmp_path_factory):
    return write_sweep(tmp_path_factory.mktemp('sweep'))


@pytest.fixture(scope='module')
def serial(sweep_file, tmp_path_factory):
    out = tmp_path_factory.mktemp('serial')
    return comparable(run_sweep(sweep_file, out, SCENES, seed=5, workers=1, progress=False))


def test_serial_sweep_runs_every_planned_run_once(sweep_file, serial):
    spec = load_sweep(sweep_file)
    planned = {k.as_strings() for k in planned_runs(spec, SCENES)}
    keys = [tuple(r[c] for c in KEY_COLUMNS) for r in serial]
    assert len(keys) == len(set(keys)) == len(planned)
    assert set(keys) == planned
    assert all(r['status'] == 'ok' for r in serial)


def test_two_worker_processes_give_the_same_results(sweep_file, serial, tmp_path):
    path = run_sweep(sweep_file, tmp_path, SCENES, seed=5, workers=2, progress=False)
    assert comparable(path) == serial


def _worker_settings(dask_worker):
    import dask

    keys = (
        'distributed.admin.system-monitor.interval',
        'distributed.worker.memory.monitor-interval',
    )
    return (
        os.getpid(),
        'profile' in dask_worker.periodic_callbacks,
        dask_worker._tick_interval,
        {k: dask.config.get(k) for k in keys},
    )


def assert_quiet_worker_processes(client, count):
    """``count`` workers, each its own process (not this one), with the sweep's settings."""
    settings = list(client.run(_worker_settings).values())
    pids = {pid for pid, *_ in settings}
    assert len(settings) == len(pids) == count and os.getpid() not in pids
    for _, profiling, tick_s, intervals in settings:
        # No profiler, slow diagnostic ticks ...
        assert not profiling
        assert tick_s == 1.0
        for key, value in intervals.items():
            assert value == WORKER_DASK_CONFIG[key]


def test_dask_local_cluster_of_worker_processes_gives_the_same_results(
    sweep_file, serial, tmp_path
):
    distributed = pytest.importorskip('distributed')
    with local_cluster(2) as cluster, distributed.Client(cluster) as client:
        assert_quiet_worker_processes(client, 2)
        path = run_sweep(sweep_file, tmp_path, SCENES, seed=5, scheduler=client, progress=False)
    # ... which change nothing a run computes.
    assert comparable(path) == serial


def test_real_dask_scheduler_and_worker_processes_give_the_same_results(
    sweep_file, serial, tmp_path
):
    # `dask scheduler` and two `dask worker` processes on loopback (free ports), the sweep
    # through the command line's --scheduler tcp://..., as on a cluster of machines.
    distributed = pytest.importorskip('distributed')
    out = tmp_path / 'out'
    here = Path(__file__).resolve().parent  # _worker_settings travels by its module's name
    with process_cluster(2, timeout_s=180.0, pythonpath=here) as cluster:
        assert cluster.address.startswith('tcp://127.0.0.1:')
        assert all(p.poll() is None for p in cluster.processes)
        with distributed.Client(cluster.address, timeout=60) as client:
            assert_quiet_worker_processes(client, 2)
        args = [str(sweep_file), '--out', str(out), '--scenes', str(SCENES), '--seed', '5']
        assert main([*args, '--scheduler', cluster.address, '--quiet', '--no-figures']) == 0
        processes = cluster.processes
    # Every process the cluster started has ended.
    assert all(p.poll() is not None for p in processes)
    assert comparable(out / RESULTS_FILE) == serial


def test_worker_environment_spells_the_sweep_settings_as_dask_reads_them(monkeypatch):
    dask = pytest.importorskip('dask')
    env = worker_environment()
    assert env['DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED'] == 'False'
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    # dask's own reading of the environment gives back the settings.
    config = dask.config.collect_env()
    for key, value in WORKER_DASK_CONFIG.items():
        assert dask.config.get(key, config=config) == value, key


def test_local_cluster_needs_a_whole_number_of_workers():
    with pytest.raises(ConfigError, match='workers'):
        local_cluster(0)


def test_interrupted_sweep_resumes_where_it_stopped(sweep_file, serial, tmp_path):
    half = len(serial) // 2
    run_sweep(sweep_file, tmp_path, SCENES, seed=5, progress=False, limit=half)
    assert len(read_rows(tmp_path / RESULTS_FILE)) == half
    # A write cut short by the interruption: a torn last line is dropped, not kept.
    with (tmp_path / RESULTS_FILE).open('a') as f:
        f.write('2,kinematic,none,1.0,ok,,1,0.3')
    new = []
    run_sweep(sweep_file, tmp_path, SCENES, seed=5, progress=False, on_row=new.append)
    assert len(new) == len(serial) - half
    assert comparable(tmp_path / RESULTS_FILE) == serial
    # Complete: a third call runs nothing.
    run_sweep(sweep_file, tmp_path, SCENES, seed=5, progress=False, on_row=new.append)
    assert len(new) == len(serial) - half


def test_a_sweep_run_one_law_at_a_time_records_both_base_files(sweep_file, tmp_path):
    spec = load_sweep(sweep_file)
    for law in ('kinematic', 'dynamic'):
        run_sweep(sweep_file, tmp_path, 1, seed=5, progress=False, limit=1, laws=(law,))
    manifest = json.loads((tmp_path / MANIFEST_FILE).read_text())
    assert set(manifest['base_files']) == {'kinematic', 'dynamic'}
    for law, file in manifest['base_files'].items():
        assert Path(file).name == spec.base_for(law).name


def test_resume_with_another_seed_is_refused(sweep_file, tmp_path):
    run_sweep(sweep_file, tmp_path, 1, seed=5, progress=False, limit=1)
    with pytest.raises(ConfigError, match='seed'):
        run_sweep(sweep_file, tmp_path, 1, seed=6, progress=False)


def test_kinematic_null_split_is_the_recorded_null_space_motion(serial):
    # The split integrates the law's applied null-space command; the run records the same
    # vector as qdot_N, which the metrics integrate independently.
    rows = [r for r in serial if r['law'] == 'kinematic']
    assert rows
    for row in rows:
        split = float(row['qdot_N_applied_norm_integral'])
        assert split == pytest.approx(float(row['nullspace_speed_integral']), rel=1e-9, abs=1e-12)


def test_per_obstacle_minimum_after_the_start_is_a_column_and_bounds_the_overall(serial):
    for row in serial:
        names = [k for k in row if k.startswith('min_clearance_after_start_m.') and row[k]]
        assert len(names) == int(row['n_obstacles'])  # blank for the spheres a scene lacks
        spheres = [v for v in (float(row[k]) for k in names) if np.isfinite(v)]
        assert spheres
        after = float(row['min_clearance_after_start_m'])
        assert after == min(spheres)
        # Over t > 0 only: never below the minimum over the whole run.
        assert after >= float(row['min_clearance_m']) - 1e-12


def test_progress_line_shows_count_rate_and_time_left():
    stream = io.StringIO()
    bar = Progress(4, stream=stream)
    for _ in range(4):
        bar.update(force=True)
    text = stream.getvalue()
    assert '4/4 runs' in text and 'runs/s' in text and 'left' in text
    assert text.endswith('\n')


def test_only_a_call_that_adds_runs_records_its_commit(sweep_file, tmp_path):
    run_sweep(sweep_file, tmp_path, 1, seed=5, progress=False, limit=1)
    path = tmp_path / MANIFEST_FILE
    manifest = json.loads(path.read_text())
    assert manifest['commits'] == [source_version()]
    # Stand in for another commit's runs: a call that runs nothing must not add this one.
    manifest['commits'] = [{'commit': 'another', 'modified': False}]
    path.write_text(json.dumps(manifest))
    run_sweep(sweep_file, tmp_path, 1, seed=5, progress=False, limit=0)
    assert json.loads(path.read_text())['commits'] == manifest['commits']
    run_sweep(sweep_file, tmp_path, 1, seed=5, progress=False, limit=1)
    assert json.loads(path.read_text())['commits'] == [*manifest['commits'], source_version()]


def test_a_sweep_does_not_write_a_directory_another_process_holds(sweep_file, tmp_path):
    with directory_held(tmp_path) as holder:
        with pytest.raises(ConfigError, match=rf"'--out'.*process {holder.pid} is"):
            run_sweep(sweep_file, tmp_path, 1, seed=5, progress=False, limit=1)
    assert not (tmp_path / RESULTS_FILE).exists()
    run_sweep(sweep_file, tmp_path, 1, seed=5, progress=False, limit=1)
    assert (tmp_path / RESULTS_FILE).is_file()
