"""Sweep statistics on synthetic results with known answers."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from collidability_ros.evaluation.analysis import (
    bootstrap_median,
    format_markdown,
    paired_ratio,
    summarise,
    write_report,
)
from collidability_ros.evaluation.runner import RESULTS_FILE


def test_bootstrap_interval_covers_a_known_median_and_shrinks_with_n():
    rng = np.random.default_rng(0)
    true_median = 1.2  # of a log-normal with mu = log(1.2)
    widths = []
    for n in (100, 2000):
        x = np.exp(rng.normal(np.log(true_median), 0.5, n))
        median, low, high = bootstrap_median(x)
        assert low <= true_median <= high
        assert low <= median <= high
        widths.append(high - low)
    assert widths[1] < 0.5 * widths[0]


def test_bootstrap_of_constant_data_is_degenerate_and_of_empty_data_nan():
    assert bootstrap_median(np.full(7, 3.5)) == (3.5, 3.5, 3.5)
    assert all(np.isnan(v) for v in bootstrap_median(np.array([np.nan])))


def test_paired_ratio_counts_lower_pairs_and_skips_zero_denominators():
    a = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    b = np.array([2.0, 1.0, 6.0, 0.0, 10.0])
    r = paired_ratio(a, b)
    assert r['n'] == 4
    assert r['share_lower'] == pytest.approx(3 / 4)
    assert r['median'] == pytest.approx(0.5)


def write_results(path, rows):
    columns = sorted({k for r in rows for k in r})
    with (path / RESULTS_FILE).open('w', newline='') as f:
        writer = csv.DictWriter(f, columns)
        writer.writeheader()
        writer.writerows(rows)


def synthetic_rows(scenes=40):
    """'none' collides in even scenes; conventional also in every fourth; collidability never.

    Collidability's torque is 0.8 x conventional's, its null-space motion 0.5 x.
    """
    rows = []
    for k in range(scenes):
        base = 100.0 + k
        for measure, collided, torque, null in (
            ('none', k % 2 == 0, base, 0.1),
            ('conventional', k % 4 == 0, base, 1.0),
            ('collidability', False, 0.8 * base, 0.5),
        ):
            rows.append(
                {
                    'scene': k,
                    'law': 'dynamic',
                    'measure': measure,
                    'alpha_factor': 1.0,
                    'status': 'ok',
                    'error': '',
                    'redraws': 1,
                    'collided': str(collided),
                    'torque_norm_integral': torque,
                    'nullspace_speed_integral': null,
                    'joint_speed_integral': 2.0,
                    'max_joint_speed_ratio': 1.5 if (measure == 'none' and k == 0) else 0.5,
                    'max_joint_torque_ratio': 0.9,
                    'max_tracking_error_m': 0.01,
                    'min_task_scale': 1.0,
                }
            )
    return rows


def test_summary_of_synthetic_results(tmp_path):
    write_results(tmp_path, synthetic_rows())
    s = summarise(tmp_path)['dynamic']
    assert s['scenes'] == 40
    assert s['none_collision_share'] == pytest.approx(0.5)
    assert s['redraw_share'] == pytest.approx(0.5)  # one rejected draw per accepted scene
    m = s['measures']
    assert m['none']['collision_rate'] == pytest.approx(0.5)
    assert m['conventional']['collision_rate_where_none_collides'] == pytest.approx(0.5)
    assert m['collidability']['collision_rate_where_none_collides'] == 0.0
    assert m['none']['speed_violations'] == 1 and m['collidability']['speed_violations'] == 0
    ratio = s['pairs']['collidability/conventional']
    assert ratio['torque_norm_integral']['median'] == pytest.approx(0.8)
    assert ratio['torque_norm_integral']['share_lower'] == 1.0
    assert ratio['nullspace_speed_integral']['median'] == pytest.approx(0.5)
    assert ratio['joint_speed_integral']['share_lower'] == 0.0
    # Extra over none: collidability 0.8 base - base = -0.2 base, median over k = 0..39.
    expected = np.median([-0.2 * (100.0 + k) for k in range(40)])
    assert m['collidability']['torque_extra_over_none_median'] == pytest.approx(expected)


def test_report_writes_summary_table_and_figures(tmp_path):
    write_results(tmp_path, synthetic_rows(10))
    write_report(tmp_path)
    for name in ('summary.json', 'summary.md', 'paired_scatter_dynamic.png'):
        assert (tmp_path / name).stat().st_size > 0
    assert 'collidability/conventional' in (tmp_path / 'summary.md').read_text()


def safe_rows(scenes=20, with_filter_columns=True):
    """Collidability with and without the filter, 'none' and conventional_safe.

    With the filter: collisions only in scenes k % 10 == 0 (the filter reported infeasible
    there) and in scene 3 (never infeasible: the invariant broken once); the filter acts in
    even scenes; it loses the path (error 0.02 m > 10 % of 0.1 m) in scenes k % 5 == 0, and
    moves the joints 1.5 x as much as the same measure without it.
    """
    rows = []
    for k in range(scenes):
        common = {'scene': k, 'law': 'kinematic', 'alpha_factor': 1.0, 'status': 'ok'}
        common.update(error='', redraws=0, path_length_m=0.1, min_task_scale=1.0)
        common.update(max_joint_speed_ratio=0.5, max_joint_torque_ratio=float('nan'))
        common.update(torque_norm_integral=1.0, nullspace_speed_integral=1.0)
        safe_collided = k % 10 == 0 or k == 3
        for measure, collided, error, motion in (
            ('none', k % 2 == 0, 0.001, 1.0),
            ('collidability', k % 4 == 0, 0.005, 2.0),
            ('collidability_safe', safe_collided, 0.02 if k % 5 == 0 else 0.006, 3.0),
            ('conventional_safe', safe_collided, 0.006, 6.0),
        ):
            row = {
                **common,
                'measure': measure,
                'collided': str(collided),
                'max_tracking_error_m': error,
                'joint_speed_integral': motion,
            }
            if with_filter_columns:
                safe = measure.endswith('_safe')
                row['safety_active_ticks'] = 5 if safe and k % 2 == 0 else 0
                row['safety_infeasible_ticks'] = 2 if safe and k % 10 == 0 else 0
            rows.append(row)
    return rows


def test_filter_summary_counts_collisions_in_feasible_runs_and_its_price(tmp_path):
    write_results(tmp_path, safe_rows())
    s = summarise(tmp_path)['kinematic']
    f = s['filter']['collidability_safe']
    assert f['feasible_runs'] == 18 and f['collisions_in_feasible_runs'] == 1
    assert f['infeasible_share'] == pytest.approx(0.1)
    assert f['active_share'] == pytest.approx(0.5)
    price = f['price']
    assert price['against'] == 'collidability' and price['scenes'] == 20
    assert price['lost_path_share'] == pytest.approx(0.2) and price['lost_path_share_without'] == 0
    assert price['tracking_error_increase_m_median'] == pytest.approx(0.001)
    assert price['tracking_error_increase_m_max'] == pytest.approx(0.015)
    assert price['joint_speed_integral_ratio']['median'] == pytest.approx(1.5)
    # Without its unfiltered twin in the sweep there is no price, only the record.
    assert 'price' not in s['filter']['conventional_safe']
    # The paired ratio of the pair with the filter.
    pair = s['pairs']['collidability_safe/conventional_safe']
    assert pair['joint_speed_integral']['median'] == pytest.approx(0.5)
    m = s['measures']
    assert m['collidability_safe']['collision_rate'] == pytest.approx(3 / 20)
    # Where 'none' collides (even scenes): 0, 10 collide with the filter, of 10.
    assert m['collidability_safe']['collision_rate_where_none_collides'] == pytest.approx(0.2)
    assert m['collidability_safe']['lost_path_share'] == pytest.approx(0.2)
    table = format_markdown(summarise(tmp_path))
    assert (
        'Safety filter' in table
        and '| collidability_safe | 20 | 50.0 % | 10.0 % | 1 of 18' in table
    )


def test_filter_summary_without_the_filter_columns_still_reports_the_price(tmp_path):
    write_results(tmp_path, safe_rows(with_filter_columns=False))
    f = summarise(tmp_path)['kinematic']['filter']['collidability_safe']
    assert 'feasible_runs' not in f and 'active_share' not in f
    assert f['price']['joint_speed_integral_ratio']['median'] == pytest.approx(1.5)
    assert 'Safety filter' in format_markdown(summarise(tmp_path))


def test_every_kind_of_failure_is_counted_and_a_run_fails_once(tmp_path):
    """Obstacle, self, plane and joint-limit failures by kind; 'any' is their union."""
    rows = []
    for k in range(10):
        row = {
            'scene': k,
            'law': 'kinematic',
            'measure': 'collidability_safe',
            'alpha_factor': 1.0,
            'status': 'ok',
            'error': '',
            'max_joint_speed_ratio': 0.5,
            'max_joint_torque_ratio': float('nan'),
            'max_tracking_error_m': 0.001,
            'path_length_m': 0.1,
            'min_task_scale': 1.0,
            'torque_norm_integral': 1.0,
            'nullspace_speed_integral': 1.0,
            'joint_speed_integral': 1.0,
            # Scene 0 hits a sphere and itself (one failed run); 1 only itself; 2 the plane;
            # 3 a joint limit; 4 a limit by round-off only (not a failure); 5 no plane at all.
            'collided': str(k == 0),
            'self_collided': str(k in (0, 1)),
            'min_plane_clearance_m': {2: -0.01, 5: float('inf')}.get(k, 0.2),
            'max_joint_limit_excess_rad': {3: 0.05, 4: 1e-9}.get(k, 0.0),
            # The filter reported infeasible in scene 3 only.
            'safety_infeasible_ticks': 4 if k == 3 else 0,
            'safety_active_ticks': 4,
        }
        rows.append(row)
    write_results(tmp_path, rows)
    s = summarise(tmp_path)['kinematic']
    m = s['measures']['collidability_safe']
    assert m['failures'] == {'obstacle': 1, 'self': 2, 'plane': 1, 'joint_limit': 1, 'any': 4}
    assert m['failure_rate'] == pytest.approx(0.4)
    assert m['collision_rate'] == pytest.approx(0.1)
    f = s['filter']['collidability_safe']
    assert f['feasible_runs'] == 9 and f['collisions_in_feasible_runs'] == 1
    assert f['failures_in_feasible_runs']['any'] == 3  # scene 3's limit was infeasible
    table = format_markdown(summarise(tmp_path))
    assert '| 10.0 % | - % | 40.0 % | 2 / 1 / 1 |' in table
    assert '| 1 of 9 | 2 / 1 / 0 |' in table
