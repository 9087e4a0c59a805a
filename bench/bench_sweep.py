"""Throughput of collidability_sweep (issue 11, "Performance").

Runs per second with 1 and 2 worker processes and with a dask LocalCluster of two workers, on
the same scenes (seed 1, scenes 0 .. N-1) of one sweep file and law:

    python bench/bench_sweep.py --scenes 5                       # paper arm, kinematic law
    python bench/bench_sweep.py --sweep config/sweeps/panda.yaml --scenes 5

Realtime numbers on a shared 2-core VM swing: compare the variants in the same run, and give
the load average (printed before and after each variant).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import shutil
import tempfile
import time

from collidability_ros.evaluation.runner import read_rows, run_sweep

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
        rate = len(rows) / wall
        print(
            f'{label:>14}: {len(rows)} runs in {wall:6.1f} s wall = {rate:.3f} runs/s '
            f'({rate / cores:.3f} per core); one run simulates in {simulated:.2f} s on average; '
            f'load average {load:.2f} before, {os.getloadavg()[0]:.2f} after',
            flush=True,
        )
        return rate
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sweep', type=Path, default=SWEEP, help='sweep file (paper arm)')
    parser.add_argument('--scenes', type=int, default=5)
    parser.add_argument('--law', default='kinematic', choices=('kinematic', 'dynamic'))
    parser.add_argument('--no-dask', action='store_true')
    args = parser.parse_args()
    print(f'{args.sweep.name}, {args.law} law, {args.scenes} scenes, {os.cpu_count()} CPUs')
    one = measure(args.sweep, '1 process', args.scenes, args.law, 1, workers=1)
    two = measure(args.sweep, '2 processes', args.scenes, args.law, 2, workers=2)
    print(f'{"speed-up":>14}: {two / one:.2f}x with 2 processes')
    if not args.no_dask:
        import distributed

        with (
            distributed.LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            distributed.Client(cluster) as client,
        ):
            label = 'dask 2 workers'
            dask = measure(args.sweep, label, args.scenes, args.law, 2, scheduler=client)
        print(f'{"dask / pool":>14}: {dask / two:.2f} of the 2-process rate')


if __name__ == '__main__':
    main()
