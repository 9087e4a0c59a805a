"""collidability_sim: the output layout is DIR/<measure>/ whatever the number of measures."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from collidability_ros.cli.sim import main

PAPER_KINEMATIC = Path(__file__).resolve().parents[2] / 'config' / 'paper_kinematic.yaml'
_FAST = ['--duration', '0.02', '--no-record', '--no-figures', '--no-animation', '--quiet']


@pytest.mark.parametrize(
    'measures',
    [[], ['conventional'], ['collidability', 'none']],
    ids=['file-measure', 'one', 'two'],
)
def test_runs_are_written_under_their_measure(tmp_path, capsys, measures):
    args = [str(PAPER_KINEMATIC), '--out', str(tmp_path), *_FAST]
    for measure in measures:
        args += ['--measure', measure]
    assert main(args) == 0
    # paper_kinematic.yaml names 'collidability' as its own measure.
    expected = measures or ['collidability']
    written = sorted(p.name for p in tmp_path.iterdir() if p.is_dir())
    assert written == sorted(expected)
    for measure in expected:
        metrics = json.loads((tmp_path / measure / 'metrics.json').read_text())
        assert 'min_clearance_m' in metrics
    assert (tmp_path / 'comparison.md').read_text().count('|') > 0
    assert not (tmp_path / 'metrics.json').exists()
