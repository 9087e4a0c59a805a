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


def test_a_bound_left_to_the_plant_is_warned_about(tmp_path, capsys):
    # The plant's own velocity bound below the controller's: the plant clips the commands.
    args = [str(PAPER_KINEMATIC), '--out', str(tmp_path), *_FAST, '--duration', '0.1']
    assert main(args) == 0
    assert 'warning' not in capsys.readouterr().err
    assert main([*args, '-p', 'simulated_plant.velocity_limit_rad_s:=[0.01]']) == 0
    err = capsys.readouterr().err
    metrics = json.loads((tmp_path / 'collidability' / 'metrics.json').read_text())
    assert metrics['plant_clamp_steps'] > 0
    assert f'on {int(metrics["plant_clamp_steps"])} ticks (plant_clamp_steps)' in err, err
