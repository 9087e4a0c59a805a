"""scripts/results_table.py: the README's headline table is read off the summaries."""

import importlib.util
import json
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location('results_table', REPO / 'scripts/results_table.py')
results_table = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(results_table)


def _measure(rate):
    return {'collision_rate': rate}


def test_each_law_of_each_summary_is_one_row_with_its_rates_and_link(tmp_path, monkeypatch):
    monkeypatch.setattr(results_table, 'REPO', tmp_path)
    arm = tmp_path / 'results' / 'sweeps' / 'panda'
    arm.mkdir(parents=True)
    ratio = {'joint_speed_integral': {'median': 0.75, 'ci95': [0.68, 0.82]}}
    summary = {
        'provenance': {},
        'laws': {
            'kinematic': {
                'scenes': 44,
                'measures': {
                    'none': _measure(0.68),
                    'none_safe': _measure(0.14),
                    'collidability': _measure(0.273),
                    'collidability_safe': _measure(0.093),
                    'conventional': _measure(0.318),
                    'neo': _measure(0.209),
                },
                'filter': {
                    'collidability_safe': {
                        'collisions_in_feasible_runs': 0,
                        'feasible_runs': 36,
                        'price': {'lost_path_share': 0.186},
                    }
                },
                'pairs': {'collidability/conventional': ratio},
            }
        },
    }
    (arm / 'summary.json').write_text(json.dumps(summary))
    lines = results_table.table(tmp_path / 'results' / 'sweeps').splitlines()
    assert len(lines) == 3  # header, rule, one row
    row = lines[2]
    assert row.startswith('| [panda, kinematic](results/sweeps/panda/summary.md) | 44 |')
    for text in ('68 % / 14 %', '27 % / 9 %', '32 % / -', '| 21 % |', 'collidability 0 of 36'):
        assert text in row, (text, row)
    assert 'collidability 0 of 36 | - |' in row  # no contacts.csv: no avoidable rates
    assert '| 19 %, - |' in row and '0.75 [0.68, 0.82] / -' in row


def test_avoidable_rates_come_from_the_contacts_and_links_follow_the_base(tmp_path, monkeypatch):
    monkeypatch.setattr(results_table, 'REPO', tmp_path)
    arm = tmp_path / 'results' / 'sweeps' / 'ur5'
    arm.mkdir(parents=True)
    contacts = {
        'none': {'avoidable_collision_rate': 0.5},
        'collidability_safe': {'avoidable_collision_rate': 0.0},
    }
    summary = {
        'laws': {
            'dynamic': {'scenes': 3, 'measures': {'none': _measure(0.6)}, 'contacts': contacts}
        }
    }
    (arm / 'summary.json').write_text(json.dumps(summary))
    row = results_table.table(link_base=tmp_path / 'docs').splitlines()[2]
    assert row.startswith('| [ur5, dynamic](../results/sweeps/ur5/summary.md) | 3 |')
    assert '| 50 % / 0 % / - |' in row


def test_failures_of_every_kind_have_their_column_and_join_the_feasible_record(
    tmp_path, monkeypatch
):
    monkeypatch.setattr(results_table, 'REPO', tmp_path)
    arm = tmp_path / 'results' / 'sweeps' / 'paper_arm'
    arm.mkdir(parents=True)
    measures = {
        'none': {'collision_rate': 0.6, 'failure_rate': 0.64},
        'collidability_safe': {'collision_rate': 0.04, 'failure_rate': 0.09},
        'neo': {'collision_rate': 0.2, 'failure_rate': 0.3},
    }
    counts = {'obstacle': 0, 'self': 2, 'plane': 0, 'joint_limit': 1, 'any': 3}
    record = {'collisions_in_feasible_runs': 0, 'feasible_runs': 50}
    summary = {
        'laws': {
            'dynamic': {
                'scenes': 57,
                'measures': measures,
                'filter': {
                    'collidability_safe': {**record, 'failures_in_feasible_runs': counts},
                    'conventional_safe': {
                        **record,
                        'failures_in_feasible_runs': {'any': 0, 'obstacle': 0},
                    },
                },
            }
        }
    }
    (arm / 'summary.json').write_text(json.dumps(summary))
    row = results_table.table().splitlines()[2]
    assert '| 64 % / 9 % / - / 30 % |' in row
    assert 'collidability 0 of 50 (+3 other failures), conventional 0 of 50 |' in row


