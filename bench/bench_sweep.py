"""Throughput of collidability_sweep (issue 11, "Performance").

Runs per second with 1 and 2 worker processes and with a dask LocalCluster of two workers, on
the same scenes (seed 1, scenes 0 .. N-1) of one sweep file and law:

    python bench/bench_sweep.py --scenes 5                       # paper arm, kinematic law
    python bench/bench_sweep.py --sweep config/sweeps/panda.yaml --scenes 5

Realtime numbers on a shared 2-core VM swing: compare the variants in the same run, and give
the load average (printed before and after each variant). The runs' own CPU time (``cpu_s``)
shows how many cores the workers actually got: runs per CPU second is the per-core rate a free
core would give, and cores got x that rate is the wall rate.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import shutil
import tempfile
import time

from collidability_ros.evaluation.runner import local_cluster, read_rows, run_sweep

SWEEP = Path(__file__).resolve().parents[1] / 'config' / 'sweeps' / 'paper_arm.yaml'


def measure(sweep: Path, label: str, scenes: int, law: str, cores: int, **executor) -> float:
    """Run the scenes once with an executor; print and return the runs per second."""
    out = Path(tempfile.mkdtemp(prefix='bench_sweep_'))
    try:
        load = os.getloadavg()[0]
        started = time.perf_counter()
        path = run_sweep(sweep, out, scenes, seed=1, progress=False, laws=(law,), **executor)
        wall = time.perf_counter() - started
        rows = read_rows(path)
        simulated = sum(float(r['wall_s']) for r in rows) / len(rows)
        cpu = sum(float(r['cpu_s']) for r in rows)
        rate = len(rows) / wall
        print(
            f'{label:>16}: {len(rows)} runs in {wall:6.1f} s wall = {rate:.3f} runs/s '
            f'({rate / cores:.3f} per worker); {len(rows) / cpu:.3f} runs per CPU second of the '
            f'runs, which got {cpu / wall:.2f} cores; one run: {simulated:.2f} s wall, '
            f'{cpu / len(rows):.2f} s CPU; load average {load:.2f} before, '
            f'{os.getloadavg()[0]:.2f} after',
            flush=True,
        )
        return rate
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


DASK_LABELS = {
    'sweep': 'dask (sweep)',
    'noprof': 'dask (no prof)',
    'defaults': 'dask (defaults)',
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sweep', type=Path, default=SWEEP, help='sweep file (paper arm)')
    parser.add_argument('--scenes', type=int, default=5)
    parser.add_argument('--law', default='kinematic', choices=('kinematic', 'dynamic'))
    parser.add_argument('--no-dask', action='store_true')
    parser.add_argument('--no-pool', action='store_true', help='only the dask LocalClusters')
    parser.add_argument('--no-single', action='store_true', help='skip the 1-process run')
    parser.add_argument(
        '--dask',
        default='sweep',
        help="comma-separated LocalCluster variants: 'sweep' (runner.local_cluster, "
        "runner.WORKER_DASK_CONFIG), 'noprof' (dask's defaults, profiler off), 'defaults' "
        "(dask's defaults)",
    )
    parser.add_argument(
        '--repeat',
        type=int,
        default=1,
        help='alternate the 2-process pool and the dask variants this many times (ratios in '
        'the same time window: the speed of a shared VM drifts over minutes)',
    )
    args = parser.parse_args()
    variants = [v for v in args.dask.split(',') if v] if not args.no_dask else []
    for v in variants:
        if v not in DASK_LABELS:
            parser.error(f'--dask: unknown variant {v!r} (one of {", ".join(DASK_LABELS)})')
    print(f'{args.sweep.name}, {args.law} law, {args.scenes} scenes, {os.cpu_count()} CPUs')
    if not args.no_pool and not args.no_single:
        one = measure(args.sweep, '1 process', args.scenes, args.law, 1, workers=1)
    rates: dict[str, list[float]] = {}
    for _ in range(args.repeat):
        if not args.no_pool:
            two = measure(args.sweep, '2 processes', args.scenes, args.law, 2, workers=2)
            rates.setdefault('pool', []).append(two)
        for v in variants:
            import distributed

            with _cluster(v) as cluster, distributed.Client(cluster) as client:
                rate = measure(
                    args.sweep, DASK_LABELS[v], args.scenes, args.law, 2, scheduler=client
                )
            rates.setdefault(v, []).append(rate)
    if 'pool' in rates and not args.no_single:
        print(f'{"speed-up":>16}: {rates["pool"][0] / one:.2f}x with 2 processes')
    if 'pool' in rates:
        for v in variants:
            pairs = zip(rates[v], rates['pool'], strict=True)
            ratios = ', '.join(f'{d / p:.2f}' for d, p in pairs)
            print(f'{DASK_LABELS[v] + " / pool":>16}: {ratios} of the 2-process rate')


if __name__ == '__main__':
    main()
