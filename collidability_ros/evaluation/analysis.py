"""Statistics of a sweep's ``results.csv``: the paper's claims as paired comparisons.

Per law (one sweep file is one arm), with the runs at ``alpha_factor`` 1 unless stated:

- collision rate per measure, overall and among the scenes where 'none' collides;
- failures of every kind (:func:`failures`): an obstacle hit, a self-collision, a link through
  the keep-out plane, a joint past its position limit; a run with any of them failed, whatever
  its bounds did;
- bound violations: runs whose commanded joint speed (or torque) ratio exceeds 1;
- paired ratios collidability / conventional (and collidability_smooth / collidability) of
  the null-space motion, the joint motion and the torque integral: median with a bootstrap
  95 % interval (percentile method, numpy only) and the share of scenes where the numerator is
  lower;
- the extra effort over 'none' of the same scene and law (``int |tau| - int |tau_none|``);
- tracking error and task-scale events (runs whose primary task had to be scaled down);
- collision rate against effort per measure over the sweep's ``alpha_factors``;
- with the safety filter (``*_safe`` labels): the runs where it acted and where it reported
  infeasible, the collisions in runs it never reported infeasible (0 is its invariant), and its
  price against the same measure without it (paired): share of runs that lose the path
  (:func:`lost_path`), the increase of the tracking error, the joint-motion ratio;
- NEO (``neo``): the share of runs with a failed QP and the collisions in the others;
- where the spheres hit, when ``contacts.csv`` is there (:mod:`.contacts`): per measure, the
  collided runs whose every contact was outrun (no command within the speed bounds could have
  kept that object clear from the tick before: the fixed base, the shoulder) and the rate of
  collisions with at least one contact the arm could have outrun (the avoidable ones).

:func:`write_report` writes ``summary.json`` (``provenance``: the sweep file, seed and commits,
repository-relative; ``laws``: the summary per law), ``summary.md`` and the PNG figures.
"""

from __future__ import annotations

import ast
from collections import defaultdict
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .contacts import CONTACTS_FILE
from .runner import KEY_COLUMNS, MANIFEST_FILE, RESULTS_FILE, read_rows, source_version
from .scenes import MEASURE_VARIANTS

__all__ = [
    'RATIO_METRICS',
    'PAIRS',
    'LOST_PATH_FRACTION',
    'SAFETY_COLUMNS',
    'lost_path',
    'FAILURE_KINDS',
    'LIMIT_TOLERANCE_RAD',
    'failures',
    'REDRAW_REASONS',
    'bootstrap_median',
    'paired_ratio',
    'load_results',
    'load_contacts',
    'summarise',
    'format_markdown',
    'write_report',
    'provenance',
    'summary_document',
]

RATIO_METRICS = ('nullspace_speed_integral', 'joint_speed_integral', 'torque_norm_integral')
PAIRS = (
    ('collidability', 'conventional'),
    ('collidability_smooth', 'collidability'),
    ('collidability_safe', 'conventional_safe'),
    ('collidability_smooth_safe', 'collidability_safe'),
)
# A run loses the path when its largest tracking error exceeds this share of the path length.
LOST_PATH_FRACTION = 0.1
# Columns of the safety filter's counts (``core.simulation.metrics.RunMetrics``; absent in older
# sweeps).
SAFETY_COLUMNS = ('safety_active_ticks', 'safety_infeasible_ticks')
# The kinds of failure of a run (:func:`failures`).
FAILURE_KINDS = ('obstacle', 'self', 'plane', 'joint_limit')
# A joint past its position limit by more than this counts as crossing it [rad].
LIMIT_TOLERANCE_RAD = 1e-6
# Why a start draw was redrawn (columns ``redraws_<reason>``, see :mod:`.scenes`).
REDRAW_REASONS = ('singular', 'limit', 'collision')
# A ratio of a commanded bound above this counts as a violation (round-off allowed).
_VIOLATION = 1.0 + 1e-9