def test_null_space_and_torque_ratios_have_columns_and_the_kinematic_law_no_torque(
    tmp_path, monkeypatch
):
    monkeypatch.setattr(results_table, 'REPO', tmp_path)
    arm = tmp_path / 'results' / 'sweeps' / 'panda'
    arm.mkdir(parents=True)

    def ratios(joint, null, torque):
        return {
            'joint_speed_integral': {'median': joint, 'ci95': [joint - 0.01, joint + 0.01]},
            'nullspace_speed_integral': {'median': null, 'ci95': [null - 0.02, null + 0.02]},
            'torque_norm_integral': {'median': torque, 'ci95': [torque - 0.03, torque + 0.03]},
        }

    laws = {
        law: {
            'scenes': 5,
            'measures': {'none': _measure(0.5)},
            'pairs': {
                'collidability/conventional': ratios(0.7, 0.6, 1.2),
                'collidability_safe/conventional_safe': ratios(0.8, 0.65, 1.1),
            },
        }
        for law in ('dynamic', 'kinematic')
    }
    (arm / 'summary.json').write_text(json.dumps({'laws': laws}))
    header, _, dynamic, kinematic = results_table.table().splitlines()
    assert header.count('|') == dynamic.count('|') == kinematic.count('|')
    cells = [c.strip() for c in dynamic.split('|')]
    assert cells[-4:-1] == [
        '0.70 [0.69, 0.71] / 0.80 [0.79, 0.81]',
        '0.60 [0.58, 0.62] / 0.65 [0.63, 0.67]',
        '1.20 [1.17, 1.23] / 1.10 [1.07, 1.13] (not below 1)',  # the paper's claim fails
    ]
    assert [c.strip() for c in kinematic.split('|')][-2] == '- / -'


def _point(factor, rate, motion):
    return {'alpha_factor': factor, 'collision_rate': rate, 'joint_speed_integral_median': motion}


def test_an_effort_sweep_is_its_own_table_by_alpha_factor_and_not_a_headline_row(
    tmp_path, monkeypatch
):
    monkeypatch.setattr(results_table, 'REPO', tmp_path)
    sweep = tmp_path / 'results' / 'sweeps' / 'ur5_effort'
    sweep.mkdir(parents=True)
    curves = {
        'collidability': [_point(0.5, 0.4, 1.85), _point(2.0, 0.3, 2.25)],
        'conventional': [_point(0.5, 0.35, 2.9), _point(2.0, 0.32, 3.5)],
        'collidability_safe': [_point(0.5, 0.08, 2.0), _point(2.0, 0.09, 2.7)],
        'none': [_point(1.0, 0.5, 1.03)],
        'none_safe': [_point(1.0, 0.09, 1.9)],
    }
    law = {'scenes': 100, 'measures': {'none': _measure(0.5)}, 'effort_curve': curves}
    (sweep / 'summary.json').write_text(json.dumps({'laws': {'kinematic': law}}))
    assert len(results_table.table().splitlines()) == 2  # header and rule only
    lines = results_table.effort_table().splitlines()
    assert len(lines) == 2 + 2 + 1  # header, rule, two factors, the gain-free measures
    link = '| [ur5_effort, kinematic](results/sweeps/ur5_effort/summary.md) | 100 |'
    assert lines[2] == f'{link} 0.5 | 40 %, 1.85 | 35 %, 2.90 | 8 %, 2.00 | - |'
    assert lines[3] == f'{link} 2 | 30 %, 2.25 | 32 %, 3.50 | 9 %, 2.70 | - |'
    assert lines[4].startswith(f'{link} (no gain) | none 50 %, 1.03; none+filter 9 %, 1.90 |')


def test_rates_where_none_collides_the_price_and_a_torque_claim_that_holds(tmp_path, monkeypatch):
    monkeypatch.setattr(results_table, 'REPO', tmp_path)
    arm = tmp_path / 'results' / 'sweeps' / 'ur5'
    arm.mkdir(parents=True)

    def where(rate, where_none):
        return {'collision_rate': rate, 'collision_rate_where_none_collides': where_none}

    torque = {'median': 0.9, 'ci95': [0.85, 0.99]}  # below 1: the claim holds, no mark
    summary = {
        'laws': {
            'dynamic': {
                'scenes': 9,
                'measures': {
                    'none': where(0.5, 1.0),
                    'collidability': where(0.3, 0.6),
                    'collidability_safe': where(0.05, 0.1),
                    'conventional': where(0.35, 0.7),
                },
                'filter': {
                    'collidability_safe': {
                        'collisions_in_feasible_runs': 0,
                        'feasible_runs': 8,
                        'price': {
                            'lost_path_share': 0.25,
                            'tracking_error_increase_m_median': 0.0042,
                        },
                    }
                },
                'pairs': {'collidability/conventional': {'torque_norm_integral': torque}},
            }
        }
    }
    (arm / 'summary.json').write_text(json.dumps(summary))
    row = results_table.table().splitlines()[2]
    assert '| collidability 60 % / 10 %, conventional 70 % / - |' in row
    assert '| 25 %, 4.2 mm |' in row
    assert row.endswith('| 0.90 [0.85, 0.99] / - |')
