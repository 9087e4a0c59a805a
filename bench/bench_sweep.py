"""Throughput of collidability_sweep: runs per CPU second per arm, and the executors' rates.

Two parts, both on the same scenes (seed 1, scenes 0 .. N-1) of the shipped sweep files:

- **per arm** (default): every run of N scenes in this process, per arm and law; the runs'
  own CPU time (``cpu_s``, the process's CPU, which a loaded machine does not inflate) gives
  the sweep's rate in runs per CPU second, and per measure the CPU of one run (NEO's runs,
  in ``.venv-bench``, cost several times the package's);
- **executors** (``--executors``): the 2-process pool and 2 real ``dask worker`` processes
  (``evaluation.cluster.process_cluster``: ``dask scheduler`` + ``dask worker``, the sweep's
  worker settings) and, optionally, LocalCluster variants, alternated ``--repeat`` times in
  the same time window (a shared VM's speed drifts over minutes); the ratios are per turn.

    nice -n 10 python bench/bench_sweep.py --scenes 3                    # every arm, both laws
    nice -n 10 python bench/bench_sweep.py --arms panda --laws kinematic --scenes 3
    nice -n 10 python bench/bench_sweep.py --executors --arms panda --laws kinematic \
        --scenes 4 --repeat 3 --no-per-arm
    .venv-bench/bin/python bench/bench_sweep.py --arms panda --laws kinematic   # with NEO

Writes ``bench/results_sweep.json`` (``--out``) and prints one table per part. Realtime
numbers on a shared 2-core VM swing: compare the variants in the same run and read the load
average printed with each.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import shutil
import statistics
import tempfile
import time

from collidability_ros.evaluation.runner import local_cluster, read_rows, run_sweep
from collidability_ros.evaluation.scenes import load_sweep

REPO = Path(__file__).resolve().parents[1]
SWEEPS = REPO / 'config' / 'sweeps'
ARMS = ('paper_arm', 'panda', 'ur5', 'kinova')
RESULTS = REPO / 'bench' / 'results_sweep.json'


def measure(sweep: Path, label: str, scenes: int, law: str, cores: int, **executor) -> dict:
    """Run the scenes once with an executor; print and return its rates."""
    out = Path(tempfile.mkdtemp(prefix='bench_sweep_'))
    try:
        load = os.getloadavg()[0]
        started = time.perf_counter()
        path = run_sweep(sweep, out, scenes, seed=1, progress=False, laws=(law,), **executor)
        wall = time.perf_counter() - started
        rows = [r for r in read_rows(path) if r['status'] == 'ok']
        cpu = [float(r['cpu_s']) for r in rows]
        per_measure: dict[str, list[float]] = {}
        for r in rows:
            per_measure.setdefault(r['measure'], []).append(float(r['cpu_s']))
        result = {
            'label': label,
            'sweep': sweep.relative_to(REPO).as_posix(),
            'law': law,
            'scenes': scenes,
            'runs': len(rows),
            'wall_s': wall,
            'runs_per_s': len(rows) / wall,
            'runs_per_cpu_s': len(rows) / sum(cpu),
            'cpu_s_per_run_mean': statistics.fmean(cpu),
            'cpu_s_per_run_median': statistics.median(cpu),
            'cores_used': sum(cpu) / wall,
            'cpu_s_per_run_by_measure': {m: statistics.fmean(v) for m, v in per_measure.items()},
            'load_before': load,
            'load_after': os.getloadavg()[0],
        }
        print(
            f'{label:>22}: {len(rows)} runs in {wall:6.1f} s wall = {result["runs_per_s"]:.3f} '
            f'runs/s ({result["runs_per_s"] / cores:.3f} per worker); '
            f'{result["runs_per_cpu_s"]:.3f} runs per CPU second, which got '
            f'{result["cores_used"]:.2f} cores; load {load:.2f} -> {result["load_after"]:.2f}',
            flush=True,
        )
        return result
    finally:
        shutil.rmtree(out, ignore_errors=True)


def _cluster(variant: str):
    """A LocalCluster of two one-thread workers: the sweep's settings or dask's own."""
    import dask
    import distributed

    if variant == 'sweep':
        return local_cluster(2)
    config = {'distributed.worker.profile.enabled': variant == 'defaults'}
    with dask.config.set(config):
        return distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        )


VARIANTS = {
    'workers': '2 dask workers',  # real `dask scheduler` + `dask worker` processes
    'sweep': 'LocalCluster (sweep)',
    'noprof': 'LocalCluster (no prof)',
    'defaults': 'LocalCluster (defaults)',
}


def run_variant(variant: str, sweep: Path, scenes: int, law: str) -> dict:
    if variant == 'pool':
        return measure(sweep, '2-process pool', scenes, law, 2, workers=2)
    if variant == 'workers':
        from collidability_ros.evaluation.cluster import process_cluster

        with process_cluster(2) as cluster:
            return measure(sweep, VARIANTS[variant], scenes, law, 2, scheduler=cluster.address)
    import distributed

    with _cluster(variant) as cluster, distributed.Client(cluster) as client:
        return measure(sweep, VARIANTS[variant], scenes, law, 2, scheduler=client)


def per_arm_table(results: list[dict]) -> str:
    lines = [
        '| arm | law | runs | runs per CPU s | CPU s per run (mean / median) '
        '| by measure [CPU s] |',
        '|---|---|---|---|---|---|',
    ]
    for r in results:
        by = ', '.join(f'{m} {v:.2f}' for m, v in sorted(r['cpu_s_per_run_by_measure'].items()))
        lines.append(
            f'| {Path(r["sweep"]).stem} | {r["law"]} | {r["runs"]} | {r["runs_per_cpu_s"]:.3f} '
            f'| {r["cpu_s_per_run_mean"]:.2f} / {r["cpu_s_per_run_median"]:.2f} | {by} |'
        )
    return '\n'.join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--arms', default=','.join(ARMS), help='comma-separated sweep names')
    parser.add_argument('--laws', default='kinematic,dynamic', help='comma-separated laws')
    parser.add_argument('--scenes', type=int, default=3)
    parser.add_argument('--no-per-arm', action='store_true', help='skip the per-arm rates')
    parser.add_argument(
        '--executors',
        action='store_true',
        help='also alternate the 2-process pool with the --dask variants (first arm and law)',
    )
    parser.add_argument(
        '--dask',
        default='workers',
        help="comma-separated variants: 'workers' (real dask scheduler and worker processes), "
        "'sweep' (runner.local_cluster), 'noprof', 'defaults' (LocalClusters)",
    )
    parser.add_argument('--repeat', type=int, default=2, help='turns of the alternation')
    parser.add_argument('--out', type=Path, default=RESULTS, help='results file (JSON)')
    args = parser.parse_args()
    arms = [a for a in args.arms.split(',') if a]
    laws = [law for law in args.laws.split(',') if law]
    variants = [v for v in args.dask.split(',') if v]
    for v in variants:
        if v not in VARIANTS:
            parser.error(f'--dask: unknown variant {v!r} (one of {", ".join(VARIANTS)})')
    report: dict = {
        'machine': {
            'cpus': os.cpu_count(),
            'platform': platform.platform(),
            'python': platform.python_version(),
        },
        'scenes': args.scenes,
        'seed': 1,
        'per_arm': [],
        'executors': {},
    }
    if not args.no_per_arm:
        for arm in arms:
            sweep = SWEEPS / f'{arm}.yaml'
            for law in laws:
                if law in load_sweep(sweep).laws:
                    result = measure(sweep, f'{arm} {law}, 1 process', args.scenes, law, 1)
                    report['per_arm'].append(result)
        print('\n' + per_arm_table(report['per_arm']) + '\n')
    if args.executors:
        sweep, law = SWEEPS / f'{arms[0]}.yaml', laws[0]
        turns: dict[str, list[dict]] = {}
        for _ in range(args.repeat):
            for variant in ['pool', *variants]:
                turns.setdefault(variant, []).append(run_variant(variant, sweep, args.scenes, law))
        ratios = {}
        for v in variants:
            pairs = list(zip(turns[v], turns['pool'], strict=True))
            ratios[v] = {
                'wall_rate_over_pool': [d['runs_per_s'] / p['runs_per_s'] for d, p in pairs],
                'cpu_rate_over_pool': [
                    d['runs_per_cpu_s'] / p['runs_per_cpu_s'] for d, p in pairs
                ],
            }
            wall = ', '.join(f'{x:.2f}' for x in ratios[v]['wall_rate_over_pool'])
            cpu = ', '.join(f'{x:.2f}' for x in ratios[v]['cpu_rate_over_pool'])
            print(
                f'{VARIANTS[v]} / 2-process pool ({arms[0]}, {law}): runs/s {wall}; '
                f'runs per CPU s {cpu} (per turn)'
            )
        report['executors'] = {
            'sweep': sweep.relative_to(REPO).as_posix(),
            'law': law,
            'turns': turns,
            'ratios': ratios,
        }
    args.out.write_text(json.dumps(report, indent=2) + '\n')
    print(f'wrote {args.out.relative_to(REPO) if args.out.is_relative_to(REPO) else args.out}')


if __name__ == '__main__':
    main()
