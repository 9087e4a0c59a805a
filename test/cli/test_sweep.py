"""collidability_sweep: a small sweep end to end, the report alone, one-line errors."""

from __future__ import annotations

from pathlib import Path
import sys

import pytest

from collidability_ros.cli.sweep import main

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'evaluation'))
from sweep_helpers import write_panda_sweep, write_sweep  # noqa: E402

from collidability_ros.evaluation.runner import read_rows  # noqa: E402


def test_small_sweep_writes_results_summary_and_table(tmp_path, capsys):
    sweep = write_sweep(tmp_path)
    out = tmp_path / 'out'
    args = [str(sweep), '--out', str(out), '--scenes', '1', '--workers', '1', '--quiet']
    assert main([*args, '--law', 'kinematic', '--no-figures']) == 0
    printed = capsys.readouterr().out
    assert 'kinematic law: 1 scenes' in printed and 'collidability/conventional' in printed
    assert (out / 'summary.json').is_file() and (out / 'summary.md').is_file()
    # The report alone, from the directory, with figures.
    assert main(['--report', str(out)]) == 0
    assert (out / 'paired_scatter_kinematic.png').is_file()


def test_report_of_a_directory_without_results_is_a_one_line_error(tmp_path, capsys):
    assert main(['--report', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('collidability_sweep: error:') and 'results.csv' in err
    assert err.count('\n') == 1


def test_sweep_needs_a_file_and_an_output(capsys):
    with pytest.raises(SystemExit):
        main(['--scenes', '3'])


def test_neo_runs_are_skipped_with_one_line_where_roboticstoolbox_is_missing(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setitem(sys.modules, 'roboticstoolbox', None)  # its import raises ImportError
    out = tmp_path / 'out'
    args = [str(write_panda_sweep(tmp_path)), '--out', str(out), '--scenes', '1']
    assert main([*args, '--workers', '1', '--quiet', '--no-figures']) == 0
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'Traceback' not in err
    assert err.startswith("collidability_sweep: skipping the 1 'neo' runs:")
    assert 'roboticstoolbox' in err and '.venv-bench' in err
    # The rest of the sweep ran.
    assert [r['measure'] for r in read_rows(out / 'results.csv')] == ['none']


def test_neo_on_an_arm_other_than_the_panda_is_a_one_line_error(tmp_path, capsys):
    sweep = write_sweep(tmp_path, measures=['none', 'neo'])
    args = [str(sweep), '--out', str(tmp_path / 'out'), '--scenes', '1', '--quiet']
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith('collidability_sweep: error:') and 'Panda' in err
    assert err.count('\n') == 1
