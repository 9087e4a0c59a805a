r"""``collidability_check``: check a robot's parameter file on its own meshes, for a user or CI.

Examples::

    collidability_check my_arm.yaml                       # static checks, then the runs
    collidability_check my_arm.yaml --no-run              # the static checks alone (seconds)
    collidability_check my_arm.yaml --measures collidability --duration-s 1.0

Prints one table (a row per check, ``ok`` / ``warn`` / ``FAIL``) and exits with 0 when every
check passes, 1 when one fails (``--strict``: or warns), 2 when the input is bad (a parameter,
the URDF, the SRDF or a mesh; one line on stderr naming it). The checks are
:mod:`collidability_ros.evaluation.check`, judged by :mod:`collidability_ros.evaluation.judge`;
docs/check.md says what each row means.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from ..core.config.scenario import load_scenario
from ..core.exceptions import CollidabilityError
from ..evaluation.check import FAIL, CheckRow, exit_status, format_table, run_checks, static_checks
from ..evaluation.judged_setup import judged_setup

__all__ = ['main', 'build_parser']

MEASURES = ('none', 'collidability', 'conventional')


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    parser = argparse.ArgumentParser(
        prog='collidability_check',
        description='Check a ROS 2 parameter file (obstacle_tracker, redundancy_controller and '
        "simulated_plant sections) on the robot's own URDF, meshes and limits: the files, the "
        'joints, the link ellipsoids and the start pose, then a run per measure in process '
        'judged on the meshes. Exit status: 0 all passed, 1 a check failed, 2 bad input.',
    )
    parser.add_argument('params', type=Path, help='ROS 2 parameter file of the robot and scene')
    parser.add_argument(
        '--measures',
        nargs='+',
        choices=MEASURES,
        default=list(MEASURES),
        metavar='MEASURE',
        help='obstacle measures to run, of ' + ', '.join(MEASURES) + ' (default: all three)',
    )
    parser.add_argument('--no-run', action='store_true', help='the static checks alone')
    parser.add_argument(
        '--duration-s',
        type=float,
        help="cap on the simulated time of each run [s] (default: the file's duration_s)",
    )
    parser.add_argument(
        '--no-filter',
        action='store_true',
        help='run the law alone only, even where the file turns the safety filter on',
    )
    parser.add_argument('--strict', action='store_true', help='a warning fails too (exit 1)')
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.duration_s is not None and not args.duration_s > 0.0:
        parser.error(f'--duration-s: a time > 0 [s], got {args.duration_s}')
    try:
        scenario = load_scenario(args.params)
        setup = judged_setup(scenario.values, args.params)
        rows = static_checks(scenario, setup)
        if not args.no_run and any(row.status == FAIL for row in rows):
            rows.append(CheckRow('runs', FAIL, 'not run: a static check failed'))
        elif not args.no_run:
            duration = scenario.plant.duration_s
            if args.duration_s is not None:
                duration = min(duration, args.duration_s) if duration > 0 else args.duration_s
            rows += run_checks(
                args.params,
                setup,
                args.measures,
                duration,
                safety=False if args.no_filter else None,
            )
    except CollidabilityError as err:
        print(f'collidability_check: error: {err}', file=sys.stderr)
        return 2
    print(format_table(rows))
    return exit_status(rows, args.strict)


if __name__ == '__main__':
    sys.exit(main())
