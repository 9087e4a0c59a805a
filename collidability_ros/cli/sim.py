r"""``collidability_sim``: run a scenario in process and write metrics, time series and figures.

Examples::

    collidability_sim config/paper_kinematic.yaml --out out/kinematic
    collidability_sim config/paper_dynamic.yaml --measure collidability \
        --measure conventional --out out/dynamic
    collidability_sim config/paper_kinematic.yaml --out out/tuned \
        -p redundancy_controller.alpha_measure:=-0.3
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

from ..core.config.scenario import load_scenario, parse_overrides
from ..core.exceptions import CollidabilityError
from ..core.simulation.simulator import simulate
from .report import write_report

__all__ = ['main', 'build_parser', 'format_table']

MEASURES = ('collidability', 'conventional', 'none')


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    parser = argparse.ArgumentParser(
        prog='collidability_sim',
        description='Run a scenario (a ROS 2 parameter file with obstacle_tracker, '
        'redundancy_controller and simulated_plant sections) in process, deterministically, '
        'and write metrics.json, timeseries.npz, run.mcap, figures and an animation.',
    )
    parser.add_argument('scenario', type=Path, help='ROS 2 parameter file of the scenario')
    parser.add_argument(
        '--out',
        type=Path,
        required=True,
        help='output directory: each run in DIR/<measure>/, the comparison table in DIR/',
    )
    parser.add_argument(
        '--measure',
        action='append',
        choices=MEASURES,
        help="obstacle measure (default: the file's); repeat to run and compare several",
    )
    parser.add_argument(
        '--gradient', choices=('exact', 'paper'), help='collidability gradient (default: file)'
    )
    parser.add_argument(
        '--duration', type=float, help='simulated time [s] (default: simulated_plant.duration_s)'
    )
    parser.add_argument(
        '-p',
        '--param',
        action='append',
        default=[],
        metavar='NODE.NAME:=VALUE',
        help='override a parameter, e.g. redundancy_controller.alpha_measure:=-0.3 '
        '(value parsed as YAML, as ros2 -p does)',
    )
    parser.add_argument(
        '--no-record',
        action='store_true',
        help='do not write run.mcap (the recording in rosbag2 layout that collidability_report, '
        'replay and ros2 bag read)',
    )
    parser.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    parser.add_argument('--no-animation', action='store_true', help='skip the GIF animation')
    parser.add_argument('--quiet', action='store_true', help='print only the final table')
    return parser


def format_table(rows: dict[str, dict]) -> str:
    """A Markdown table with one column per run and one row per metric."""
    names = list(rows)
    keys = list(next(iter(rows.values())))
    lines = ['| metric | ' + ' | '.join(names) + ' |', '|---|' + '---|' * len(names)]
    for key in keys:
        cells = []
        for name in names:
            value = rows[name][key]
            cells.append(str(value) if isinstance(value, bool) else f'{value:.4g}')
        lines.append(f'| {key} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _run(args, measure: str | None, overrides: dict) -> tuple[dict, object]:
    node_overrides = {node: dict(values) for node, values in overrides.items()}
    ctrl = node_overrides.setdefault('redundancy_controller', {})
    if measure is not None:
        ctrl['measure'] = measure
    if args.gradient is not None:
        ctrl['collidability.gradient'] = args.gradient
    scenario = load_scenario(args.scenario, node_overrides)
    # One layout whatever the number of measures: DIR/<measure>/ (the file's measure if none).
    out = args.out / scenario.controller.controller.measure
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    if args.no_record:
        result = simulate(scenario, args.duration)
    else:
        from ..recording.sim_bag import record_simulation

        bag = out / 'run.mcap'
        bag.unlink(missing_ok=True)
        result = record_simulation(scenario, bag, args.duration)
    wall = time.perf_counter() - started
    # The same files as collidability_report writes for a recorded run.
    _, metrics = write_report(
        result, out, figures=not args.no_figures, animation=not args.no_animation
    )
    if not args.quiet:
        label = result.info.measure
        print(
            f'[collidability_sim] {scenario.name} / {label}: {result.ticks} ticks in '
            f'{wall:.1f} s wall, outputs in {out}'
        )
    if metrics.plant_clamp_steps > 0:  # a bound the controller left to the plant: say so
        print(
            f'[collidability_sim] warning: {scenario.name} / {result.info.measure}: the plant '
            f'was at or clipped to its velocity or torque bound on {metrics.plant_clamp_steps} '
            'ticks (plant_clamp_steps)',
            file=sys.stderr,
        )
    return metrics.as_dict(), result


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit status."""
    args = build_parser().parse_args(argv)
    try:
        overrides = parse_overrides(args.param)
        measures = args.measure or [None]
        rows, results = {}, {}
        for measure in measures:
            metrics, result = _run(args, measure, overrides)
            rows[result.info.measure] = metrics
            results[result.info.measure] = result
        if len(results) > 1 and not args.no_figures:
            from ..plots import write_comparison

            write_comparison(results, args.out)
        table = format_table(rows)
        (args.out / 'comparison.md').write_text(table + '\n')
        print(table)
    except CollidabilityError as err:
        print(f'collidability_sim: error: {err}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
