"""collidability_sweep: a small sweep end to end, the report alone, one-line errors."""

from __future__ import annotations

from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from collidability_ros.cli.sweep import main

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'evaluation'))
from sweep_helpers import directory_held, write_panda_sweep, write_sweep  # noqa: E402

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


def test_report_of_a_directory_another_process_writes_is_a_one_line_error(tmp_path, capsys):
    """The report waits for no writer: it refuses while another holds the directory."""
    with directory_held(tmp_path) as holder:
        assert main(['--report', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('collidability_sweep: error:') and f'process {holder.pid}' in err
    assert "'--report'" in err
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


def _children_of(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (Linux /proc)."""
    children = []
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except OSError:  # gone while read
            continue
        if int(fields[1]) == pid:
            children.append(int(stat.parent.name))
    return children


def _command(pid: int) -> str:
    try:
        return Path(f'/proc/{pid}/cmdline').read_text().replace('\0', ' ')
    except OSError:
        return ''


def _running(pid: int) -> bool:
    """Alive and not a zombie (an exited child not yet reaped by its new parent)."""
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


@pytest.mark.skipif(
    not Path('/proc/self/stat').is_file(),
    reason='finds the worker processes in /proc, which only Linux has (as CI and Jazzy on Ubuntu)',
)
def test_sigterm_stops_the_workers_and_keeps_every_written_run(tmp_path):
    """``kill`` on a parallel sweep ends it as Ctrl-C does: exit 130, no worker left running.

    Before, SIGTERM ended the parent at once and its pool's workers went on with the queued
    runs, whose rows nobody wrote.
    """
    sweep = write_sweep(tmp_path)
    out = tmp_path / 'out'
    command = [sys.executable, '-m', 'collidability_ros.cli.sweep', str(sweep), '--out']
    command += [str(out), '--scenes', '50', '--workers', '2', '--quiet', '--no-figures']
    proc = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    results = out / 'results.csv'
    deadline = time.monotonic() + 300.0
    # Wait for the first run written: the pool is up and busy.
    while not (results.is_file() and len(results.read_text().splitlines()) >= 2):
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < deadline, 'no run written'
        time.sleep(0.05)
    # The pool's workers (multiprocessing's resource tracker, also a child, ends on its own
    # once the parent has gone).
    workers = [pid for pid in _children_of(proc.pid) if 'spawn_main' in _command(pid)]
    assert workers, 'no worker processes'
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert 'interrupted; run again to resume' in err
    assert not [(pid, _command(pid)) for pid in workers if _running(pid)]
    rows = read_rows(results)
    assert rows and all(r['status'] == 'ok' for r in rows)
    assert len(rows) < 2 * 3 * 50  # stopped before the end
