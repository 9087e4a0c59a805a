"""The README's headline table, from the committed sweep summaries (results/sweeps/*/).

``python scripts/results_table.py [--link-base DIR]`` prints one Markdown table: per arm and
law, the scenes, the collision rate per measure with and without the safety filter and for
NEO, the same in the scenes where ``none`` collides, the share of runs that failed in any way
(a sphere, a self-collision, the keep-out plane, a joint limit), the filtered runs' collisions
(and other failures) where the filter never reported infeasible, the avoidable collisions (a
contact the arm could have outrun, from ``contacts.csv``, where the sweep has one) without
avoidance, with the collidability measure and the filter, and for NEO, the filter's price
(lost path, median tracking error increase), and the collidability/conventional ratios with
their 95 % intervals: joint motion, null-space motion and (dynamic law) torque, marked where
the paper's claim of less torque fails (the interval reaches 1). Each row links to its summary,
relative to ``--link-base`` (the repository root by default; ``docs`` for a table pasted into
docs/). Nothing is typed by hand: rerun it after the sweeps grow.

An effort sweep (its measures run at several ``alpha_factors``,
``config/sweeps/<arm>_effort.yaml``) is not a row of that table; ``--effort`` prints its own:
per alpha factor and measure, the collision rate and the median joint motion, so that the
measures are compared at matched avoidance.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

__all__ = ['table', 'effort_table', 'main']

REPO = Path(__file__).resolve().parents[1]
MEASURES = ('none', 'collidability', 'conventional')
# The effort table's columns: the measures that run at every alpha factor.
EFFORT_MEASURES = ('collidability', 'conventional', 'collidability_safe', 'conventional_safe')
# The ratio columns; torque for the dynamic law only (the kinematic law commands velocities).
_RATIOS = ('joint_speed_integral', 'nullspace_speed_integral', 'torque_norm_integral')


def _pct(x) -> str:
    return '-' if x is None else f'{100 * x:.0f} %'


def _rate(measures: dict, name: str) -> str:
    m = measures.get(name)
    return '-' if m is None else _pct(m['collision_rate'])


def _failed(measures: dict) -> str:
    cells = []
    for name in ('none', 'collidability_safe', 'conventional_safe', 'neo'):
        rate = measures.get(name, {}).get('failure_rate')
        cells.append(_pct(rate))
    return ' / '.join(cells)


def _feasible(name: str, record: dict) -> str:
    """Collisions in the runs the filter never reported infeasible, and the other failures."""
    text = f'{name} {record["collisions_in_feasible_runs"]} of {record["feasible_runs"]}'
    counts = record.get('failures_in_feasible_runs')
    other = None if counts is None else counts['any'] - counts['obstacle']
    return text + (f' (+{other} other failures)' if other else '')


def _ratio(pairs: dict, name: str, metric: str = 'joint_speed_integral') -> str:
    r = pairs.get(name, {}).get(metric)
    if r is None:
        return '-'
    lo, hi = r['ci95']
    return f'{r["median"]:.2f} [{lo:.2f}, {hi:.2f}]'


def _where_none_collides(measures: dict) -> str:
    """Collision rate in the scenes where ``none`` collides, per measure alone / +filter."""
    cells = []
    for name in MEASURES[1:]:
        pair = [
            measures.get(k, {}).get('collision_rate_where_none_collides')
            for k in (name, name + '_safe')
        ]
        cells.append(f'{name} {_pct(pair[0])} / {_pct(pair[1])}')
    return ', '.join(cells)


def _price(price: dict) -> str:
    """The filter's price: share of runs that lose the path, median tracking error increase."""
    increase = price.get('tracking_error_increase_m_median')
    mm = '-' if increase is None else f'{1000 * increase:.1f} mm'
    return f'{_pct(price.get("lost_path_share"))}, {mm}'


def _alone_and_filtered(pairs: dict, metric: str) -> str:
    """collidability/conventional of ``metric``: alone / with the filter."""
    return (
        f'{_ratio(pairs, "collidability/conventional", metric)} / '
        f'{_ratio(pairs, "collidability_safe/conventional_safe", metric)}'
    )


def _torque(pairs: dict) -> str:
    """The torque ratios; the paper's claim (less torque) fails where the interval reaches 1."""
    text = _alone_and_filtered(pairs, 'torque_norm_integral')
    r = pairs.get('collidability/conventional', {}).get('torque_norm_integral')
    return text + (' (not below 1)' if r is not None and r['ci95'][1] >= 1.0 else '')


def _avoidable(contacts: dict) -> str:
    cells = []
    for name in ('none', 'collidability_safe', 'neo'):
        rate = contacts.get(name, {}).get('avoidable_collision_rate')
        cells.append(_pct(rate))
    return ' / '.join(cells) if contacts else '-'


