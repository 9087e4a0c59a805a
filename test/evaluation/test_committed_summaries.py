"""Every committed sweep summary is the analysis of its own results file.

For each ``summary.json`` under ``results/sweeps/`` (``<arm>/``, and nested experiments such
as ``filter_gain/g5/``) the analysis is rerun on the ``results.csv`` next to it and compared
field by field, so a summary can never drift from its data (nor from the analysis code: change
the analysis, rerun ``collidability_sweep --report``).
The same check runs on a small sweep made here, and is shown to catch a drift.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from sweep_helpers import write_sweep

from collidability_ros.cli.sweep import main
from collidability_ros.evaluation.analysis import summary_document
from collidability_ros.evaluation.runner import MANIFEST_FILE, RESULTS_FILE

REPO = Path(__file__).resolve().parents[2]
SWEEPS = REPO / 'results' / 'sweeps'
COMMITTED = sorted(p.parent for p in SWEEPS.rglob('summary.json'))


def assert_same(committed, rerun, where='laws'):
    """Equal structure; numbers equal to 1e-9 (relative); NaN is null in both."""
    if isinstance(committed, dict):
        assert isinstance(rerun, dict), where
        assert sorted(committed) == sorted(rerun), f'{where}: keys differ'
        for key in committed:
            assert_same(committed[key], rerun[key], f'{where}.{key}')
    elif isinstance(committed, list):
        assert isinstance(rerun, list) and len(committed) == len(rerun), where
        for i, (a, b) in enumerate(zip(committed, rerun, strict=True)):
            assert_same(a, b, f'{where}[{i}]')
    elif isinstance(committed, float | int) and not isinstance(committed, bool):
        assert isinstance(rerun, float | int) and not isinstance(rerun, bool), where
        assert math.isclose(committed, rerun, rel_tol=1e-9, abs_tol=1e-12), (
            f'{where}: {committed} committed, {rerun} from the results'
        )
    else:
        assert committed == rerun, f'{where}: {committed!r} committed, {rerun!r} from the results'


def check_summary(directory: Path, committed_in_repo: bool = True) -> None:
    """summary.json is the analysis of results.csv; its sources are repository-relative."""
    assert (directory / RESULTS_FILE).is_file() and (directory / MANIFEST_FILE).is_file()
    committed = json.loads((directory / 'summary.json').read_text())
    rerun = json.loads(json.dumps(summary_document(directory)))
    assert_same(committed['laws'], rerun['laws'])
    source, now = committed['provenance'], rerun['provenance']
    for key in ('sweep_file', 'seed', 'base_files', 'run_commits', 'results_rows'):
        assert source[key] == now[key], key
    assert not source['sweep_file'].startswith('/')
    assert all(not f.startswith('/') for f in source['base_files'].values())
    if committed_in_repo:
        assert all(c['commit'] for c in source['run_commits'])
        assert source['sweep_file'].startswith('config/sweeps/')
        # No path of the machine the sweep ran on, anywhere in what is committed.
        for name in ('summary.json', 'summary.md', MANIFEST_FILE):
            assert str(REPO) not in (directory / name).read_text(), name


@pytest.mark.parametrize(
    'directory', COMMITTED, ids=[p.relative_to(SWEEPS).as_posix() for p in COMMITTED]
)
def test_committed_summary_is_the_analysis_of_its_results(directory):
    check_summary(directory)


@pytest.fixture(scope='module')
def small_sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('summary')
    out = tmp / 'out'
    args = [str(write_sweep(tmp)), '--out', str(out), '--scenes', '2', '--workers', '1']
    assert main([*args, '--law', 'kinematic', '--quiet', '--no-figures']) == 0
    return out


def test_the_check_holds_on_a_fresh_sweep(small_sweep):
    check_summary(small_sweep, committed_in_repo=False)
    manifest = json.loads((small_sweep / MANIFEST_FILE).read_text())
    assert manifest['sweep_file'] == '<outside>/sweep.yaml'
    assert len(manifest['commits']) == 1 and 'modified' in manifest['commits'][0]


def test_the_check_catches_a_summary_that_drifted_from_its_results(small_sweep, tmp_path):
    document = json.loads((small_sweep / 'summary.json').read_text())
    measure = document['laws']['kinematic']['measures']['collidability']
    measure['joint_speed_integral_median'] *= 1.0 + 1e-6
    drifted = tmp_path / 'drifted'
    drifted.mkdir()
    for name in (RESULTS_FILE, MANIFEST_FILE):
        (drifted / name).write_text((small_sweep / name).read_text())
    (drifted / 'summary.json').write_text(json.dumps(document))
    with pytest.raises(AssertionError, match='joint_speed_integral_median'):
        check_summary(drifted, committed_in_repo=False)
    # A run dropped from the results: the summary no longer matches either.
    (drifted / 'summary.json').write_text((small_sweep / 'summary.json').read_text())
    lines = (small_sweep / RESULTS_FILE).read_text().splitlines(keepends=True)
    (drifted / RESULTS_FILE).write_text(''.join(lines[:-1]))
    with pytest.raises(AssertionError):
        check_summary(drifted, committed_in_repo=False)