def bootstrap_median(
    values: np.ndarray, resamples: int = 2000, level: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """Median of ``values`` and its bootstrap percentile interval at ``level``.

    Returns (median, low, high); NaNs for an empty sample.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    rng = np.random.default_rng(seed)
    medians = np.median(x[rng.integers(0, x.size, (resamples, x.size))], axis=1)
    tail = 100.0 * (1.0 - level) / 2.0
    low, high = np.percentile(medians, [tail, 100.0 - tail])
    return (float(np.median(x)), float(low), float(high))


def paired_ratio(numerator: np.ndarray, denominator: np.ndarray, seed: int = 0) -> dict:
    """Median ratio with its 95 % interval, share of pairs with a lower numerator, count."""
    a, b = np.asarray(numerator, float), np.asarray(denominator, float)
    valid = np.isfinite(a) & np.isfinite(b) & (b > 0.0)
    ratio = a[valid] / b[valid]
    median, low, high = bootstrap_median(ratio, seed=seed)
    return {
        'median': median,
        'ci95': [low, high],
        'share_lower': float(np.mean(a[valid] < b[valid])) if valid.any() else math.nan,
        'n': int(valid.sum()),
    }


def _number(text: str) -> float:
    if text in ('True', 'False'):
        return float(text == 'True')
    try:
        return float(text)
    except ValueError:
        return math.nan


def load_results(out: Path) -> dict[tuple[str, str, str, float], dict[str, Any]]:
    """Rows of ``out/results.csv`` keyed by (scene, law, measure, factor), numbers parsed."""
    table = {}
    for row in read_rows(Path(out) / RESULTS_FILE):
        key = (row['scene'], row['law'], row['measure'], float(row['alpha_factor']))
        parsed: dict[str, Any] = {k: _number(v) for k, v in row.items() if k not in KEY_COLUMNS}
        parsed['status'], parsed['error'] = row.get('status', ''), row.get('error', '')
        table[key] = parsed
    return table


def _smallest(text: str) -> float:
    """A clearance as contacts.csv holds it [m].

    A number, or the smallest value of a per-sphere ``((name, value), ...)`` (the first
    files wrote the metric as it is).
    """
    if text.startswith('('):
        values = [v for _, v in ast.literal_eval(text)]
        return min(values) if values else math.nan
    return _number(text)


def load_contacts(out: Path) -> dict[tuple[str, str, str, float], list[dict[str, Any]]] | None:
    """Rows of ``out/contacts.csv`` grouped by run key, numbers parsed; None without the file."""
    path = Path(out) / CONTACTS_FILE
    if not path.is_file():
        return None
    grouped: dict[tuple[str, str, str, float], list[dict[str, Any]]] = defaultdict(list)
    for row in read_rows(path):
        key = (row['scene'], row['law'], row['measure'], float(row['alpha_factor']))
        parsed = {k: _number(v) for k, v in row.items() if k not in KEY_COLUMNS}
        parsed['object'], parsed['link'] = row['object'], row['link']
        parsed['run_min_clearance_m'] = _smallest(row['run_min_clearance_m'])
        grouped[key].append(parsed)
    return dict(grouped)


def _contact_summary(runs: dict[str, dict], contacts: dict, law: str, m: str) -> dict[str, Any]:
    """Where the collided runs of measure ``m`` (scene -> row, factor 1) were hit."""
    collided = [s for s, r in runs.items() if r['collided'] == 1.0]
    resolved = [s for s in collided if (s, law, m, 1.0) in contacts]
    outrun_only = avoidable = unlocated = 0
    links: dict[str, int] = defaultdict(int)
    mismatch = 0.0
    for s in resolved:
        found = [c for c in contacts[(s, law, m, 1.0)] if c['object']]
        rerun = contacts[(s, law, m, 1.0)][0]['run_min_clearance_m']
        gap = abs(rerun - runs[s]['min_clearance_after_start_m'])
        mismatch = max(mismatch, gap) if math.isfinite(gap) else math.inf
        if not found:
            unlocated += 1
            continue
        for link in {c['link'] for c in found}:
            links[link] += 1
        if all(c['retreat_margin_m_s'] < 0.0 for c in found):
            outrun_only += 1
        else:
            avoidable += 1
    complete = len(resolved) == len(collided)
    return {
        'collided_runs': len(collided),
        'located_runs': len(resolved),
        'outrun_only_runs': outrun_only,
        'avoidable_runs': avoidable,
        'unlocated_runs': unlocated,
        'avoidable_collision_rate': (avoidable + unlocated) / len(runs)
        if complete and runs
        else math.nan,
        'links_hit': dict(sorted(links.items(), key=lambda kv: (-kv[1], kv[0]))),
        'rerun_clearance_mismatch_m_max': mismatch,
    }


def lost_path(row: dict[str, Any]) -> bool:
    """The run lost the path: max tracking error > LOST_PATH_FRACTION x the path length."""
    error, length = row.get('max_tracking_error_m', math.nan), row.get('path_length_m', math.nan)
    return bool(error > LOST_PATH_FRACTION * length)


def failures(row: dict[str, Any]) -> dict[str, bool]:
    """The failures of a run, by kind (:data:`FAILURE_KINDS`), from the judged columns.

    ``obstacle``: a link touched a sphere (``collided``); ``self``: two links touched
    (``self_collided``); ``plane``: a link went through the keep-out plane
    (``min_plane_clearance_m`` < 0); ``joint_limit``: a joint passed its position limit by more
    than :data:`LIMIT_TOLERANCE_RAD` (``max_joint_limit_excess_rad``). A column the sweep does
    not have (an older sweep; no plane in the scene) counts as no failure of that kind.
    """
    return {
        'obstacle': row.get('collided') == 1.0,
        'self': row.get('self_collided') == 1.0,
        'plane': bool(row.get('min_plane_clearance_m', math.nan) < 0.0),
        'joint_limit': bool(row.get('max_joint_limit_excess_rad', math.nan) > LIMIT_TOLERANCE_RAD),
    }


def _failure_counts(runs: list[dict]) -> dict[str, int]:
    """Runs with each kind of failure and with any (``any``)."""
    kinds = [failures(r) for r in runs]
    counts = {k: int(sum(f[k] for f in kinds)) for k in FAILURE_KINDS}
    counts['any'] = int(sum(any(f.values()) for f in kinds))
    return counts


def _has(runs: list[dict], column: str) -> bool:
    """Every run has a finite value of ``column`` (a column older sweeps lack)."""
    return bool(runs) and all(np.isfinite(r.get(column, math.nan)) for r in runs)


def _filter_summary(at1: dict, scenes: list, label: str) -> dict[str, Any]:
    """The safety filter's record on the ``label`` runs and its price.

    The price is against the same measure without the filter, on the same scenes (paired).
    """
    runs = [at1[(s, label)] for s in scenes if (s, label) in at1]
    out: dict[str, Any] = {'runs': len(runs)}
    if _has(runs, 'safety_infeasible_ticks'):
        feasible = [r for r in runs if r['safety_infeasible_ticks'] == 0]
        out['feasible_runs'] = len(feasible)
        out['collisions_in_feasible_runs'] = int(sum(r['collided'] == 1.0 for r in feasible))
        out['failures_in_feasible_runs'] = _failure_counts(feasible)
        out['infeasible_share'] = 1.0 - len(feasible) / len(runs)
    if _has(runs, 'safety_active_ticks'):
        out['active_share'] = float(np.mean([r['safety_active_ticks'] > 0 for r in runs]))
    base = label[: -len('_safe')]
    common = [s for s in scenes if (s, label) in at1 and (s, base) in at1]
    if common:
        safe = [at1[(s, label)] for s in common]
        plain = [at1[(s, base)] for s in common]
        increase = [
            a['max_tracking_error_m'] - b['max_tracking_error_m']
            for a, b in zip(safe, plain, strict=True)
        ]
        out['price'] = {
            'against': base,
            'scenes': len(common),
            'lost_path_share': float(np.mean([lost_path(r) for r in safe])),
            'lost_path_share_without': float(np.mean([lost_path(r) for r in plain])),
            'tracking_error_increase_m_median': _median(increase),
            'tracking_error_increase_m_max': _max(increase),
            **{
                f'{metric}_ratio': paired_ratio(
                    np.array([r[metric] for r in safe]), np.array([r[metric] for r in plain])
                )
                for metric in ('joint_speed_integral', 'nullspace_speed_integral')
            },
        }
    return out


def _law_summary(table: dict, law: str, contacts: dict | None = None) -> dict[str, Any]:
    rows = {k: v for k, v in table.items() if k[1] == law and v['status'] == 'ok'}
    errors = sum(1 for k, v in table.items() if k[1] == law and v['status'] != 'ok')
    measures = sorted({k[2] for k in rows})
    factors = sorted({k[3] for k in rows})
    scenes = sorted({k[0] for k in rows}, key=int)
    at1 = {(k[0], k[2]): v for k, v in rows.items() if k[3] == 1.0}
    none_collides = {s for s in scenes if at1.get((s, 'none'), {}).get('collided') == 1.0}
    summary: dict[str, Any] = {
        'scenes': len(scenes),
        'failed_runs': errors,
        'none_collision_share': len(none_collides) / len(scenes) if scenes else math.nan,
        'redraw_share': _redraw_share(rows),
        'redraw_share_by_reason': {
            reason: _redraw_share(rows, f'redraws_{reason}') for reason in REDRAW_REASONS
        },
        'measures': {},
        'pairs': {},
        'filter': {},
        'effort_curve': {},
    }
    if contacts is not None:
        summary['contacts'] = {}
    speed_key = 'max_joint_speed_ratio'
    torque_key = 'max_joint_torque_ratio'
    for m in measures:
        runs = [at1[(s, m)] for s in scenes if (s, m) in at1]
        collided = np.array([r['collided'] for r in runs])
        among = [at1[(s, m)]['collided'] for s in none_collides if (s, m) in at1]
        extra = [
            at1[(s, m)]['torque_norm_integral'] - at1[(s, 'none')]['torque_norm_integral']
            for s in scenes
            if (s, m) in at1 and (s, 'none') in at1
        ]
        summary['measures'][m] = {
            'runs': len(runs),
            'collision_rate': float(collided.mean()) if runs else math.nan,
            'collision_rate_where_none_collides': float(np.mean(among)) if among else math.nan,
            'failures': _failure_counts(runs),
            'failure_rate': _failure_counts(runs)['any'] / len(runs) if runs else math.nan,
            'speed_violations': int(sum(r[speed_key] > _VIOLATION for r in runs)),
            'torque_violations': int(sum(r[torque_key] > _VIOLATION for r in runs)),
            'tracking_error_m_median': _median([r['max_tracking_error_m'] for r in runs]),
            'tracking_error_m_max': _max([r['max_tracking_error_m'] for r in runs]),
            'task_scaled_share': float(np.mean([r['min_task_scale'] < 1.0 for r in runs]))
            if runs
            else math.nan,
            'torque_extra_over_none_median': _median(extra),
            'max_command_jump_median': _median([r.get('max_command_jump') for r in runs]),
            'min_clearance_after_start_m_median': _median(
                [r.get('min_clearance_after_start_m') for r in runs]
            ),
            'joint_speed_integral_median': _median([r['joint_speed_integral'] for r in runs]),
            'nullspace_speed_integral_median': _median(
                [r['nullspace_speed_integral'] for r in runs]
            ),
            'lost_path_share': float(np.mean([lost_path(r) for r in runs])) if runs else math.nan,
        }
        if MEASURE_VARIANTS.get(m) is not None and MEASURE_VARIANTS[m].peer == 'neo':
            if _has(runs, 'neo_qp_failed_ticks'):
                clean = [r for r in runs if r['neo_qp_failed_ticks'] == 0]
                summary['measures'][m].update(
                    qp_failed_share=1.0 - len(clean) / len(runs),
                    collisions_in_runs_without_qp_failure=int(
                        sum(r['collided'] == 1.0 for r in clean)
                    ),
                )
        if MEASURE_VARIANTS.get(m) is not None and MEASURE_VARIANTS[m].safe:
            summary['filter'][m] = _filter_summary(at1, scenes, m)
        if contacts is not None:
            by_scene = {s: at1[(s, m)] for s in scenes if (s, m) in at1}
            summary['contacts'][m] = _contact_summary(by_scene, contacts, law, m)
    for num, den in PAIRS:
        if num not in measures or den not in measures:
            continue
        common = [s for s in scenes if (s, num) in at1 and (s, den) in at1]
        summary['pairs'][f'{num}/{den}'] = {
            metric: paired_ratio(
                np.array([at1[(s, num)][metric] for s in common]),
                np.array([at1[(s, den)][metric] for s in common]),
            )
            for metric in RATIO_METRICS
        }
    for m in measures:
        curve = []
        for f in factors:
            runs = [v for k, v in rows.items() if k[2] == m and k[3] == f]
            if runs:
                curve.append(
                    {
                        'alpha_factor': f,
                        'collision_rate': float(np.mean([r['collided'] for r in runs])),
                        'torque_norm_integral_median': _median(
                            [r['torque_norm_integral'] for r in runs]
                        ),
                        'nullspace_speed_integral_median': _median(
                            [r['nullspace_speed_integral'] for r in runs]
                        ),
                        'joint_speed_integral_median': _median(
                            [r['joint_speed_integral'] for r in runs]
                        ),
                    }
                )
        summary['effort_curve'][m] = curve
    return summary


def _redraw_share(rows: dict, column: str = 'redraws') -> float:
    """Share of all draws rejected at the start (redrawn), over all scenes of the law.

    ``column``: ``redraws`` (every reason) or ``redraws_<reason>`` (that reason's part of it).
    """
    per_scene = {
        k[0]: (v.get('redraws', math.nan), v.get(column, math.nan)) for k, v in rows.items()
    }
    pairs = np.array([p for p in per_scene.values() if np.isfinite(p[0]) and np.isfinite(p[1])])
    if pairs.size == 0:
        return math.nan
    return float(pairs[:, 1].sum() / (pairs[:, 0].sum() + len(pairs)))


def _median(values) -> float:
    x = np.array([v for v in values if v is not None], dtype=float)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else math.nan


def _max(values) -> float:
    x = np.array(values, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.max(x)) if x.size else math.nan


def summarise(out: Path) -> dict[str, Any]:
    """The summary of a sweep directory, per law."""
    table = load_results(out)
    contacts = load_contacts(out)
    laws = sorted({k[1] for k in table})
    return {law: _law_summary(table, law, contacts) for law in laws}


def _kinds(counts: dict[str, int]) -> str:
    """Runs that self-collided / crossed the plane / crossed a joint limit."""
    return ' / '.join(str(counts[k]) for k in ('self', 'plane', 'joint_limit'))


def _cell(value: float, fmt: str = '.3g') -> str:
    return '-' if value is None or not np.isfinite(value) else format(value, fmt)


def format_markdown(summary: dict[str, Any]) -> str:
    """The summary as Markdown: one measures table and one paired-ratio table per law."""
    lines = []
    for law, s in summary.items():
        lines += [
            f'### {law} law: {s["scenes"]} scenes',
            '',
            f'Scenes where the arm collides without avoidance (none): '
            f'{_cell(100 * s["none_collision_share"], ".1f")} %; start draws redrawn: '
            f'{_cell(100 * s["redraw_share"], ".1f")} % ('
            + ', '.join(
                f'{reason} {_cell(100 * share, ".1f")} %'
                for reason, share in s.get('redraw_share_by_reason', {}).items()
            )
            + f'); failed runs: {s["failed_runs"]}.',
            '',
            '| measure | runs | collision rate | where none collides | any failure '
            '| self / plane / joint limit | speed / torque violations '
            '| tracking error median / max [m] | lost path | task scaled '
            '| joint motion median [rad] | extra torque over none [N m s] '
            '| max command jump (median) |',
            '|---|---|---|---|---|---|---|---|---|---|---|---|---|',
        ]
        for m, r in s['measures'].items():
            lines.append(
                f'| {m} | {r["runs"]} | {_cell(100 * r["collision_rate"], ".1f")} % '
                f'| {_cell(100 * r["collision_rate_where_none_collides"], ".1f")} % '
                f'| {_cell(100 * r["failure_rate"], ".1f")} % '
                f'| {_kinds(r["failures"])} '
                f'| {r["speed_violations"]} / {r["torque_violations"]} '
                f'| {_cell(r["tracking_error_m_median"])} / {_cell(r["tracking_error_m_max"])} '
                f'| {_cell(100 * r.get("lost_path_share", math.nan), ".1f")} % '
                f'| {_cell(100 * r["task_scaled_share"], ".1f")} % '
                f'| {_cell(r.get("joint_speed_integral_median", math.nan))} '
                f'| {_cell(r["torque_extra_over_none_median"])} '
                f'| {_cell(r["max_command_jump_median"])} |'
            )
        for m, r in s['measures'].items():
            if 'qp_failed_share' in r:
                lines += [
                    '',
                    f'{m}: QP failed (arm halted) in {_cell(100 * r["qp_failed_share"], ".1f")} % '
                    f'of the runs; {r["collisions_in_runs_without_qp_failure"]} collisions in '
                    'the runs without a failure.',
                ]
        if s.get('filter'):
            lines += [
                '',
                f'Safety filter (lost path: largest tracking error above '
                f'{100 * LOST_PATH_FRACTION:g} % of the path length; price against the same '
                'measure without the filter, same scenes):',
                '',
                '| measure | runs | filter active | infeasible | collisions in runs never '
                'infeasible | self / plane / joint limit there | lost path (without filter) '
                '| tracking error increase median / max [m] | joint motion ratio to without '
                '(median, 95 % CI) |',
                '|---|---|---|---|---|---|---|---|---|',
            ]
            for m, f in s['filter'].items():
                price = f.get('price', {})
                ratio = price.get('joint_speed_integral_ratio', {})
                ci = ratio.get('ci95', [math.nan, math.nan])
                feasible = (
                    f'{f["collisions_in_feasible_runs"]} of {f["feasible_runs"]}'
                    if 'feasible_runs' in f
                    else '-'
                )
                lines.append(
                    f'| {m} | {f["runs"]} '
                    f'| {_cell(100 * f.get("active_share", math.nan), ".1f")} % '
                    f'| {_cell(100 * f.get("infeasible_share", math.nan), ".1f")} % '
                    f'| {feasible} '
                    f'| {_kinds(f["failures_in_feasible_runs"]) if "feasible_runs" in f else "-"} '
                    f'| {_cell(100 * price.get("lost_path_share", math.nan), ".1f")} % '
                    f'({_cell(100 * price.get("lost_path_share_without", math.nan), ".1f")} %) '
                    f'| {_cell(price.get("tracking_error_increase_m_median", math.nan))} / '
                    f'{_cell(price.get("tracking_error_increase_m_max", math.nan))} '
                    f'| {_cell(ratio.get("median", math.nan))} [{_cell(ci[0])}, {_cell(ci[1])}] |'
                )
        if s.get('contacts'):
            lines += [
                '',
                'Where the spheres hit (contacts.csv: the collided runs simulated again; outrun: '
                'at the tick before the contact no command within the speed bounds could keep '
                'that object clear):',
                '',
                '| measure | collided runs | located | outrun only | avoidable | avoidable '
                'collision rate | links hit (runs) |',
                '|---|---|---|---|---|---|---|',
            ]
            for m, c in s['contacts'].items():
                hit = ', '.join(f'{k} {v}' for k, v in list(c['links_hit'].items())[:6])
                lines.append(
                    f'| {m} | {c["collided_runs"]} | {c["located_runs"]} '
                    f'| {c["outrun_only_runs"]} | {c["avoidable_runs"] + c["unlocated_runs"]} '
                    f'| {_cell(100 * c["avoidable_collision_rate"], ".1f")} % | {hit or "-"} |'
                )
        if s['pairs']:
            lines += [
                '',
                '| ratio (median, 95 % CI, share lower, n) | ' + ' | '.join(RATIO_METRICS) + ' |',
                '|---|' + '---|' * len(RATIO_METRICS),
            ]
            for pair, metrics in s['pairs'].items():
                cells = []
                for metric in RATIO_METRICS:
                    r = metrics[metric]
                    cells.append(
                        f'{_cell(r["median"])} [{_cell(r["ci95"][0])}, {_cell(r["ci95"][1])}], '
                        f'{_cell(100 * r["share_lower"], ".0f")} %, {r["n"]}'
                    )
                lines.append(f'| {pair} | ' + ' | '.join(cells) + ' |')
        lines.append('')
    return '\n'.join(lines)


def _figures(table: dict, summary: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    written = []
    for law, s in summary.items():
        at1 = defaultdict(dict)
        for (scene, lw, m, f), v in table.items():
            if lw == law and f == 1.0 and v['status'] == 'ok':
                at1[m][scene] = v
        if 'collidability' in at1 and 'conventional' in at1:
            common = sorted(set(at1['collidability']) & set(at1['conventional']), key=int)
            fig, axes = plt.subplots(1, len(RATIO_METRICS), figsize=(4 * len(RATIO_METRICS), 4))
            for ax, metric in zip(axes, RATIO_METRICS, strict=True):
                x = np.array([at1['conventional'][c][metric] for c in common])
                y = np.array([at1['collidability'][c][metric] for c in common])
                ax.scatter(x, y, s=8, alpha=0.6)
                both = np.concatenate([x, y])
                both = both[np.isfinite(both)]
                if both.size and np.all(both > 0.0):
                    # Effort spans decades (kinematic-law torque: command jumps): log axes.
                    ax.set(xscale='log', yscale='log')
                    low, top = both.min(), both.max()
                else:
                    low, top = 0.0, both.max() if both.size else 1.0
                ax.plot([low, top], [low, top], 'k--', lw=0.8)
                ax.set(xlabel=f'conventional {metric}', ylabel='collidability', title=metric)
            fig.suptitle(f'{law} law: paired runs (one dot per scene)')
            fig.tight_layout()
            written.append(out / f'paired_scatter_{law}.png')
            fig.savefig(written[-1], dpi=100)
            plt.close(fig)
            fig, ax = plt.subplots(figsize=(6, 4))
            for metric in RATIO_METRICS:
                x = np.array([at1['conventional'][c][metric] for c in common])
                y = np.array([at1['collidability'][c][metric] for c in common])
                ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
                if ok.any():
                    log_ratio = np.log10(y[ok] / x[ok])
                    bins = 30 if np.ptp(log_ratio) > 1e-12 else 1  # one bin for equal ratios
                    ax.hist(log_ratio, bins=bins, histtype='step', label=metric)
            ax.axvline(0.0, color='k', lw=0.8)
            ax.set(xlabel='log10(collidability / conventional)', ylabel='scenes')
            ax.legend(fontsize=7)
            ax.set_title(f'{law} law: paired ratios')
            fig.tight_layout()
            written.append(out / f'ratios_{law}.png')
            fig.savefig(written[-1], dpi=100)
            plt.close(fig)
        # Effort of the law: joint motion for the kinematic law (its torque is the plant's
        # inverse dynamics of the velocity command), torque for the dynamic law.
        if law == 'kinematic':
            effort, label = 'joint_speed_integral_median', 'median int |qdot| dt [rad]'
        else:
            effort, label = 'torque_norm_integral_median', 'median int |tau| dt [N m s]'
        fig, ax = plt.subplots(figsize=(6, 4))
        for m, curve in s['effort_curve'].items():
            if curve:
                ax.plot(
                    [c[effort] for c in curve],
                    [100 * c['collision_rate'] for c in curve],
                    'o-',
                    label=m,
                )
        ax.set(xlabel=label, ylabel='collision rate [%]')
        ax.legend(fontsize=7)
        ax.set_title(f'{law} law: collision rate against effort (alpha factors)')
        fig.tight_layout()
        written.append(out / f'collision_vs_effort_{law}.png')
        fig.savefig(written[-1], dpi=100)
        plt.close(fig)
    return written


def _jsonable(value: Any) -> Any:
    """NaN and infinities as null (strict JSON)."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def provenance(out: Path) -> dict[str, Any]:
    """Where a summary comes from.

    The sweep (``sweep.json``: its file, seed, base files and the commits that ran it, all
    repository-relative), the results file and the commit of the analysis.
    """
    out = Path(out)
    manifest_path = out / MANIFEST_FILE
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    return {
        'sweep_file': manifest.get('sweep_file'),
        'seed': manifest.get('seed'),
        'base_files': manifest.get('base_files'),
        'run_commits': manifest.get('commits'),
        'results_file': RESULTS_FILE,
        'results_rows': len(read_rows(out / RESULTS_FILE)),
        'analysis': source_version(),
    }


def summary_document(out: Path) -> dict[str, Any]:
    """What ``summary.json`` holds: ``provenance`` and the analysis per law, ``laws``.

    Strict JSON: NaN as null.
    """
    return {'provenance': provenance(out), 'laws': _jsonable(summarise(out))}


def write_report(out: Path, figures: bool = True) -> dict[str, Any]:
    """Write ``summary.json``, ``summary.md`` and the figures into ``out``; return the summary.

    ``summary.json`` is :func:`summary_document` (the per-law summary under ``laws``); the
    returned summary is the per-law one (:func:`summarise`).
    """
    out = Path(out)
    table = load_results(out)
    contacts = load_contacts(out)
    summary = {law: _law_summary(table, law, contacts) for law in sorted({k[1] for k in table})}
    document = {'provenance': provenance(out), 'laws': _jsonable(summary)}
    (out / 'summary.json').write_text(json.dumps(document, indent=2) + '\n')
    source = document['provenance']
    commits = ', '.join(
        f'{c.get("commit") or "?"}' + (' (modified)' if c.get('modified') else '')
        for c in source.get('run_commits') or []
    )
    header = (
        f'Sweep `{source["sweep_file"]}`, seed {source["seed"]}: {source["results_rows"]} runs '
        f'in `{RESULTS_FILE}`, run at {commits or "?"}; analysed at '
        f'{source["analysis"]["commit"] or "?"}.\n\n'
    )
    (out / 'summary.md').write_text(header + format_markdown(summary) + '\n')
    if figures and summary:
        _figures(table, summary, out)
    return summary
