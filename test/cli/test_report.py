"""``collidability_report``: figures and metrics from recordings, comparison, bad files."""

from __future__ import annotations

import json
from pathlib import Path
import subprocess
import sys

from mcap.writer import Writer
from metrics_helpers import assert_same_metrics
import pytest

from collidability_ros.cli.report import main
from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.simulation.metrics import compute_metrics
from collidability_ros.recording.sim_bag import record_simulation

CONFIG = Path(__file__).resolve().parents[2] / 'config'


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    """Two short sim recordings (kinematic, dynamic) and their in-process results."""
    out = {}
    for name in ('paper_kinematic', 'paper_dynamic'):
        path = tmp_path_factory.mktemp('rec') / f'{name}.mcap'
        result = record_simulation(load_scenario(CONFIG / f'{name}.yaml'), path, duration_s=0.2)
        out[name] = (path, result)
    return out


def test_report_writes_the_simulators_files_with_its_metrics(runs, tmp_path, capsys):
    path, sim = runs['paper_kinematic']
    assert main([str(path), '--out', str(tmp_path), '--no-animation']) == 0
    written = json.loads((tmp_path / 'metrics.json').read_text())
    assert_same_metrics(written, compute_metrics(sim).as_dict())
    for name in ('snapshots.png', 'joint_velocities.png', 'clearance.png', 'timeseries.npz'):
        assert (tmp_path / name).stat().st_size > 0, name
    assert 'reading paper_kinematic.mcap: 100%' in capsys.readouterr().err


def test_compare_prints_and_writes_a_side_by_side_table(runs, tmp_path, capsys):
    (a, sim_a), (b, sim_b) = runs['paper_kinematic'], runs['paper_dynamic']
    argv = [str(a), '--compare', str(b), '--out', str(tmp_path), '--quiet', '--no-animation']
    assert main(argv) == 0
    table = (tmp_path / 'comparison.md').read_text()
    assert capsys.readouterr().out == table
    header = table.splitlines()[0]
    assert 'paper_kinematic' in header and 'paper_dynamic' in header
    row = next(line for line in table.splitlines() if line.startswith('| torque_norm_integral'))
    cells = [c.strip() for c in row.strip('|').split('|')]
    ta, tb = (compute_metrics(r).torque_norm_integral for r in (sim_a, sim_b))
    assert float(cells[1]) == pytest.approx(ta, rel=1e-5)
    assert float(cells[2]) == pytest.approx(tb, rel=1e-5)
    assert float(cells[3]) == pytest.approx(tb - ta, rel=1e-4)
    other = json.loads((tmp_path / 'paper_dynamic' / 'metrics.json').read_text())
    assert_same_metrics(other, compute_metrics(sim_b).as_dict())
    assert (tmp_path / 'compare_torque_norm.png').is_file()


def test_truncated_recording_reports_with_a_recovery_warning(tmp_path, capsys):
    scenario = load_scenario(CONFIG / 'paper_kinematic.yaml')
    path = tmp_path / 'run.mcap'
    record_simulation(scenario, path, duration_s=0.2, flush_interval_s=0.02)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(path.read_bytes()[: path.stat().st_size * 2 // 3])
    out = tmp_path / 'out'
    assert main([str(cut), '--out', str(out), '--quiet', '--no-figures', '--no-animation']) == 0
    err = capsys.readouterr().err
    assert 'warning' in err and 'recovered' in err and str(cut) in err
    assert (out / 'metrics.json').is_file()


def _unknown_schema_file(path: Path) -> None:
    with path.open('wb') as f:
        w = Writer(f)
        w.start(profile='ros2', library='test')
        sid = w.register_schema('my_pkg/msg/Thing', 'ros2msg', b'float64 x\nnot a field line !')
        cid = w.register_channel('/thing', 'cdr', sid)
        w.add_message(cid, 1, b'\x00\x01\x00\x00' + bytes(8), 1)
        w.finish()


@pytest.mark.parametrize('kind', ['text', 'empty', 'unknown_schema', 'missing'])
def test_bad_file_gives_one_error_line_and_exit_2(tmp_path, kind):
    path = tmp_path / f'{kind}.mcap'
    if kind == 'text':
        path.write_text('not a recording\n')
    elif kind == 'empty':
        path.write_bytes(b'')
    elif kind == 'unknown_schema':
        _unknown_schema_file(path)
    proc = subprocess.run(
        [sys.executable, '-m', 'collidability_ros.cli.report', str(path), '--out', str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith('collidability_report: error: ') and str(path) in lines[0]
    assert 'Traceback' not in proc.stderr


def test_table_puts_safety_first_and_shows_the_ratio_of_two_runs():
    from collidability_ros.cli.report import SAFETY_METRICS, comparison_table
    from collidability_ros.core.simulation.metrics import RunMetrics

    def metrics(null, obstacle):
        return RunMetrics(
            0.5, float('nan'), 0.01, 0.1, False, null, 3.0, 0.0, 1.0, 10.0,
            min_clearance_after_start_m=((obstacle, 0.2),),
        )  # fmt: skip

    table = comparison_table({'a': metrics(2.0, 'x'), 'b': metrics(6.4, 'y')})
    rows = [[c.strip() for c in line.strip('|').split('|')] for line in table.splitlines()[2:]]
    assert [r[0] for r in rows[: len(SAFETY_METRICS)]] == list(SAFETY_METRICS)
    null = next(r for r in rows if r[0] == 'nullspace_speed_integral')
    assert float(null[3]) == pytest.approx(4.4) and float(null[4]) == pytest.approx(3.2)
    # A metric only one run has is blank in the other.
    x = next(r for r in rows if r[0] == 'min_clearance_after_start_m.x')
    assert x[1] == '0.2' and x[2] == '' and x[3] == ''
