"""``collidability_report RUN.mcap [--compare OTHER.mcap] --out DIR``: figures and metrics.

Rebuilds the run's :class:`~collidability_ros.core.simulation.run_result.RunResult` from the
recording (:func:`~collidability_ros.recording.rebuild.run_result_from_recording`) and writes what
``collidability_sim`` writes for an in-process run: the figures of
:func:`~collidability_ros.plots.write_figures` and ``metrics.json``
(:func:`~collidability_ros.core.simulation.metrics.compute_metrics`). With ``--compare``, the
other run's files go to ``DIR/<label>/``, the norm comparisons to ``DIR`` and a side-by-side
metrics table to ``DIR/comparison.md`` (also printed).

An unfinished recording (killed recorder) is read up to its last complete chunk, with a warning
saying how much was recovered. A file that is not MCAP, has unknown schemas or lacks what a
report needs gives one error line naming the file and the problem, and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
import warnings

from collidability_ros.core.exceptions import CollidabilityError
from collidability_ros.core.simulation.metrics import RunMetrics, compute_metrics
from collidability_ros.core.simulation.run_result import RunResult

__all__ = ['main', 'comparison_table', 'write_report']

PROG = 'collidability_report'
EXIT_ERROR = 2


class _Progress:
    """``reading FILE: NN%`` on stderr (in place on a terminal, else every 25 %)."""

    def __init__(self, path: Path, enabled: bool):
        self.path, self.enabled = path, enabled
        self.tty = sys.stderr.isatty()
        self.shown = -1

    def __call__(self, fraction: float) -> None:
        if not self.enabled:
            return
        pct = int(fraction * 100)
        step = 1 if self.tty else 25
        if pct // step == self.shown // step and pct < 100:
            return
        if pct == self.shown:
            return
        self.shown = pct
        end = '\r' if self.tty and pct < 100 else '\n'
        print(f'reading {self.path.name}: {pct:3d}%', end=end, file=sys.stderr, flush=True)


def _rebuild(path: Path, progress: bool) -> RunResult:
    from collidability_ros.recording.rebuild import run_result_from_recording

    def recovered(info) -> None:
        print(f'{PROG}: warning: {info}', file=sys.stderr, flush=True)

    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        return run_result_from_recording(path, _Progress(path, progress), on_recovery=recovered)


def write_report(
    result: RunResult, out_dir: Path, *, figures: bool = True, animation: bool = True
) -> tuple[list[Path], RunMetrics]:
    """What ``collidability_sim`` writes for one run, into ``out_dir``.

    ``metrics.json``, ``timeseries.npz``, the figures and ``animation.gif``. Returns the files
    written and the run's metrics (those of ``metrics.json``), so callers need not recompute them.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    metrics = compute_metrics(result)
    metrics_json = out_dir / 'metrics.json'
    metrics_json.write_text(json.dumps(metrics.as_dict(), indent=2) + '\n')
    result.save(out_dir / 'timeseries.npz')
    paths = [metrics_json, out_dir / 'timeseries.npz']
    if figures:
        from collidability_ros.plots import write_figures

        paths += write_figures(result, out_dir)
    if animation:
        from collidability_ros.plots import write_animation

        paths.append(write_animation(result, out_dir / 'animation.gif'))
    return paths, metrics


def _fmt(value) -> str:
    if value is None:
        return ''
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    return f'{value:.6g}'


# Safety first (robot geometry, limits, plant clamps), then the rest in RunMetrics' order.
SAFETY_METRICS = (
    'collided',
    'min_clearance_m',
    'min_ellipsoid_clearance_m',
    'self_collided',
    'min_self_clearance_m',
    'min_plane_clearance_m',
    'max_joint_limit_excess_rad',
    'plant_clamp_steps',
)


def _ratio(a, b) -> str:
    """``b / a`` for two finite numbers with a != 0, else ''."""
    if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None:
        return ''
    if not (math.isfinite(a) and math.isfinite(b)) or a == 0.0:
        return ''
    return _fmt(b / a)


def comparison_table(metrics: dict[str, RunMetrics]) -> str:
    """Markdown table: one row per metric, one column per run (plus B - A and B / A for two).

    Safety metrics come first. Metrics one run lacks (e.g. the per-obstacle minima of
    different scenes) are left blank.
    """
    labels = list(metrics)
    rows = {label: m.as_dict() for label, m in metrics.items()}
    keys: list[str] = []
    for label in labels:
        keys += [k for k in rows[label] if k not in keys]
    keys = [k for k in SAFETY_METRICS if k in keys] + [k for k in keys if k not in SAFETY_METRICS]
    two = len(labels) == 2
    extra = [f'{labels[1]} - {labels[0]}', f'{labels[1]} / {labels[0]}'] if two else []
    header = ['metric', *labels, *extra]
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for key in keys:
        values = [rows[label].get(key) for label in labels]
        cells = [key] + [_fmt(v) for v in values]
        if two:
            a, b = values
            numbers = not (isinstance(a, bool) or a is None or b is None)
            cells.append(_fmt(b - a) if numbers else '')
            cells.append(_ratio(a, b))
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def _labels(a: Path, b: Path) -> tuple[str, str]:
    if a.stem != b.stem:
        return a.stem, b.stem
    return f'{a.parent.name or "a"}_{a.stem}', f'{b.parent.name or "b"}_{b.stem}'


def main(argv: list[str] | None = None) -> int:
    """Run the report; exit status 0, or 2 with one error line."""
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('run', type=Path, help='recording (.mcap) of the run')
    parser.add_argument('--compare', type=Path, help='second recording to compare with')
    parser.add_argument('--out', type=Path, required=True, help='output directory')
    parser.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    parser.add_argument('--no-animation', action='store_true', help='skip the GIF animation')
    parser.add_argument('--quiet', action='store_true', help='no progress output')
    args = parser.parse_args(argv)
    current = args.run
    try:
        result = _rebuild(current, not args.quiet)
        options = {'figures': not args.no_figures, 'animation': not args.no_animation}
        written, metrics = write_report(result, args.out, **options)
        if args.compare is not None:
            current = args.compare
            other = _rebuild(current, not args.quiet)
            label_a, label_b = _labels(args.run, args.compare)
            other_written, other_metrics = write_report(other, args.out / label_b, **options)
            written += other_written
            if options['figures']:
                from collidability_ros.plots import write_comparison

                written += write_comparison({label_a: result, label_b: other}, args.out)
            table = comparison_table({label_a: metrics, label_b: other_metrics})
            (args.out / 'comparison.md').write_text(table)
            written.append(args.out / 'comparison.md')
            print(table, end='')
    except CollidabilityError as err:
        text = str(err)
        if str(current) not in text:
            text = f'{current}: {text}'
        print(f'{PROG}: error: {text}', file=sys.stderr)
        return EXIT_ERROR
    except OSError as err:
        print(f'{PROG}: error: {err.filename or current}: {err.strerror}', file=sys.stderr)
        return EXIT_ERROR
    if not args.quiet:
        print(f'wrote {len(written)} files to {args.out}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
