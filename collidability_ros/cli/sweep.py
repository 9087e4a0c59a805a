r"""``collidability_sweep``: random moving-obstacle scenes, every measure and law, statistics.

Examples::

    collidability_sweep config/sweeps/paper_arm.yaml --out out/sweep_paper --scenes 100
    collidability_sweep config/sweeps/paper_arm.yaml --out out/sweep_paper --scenes 1000 \
        --workers 2                                  # resumes: runs only what is missing
    collidability_sweep config/sweeps/paper_arm.yaml --out out/sweep_paper --scenes 1000 \
        --scheduler tcp://10.0.0.5:8786              # on a dask.distributed cluster
    collidability_sweep --report out/sweep_paper     # summary.json, summary.md, figures
    collidability_sweep config/sweeps/paper_arm.yaml --out out/sweep_paper --contacts
                                                     # where the collided runs were hit
    .venv-bench/bin/collidability_sweep config/sweeps/panda.yaml --out results/sweeps/panda \
        --scenes 1000 --law kinematic               # with the 'neo' peer (roboticstoolbox)

Where roboticstoolbox is missing the 'neo' runs are skipped with one line on stderr and the
rest of the sweep runs; they are added by a later call from ``.venv-bench``.

The scenes, runs and statistics are :mod:`collidability_ros.evaluation`; this module only
parses the command line.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import signal
import sys

from ..core.exceptions import CollidabilityError, ConfigError
from ..evaluation.analysis import format_markdown, write_report
from ..evaluation.contacts import sweep_contacts
from ..evaluation.out_lock import writing
from ..evaluation.runner import RESULTS_FILE, run_sweep
from ..evaluation.scenes import load_sweep

__all__ = ['main', 'build_parser']


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    parser = argparse.ArgumentParser(
        prog='collidability_sweep',
        description='Run every scene of a sweep file with each measure and law in process, '
        'append each run to DIR/results.csv as it ends (a second call resumes), then write '
        'DIR/summary.json, DIR/summary.md and figures.',
    )
    parser.add_argument('sweep', type=Path, nargs='?', help='sweep file (config/sweeps/*.yaml)')
    parser.add_argument('--out', type=Path, help='output directory')
    parser.add_argument('--scenes', type=int, default=100, help='number of scenes (default 100)')
    parser.add_argument('--seed', type=int, default=0, help='seed of the scenes (default 0)')
    parser.add_argument(
        '--workers',
        type=int,
        default=os.cpu_count() or 1,
        help='worker processes (default: the number of CPUs)',
    )
    parser.add_argument(
        '--scheduler',
        metavar='tcp://HOST:PORT',
        help='run on this dask.distributed scheduler instead (needs dask[distributed])',
    )
    parser.add_argument(
        '--law',
        action='append',
        choices=('kinematic', 'dynamic'),
        help="run only this law of the sweep file (repeat for both; default: the file's)",
    )
    parser.add_argument(
        '--report', type=Path, metavar='DIR', help='only analyse the results in DIR'
    )
    parser.add_argument(
        '--contacts',
        action='store_true',
        help='simulate the collided runs of --out DIR again and add where they were hit to '
        'DIR/contacts.csv (resumes), then report',
    )
    parser.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    return parser


def _notice(text: str) -> None:
    print(f'collidability_sweep: {text}', file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.report is None and (args.sweep is None or args.out is None):
        parser.error('give SWEEP.yaml and --out DIR, or --report DIR')
    # A stop by SIGTERM (kill, timeout, a service manager) ends the sweep as Ctrl-C does:
    # queued runs dropped, the worker processes stopped, every written run kept.
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        out = args.out if args.report is None else args.report
        if args.report is None and not args.contacts:
            out.mkdir(parents=True, exist_ok=True)
        flag = '--out' if args.report is None else '--report'
        if not out.is_dir():
            raise ConfigError(flag, str(out), f'a sweep directory with {RESULTS_FILE}')
        with writing(out, flag):  # the runs or contacts and the report, with no other writer
            if args.report is None and args.contacts:
                sweep_contacts(
                    load_sweep(args.sweep), out, seed=args.seed, log=_notice, workers=args.workers
                )
            elif args.report is None:
                run_sweep(
                    args.sweep,
                    out,
                    scenes=args.scenes,
                    seed=args.seed,
                    workers=args.workers,
                    scheduler=args.scheduler,
                    progress=not args.quiet,
                    laws=tuple(args.law) if args.law else None,
                )
            if not (out / RESULTS_FILE).is_file():
                raise ConfigError('--report', str(out), f'a sweep directory with {RESULTS_FILE}')
            summary = write_report(out, figures=not args.no_figures)
        print(format_markdown(summary))
    except CollidabilityError as err:
        print(f'collidability_sweep: error: {err}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('collidability_sweep: interrupted; run again to resume', file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    return 0


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


if __name__ == '__main__':
    sys.exit(main())