def _laws(root: Path | None, link_base: Path | None):
    """``(cell, law, law summary)`` of each law of each summary under ``root``, sorted.

    ``cell`` is ``[<sweep>, <law>](<summary.md relative to link_base>)``; the defaults are the
    repository's ``results/sweeps`` and root.
    """
    root = REPO / 'results' / 'sweeps' if root is None else root
    link_base = REPO if link_base is None else link_base
    for summary in sorted(root.glob('*/summary.json')):
        link = Path(os.path.relpath(summary.with_suffix('.md'), link_base)).as_posix()
        for law, s in sorted(json.loads(summary.read_text())['laws'].items()):
            yield f'[{summary.parent.name}, {law}]({link})', law, s


def _is_effort(law_summary: dict) -> bool:
    """Whether a law's summary is an effort sweep's (a measure at more than one alpha factor)."""
    return any(len(curve) > 1 for curve in law_summary.get('effort_curve', {}).values())


def effort_table(root: Path | None = None, link_base: Path | None = None) -> str:
    """Markdown: each effort sweep's collision rate and median joint motion per alpha factor.

    One row per sweep, law and alpha factor; a cell is ``rate, median int |qdot| dt [rad]`` of
    that measure at that factor. The measures that do not take the gain (``none``,
    ``none_safe``) run once; they follow each sweep's rows.
    """
    names = ' | '.join(m.replace('_safe', '+filter') for m in EFFORT_MEASURES)
    rows = [
        f'| sweep, law | scenes | alpha factor | {names} |',
        '|---|---|---|' + '---|' * len(EFFORT_MEASURES),
    ]
    for cell, _, s in _laws(root, link_base):
        if not _is_effort(s):
            continue
        curves = s['effort_curve']
        factors = sorted({p['alpha_factor'] for m in EFFORT_MEASURES for p in curves.get(m, [])})
        for factor in factors:
            cells = []
            for m in EFFORT_MEASURES:
                point = next((p for p in curves.get(m, []) if p['alpha_factor'] == factor), None)
                cells.append(
                    '-'
                    if point is None
                    else f'{_pct(point["collision_rate"])}, '
                    f'{point["joint_speed_integral_median"]:.2f}'
                )
            rows.append(f'| {cell} | {s["scenes"]} | {factor:g} | ' + ' | '.join(cells) + ' |')
        once = [
            f'{m.replace("_safe", "+filter")} {_pct(c[0]["collision_rate"])}, '
            f'{c[0]["joint_speed_integral_median"]:.2f}'
            for m in ('none', 'none_safe')
            if len(c := curves.get(m, [])) == 1
        ]
        if once:
            rows.append(
                f'| {cell} | {s["scenes"]} | (no gain) | {"; ".join(once)} |'
                + ' |' * (len(EFFORT_MEASURES) - 1)
            )
    return '\n'.join(rows)


def table(root: Path | None = None, link_base: Path | None = None) -> str:
    """The Markdown table of every summary under ``root``, links relative to ``link_base``."""
    head = (
        '| arm, law | scenes | collisions: none / +filter | collidability / +filter | '
        'conventional / +filter | NEO | where none collides: collidability / +filter, '
        'conventional / +filter | runs failed in any way (a sphere, itself, the plane, a '
        'joint limit): none / collidability+filter / conventional+filter / NEO | collisions '
        'where the filter was never infeasible | '
        'avoidable collisions: none / collidability+filter / NEO | '
        "the filter's price (collidability): lost path, tracking error increase (median) | "
        'joint motion collidability/conventional (95 % CI): alone / with the filter | '
        "null-space motion, the same | torque (dynamic law), the same; the paper's claim: "
        'below 1 |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|'
    )
    rows = [head]
    for cell, law, s in _laws(root, link_base):
        if _is_effort(s):
            continue  # an effort sweep: effort_table
        m, f, p = s['measures'], s.get('filter', {}), s.get('pairs', {})
        feasible = [_feasible(k.removesuffix('_safe'), v) for k, v in sorted(f.items())]
        price = f.get('collidability_safe', {}).get('price', {})
        rows.append(
            f'| {cell} | {s["scenes"]} | '
            + ' | '.join(f'{_rate(m, k)} / {_rate(m, k + "_safe")}' for k in MEASURES)
            + f' | {_rate(m, "neo")} | {_where_none_collides(m)} | {_failed(m)} '
            f'| {", ".join(feasible) or "-"} '
            f'| {_avoidable(s.get("contacts", {}))} | {_price(price)} | '
            + ' | '.join(_alone_and_filtered(p, metric) for metric in _RATIOS[:2])
            + f' | {_torque(p) if law == "dynamic" else "- / -"} |'
        )
    return '\n'.join(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        '--link-base',
        type=Path,
        default=REPO,
        help='directory the summary links are relative to (default: the repository root)',
    )
    parser.add_argument(
        '--effort', action='store_true', help="the effort sweeps' table instead of the headline"
    )
    args = parser.parse_args(argv)
    make = effort_table if args.effort else table
    print(make(link_base=args.link_base.resolve()))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
