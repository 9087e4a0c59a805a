"""Throughput of collidability_sweep on the paper arm (issue 11, "Performance").

Runs per second with 1 and 2 worker processes and with a dask LocalCluster of two workers.

    python bench/bench_sweep.py --scenes 5            # kinematic law, 4 measures per scene

Realtime numbers on a shared 2-core VM swing: compare the variants in the same run.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import shutil
import tempfile
import time

from collidability_ros.evaluation.runner import read_rows, run_sweep

SWEEP = Path(__file__).resolve().parents[1] / 'config' / 'sweeps' / 'paper_arm.yaml'


def measure(label: str, scenes: int, law: str, **executor) -> None:
    out = Path(tempfile.mkdtemp(prefix=f'bench_sweep_{label}_'))
    try:
        started = time.perf_counter()
        path = run_sweep(SWEEP, out, scenes, seed=1, progress=False, laws=(law,), **executor)
        wall = time.perf_counter() - started
        rows = read_rows(path)
        simulated = sum(float(r['wall_s']) for r in rows) / len(rows)
        print(
            f'{label:>14}: {len(rows)} runs in {wall:6.1f} s wall = {len(rows) / wall:.2f} runs/s'
            f' (one run simulates in {simulated:.2f} s on average)'
        )
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenes', type=int, default=5)
    parser.add_argument('--law', default='kinematic', choices=('kinematic', 'dynamic'))
    parser.add_argument('--no-dask', action='store_true')
    args = parser.parse_args()
    measure('1 process', args.scenes, args.law, workers=1)
    measure('2 processes', args.scenes, args.law, workers=2)
    if not args.no_dask:
        import distributed

        with (
            distributed.LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
            ) as cluster,
            distributed.Client(cluster) as client,
        ):
            measure('dask 2 workers', args.scenes, args.law, scheduler=client)


if __name__ == '__main__':
    main()
