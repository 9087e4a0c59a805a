"""The safety filter's QP solver, chosen by measurement: DAQP against proxsuite on our own QPs.

The QPs are the ones the filter solves in closed loop: the shipped Panda scenes (kinematic and
dynamic law, measure 'none' so that the filter has work), every step at which the law's command
broke a row. Each QP is solved by

- DAQP (``daqp.solve``, dual active set, MIT), as ``core/laws/safety.py`` calls it;
- proxsuite's dense ProxQP (BSD-2), set up and solved per QP (``init`` + ``solve``), the rows
  and the box as one two-sided constraint block, tolerance 1e-9,

in alternating order, and each solver's time per QP is its median over the QPs (one core, this
machine). Both answers are compared (the largest difference of x). Results go to
``bench/results_qp.json`` with the commit; a table is printed.

    .venv/bin/python bench/bench_qp.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import platform
import subprocess
import time

import daqp
import numpy as np
import proxsuite

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.laws import safety
from collidability_ros.core.simulation.simulator import simulate

__all__ = ['capture', 'run_daqp', 'run_proxsuite', 'main']

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / 'bench' / 'results_qp.json'


def capture(setup: str) -> list[tuple]:
    """The QPs the filter solved in the shipped scene ``setup`` with measure 'none'."""
    captured = []
    solve = safety._solve

    def spy(H, f, A, b, lower, upper, extra):
        captured.append(
            (H.copy(), f.copy(), A.copy(), b.copy(), lower.copy(), upper.copy(), extra)
        )
        return solve(H, f, A, b, lower, upper, extra)

    safety._solve = spy
    try:
        scenario = load_scenario(
            REPO / 'config' / f'{setup}.yaml',
            {'redundancy_controller': {'measure': 'none', 'safety.enabled': True}},
        )
        simulate(scenario)
    finally:
        safety._solve = solve
    return captured


def _stacked(qp):
    H, f, A, b, lower, upper, extra = qp
    rows, lo, hi = A, np.full(len(b), -1e20), b
    if extra is not None:
        E, e_lo, e_hi = extra
        rows, lo, hi = np.vstack([A, E]), np.concatenate([lo, e_lo]), np.concatenate([hi, e_hi])
    return H, f, rows, lo, hi, lower, upper


def run_daqp(qp) -> np.ndarray:
    H, f, rows, lo, hi, lower, upper = _stacked(qp)
    x, _, flag, _ = daqp.solve(
        H, f, rows, np.concatenate([upper, hi]), np.concatenate([lower, np.maximum(lo, -1e30)])
    )
    return np.asarray(x) if flag == 1 else np.full(len(f), np.nan)


def run_proxsuite(qp) -> np.ndarray:
    H, f, rows, lo, hi, lower, upper = _stacked(qp)
    n = len(f)
    C = np.vstack([rows, np.eye(n)])
    qp_ = proxsuite.proxqp.dense.QP(n, 0, len(C))
    qp_.settings.eps_abs = 1e-9
    qp_.settings.verbose = False
    qp_.init(H, f, None, None, C, np.concatenate([lo, lower]), np.concatenate([hi, upper]))
    qp_.solve()
    return qp_.results.x.copy()


def _time(fn, qps, repeats: int) -> np.ndarray:
    out = np.empty((repeats, len(qps)))
    for r in range(repeats):
        for k, qp in enumerate(qps):
            t = time.perf_counter_ns()
            fn(qp)
            out[r, k] = (time.perf_counter_ns() - t) * 1e-3
    return np.median(out, axis=0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=5)
    args = parser.parse_args(argv)
    commit = subprocess.run(
        ['git', 'rev-parse', '--short', 'HEAD'], cwd=REPO, capture_output=True, text=True
    ).stdout.strip()
    rows = []
    for setup in ('panda_kinematic', 'panda_dynamic'):
        qps = capture(setup)
        if not qps:
            continue
        # Alternate the two solvers in turns, so that a slow spell of the machine hits both.
        t_daqp, t_prox = [], []
        for _ in range(2):
            t_daqp.append(_time(run_daqp, qps, args.repeats))
            t_prox.append(_time(run_proxsuite, qps, args.repeats))
        t_daqp, t_prox = np.minimum(*t_daqp), np.minimum(*t_prox)
        diff = max(
            float(np.max(np.abs(run_daqp(qp) - run_proxsuite(qp))))
            for qp in qps
            if not np.isnan(run_daqp(qp)).any()
        )
        rows.append(
            dict(
                setup=setup,
                qps=len(qps),
                variables=int(len(qps[0][1])),
                rows_median=float(np.median([len(qp[3]) for qp in qps])),
                daqp_us_median=float(np.median(t_daqp)),
                proxsuite_us_median=float(np.median(t_prox)),
                ratio_proxsuite_over_daqp=float(np.median(t_prox / t_daqp)),
                max_x_difference=diff,
            )
        )
    result = dict(
        benchmark='bench/bench_qp.py',
        commit=commit,
        machine=platform.machine(),
        python=platform.python_version(),
        daqp=getattr(daqp, '__version__', 'unknown'),
        proxsuite=proxsuite.__version__,
        rows=rows,
    )
    RESULTS.write_text(json.dumps(result, indent=2) + '\n')
    print('| setup | QPs | n | rows (median) | DAQP [us] | proxsuite [us] | ratio | max |dx| |')
    print('|---|---|---|---|---|---|---|---|')
    for r in rows:
        print(
            f'| {r["setup"]} | {r["qps"]} | {r["variables"]} | {r["rows_median"]:.0f} | '
            f'{r["daqp_us_median"]:.1f} | {r["proxsuite_us_median"]:.1f} | '
            f'{r["ratio_proxsuite_over_daqp"]:.1f}x | {r["max_x_difference"]:.1e} |'
        )
    print(f'written {RESULTS.relative_to(REPO)}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
