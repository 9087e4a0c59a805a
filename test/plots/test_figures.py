"""Tests of collidability_ros.plots.figures: written files, input errors, drawing geometry."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

from matplotlib.figure import Figure
import numpy as np
from PIL import Image
from plot_helpers import make_run
import pytest

from collidability_ros.core.exceptions import CollidabilityError, InputError
from collidability_ros.plots import (
    plot_norm_comparison,
    plot_snapshots,
    write_comparison,
    write_figures,
)
from collidability_ros.plots._draw import draw_ellipsoid
from collidability_ros.plots.figures import _command_differs


def _assert_png(path):
    with Image.open(path) as image:
        assert image.format == 'PNG'
        assert image.width > 400 and image.height > 300
        image.verify()


def test_write_figures_of_a_dynamic_run_writes_the_four_pngs(tmp_path):
    paths = write_figures(make_run(law='dynamic'), tmp_path / 'run')
    names = ['snapshots.png', 'joint_velocities.png', 'joint_torques.png', 'clearance.png']
    assert [p.name for p in paths] == names
    for path in paths:
        assert path.parent == tmp_path / 'run'
        _assert_png(path)


def test_write_figures_skips_torques_of_a_kinematic_run_without_them(tmp_path):
    run = dataclasses.replace(make_run(), tau=np.zeros((0, 4)))
    paths = write_figures(run, tmp_path)
    assert [p.name for p in paths] == ['snapshots.png', 'joint_velocities.png', 'clearance.png']


@pytest.mark.parametrize(
    ('law', 'names'),
    [
        ('kinematic', ['compare_joint_velocity_norm.png', 'compare_nullspace_velocity_norm.png']),
        (
            'dynamic',
            [
                'compare_joint_velocity_norm.png',
                'compare_torque_norm.png',
                'compare_nullspace_velocity_norm.png',
            ],
        ),
    ],
)
def test_write_comparison_names_and_formats(tmp_path, law, names):
    runs = {
        'collidability': make_run(law=law, wiggle=0.05),
        'conventional': make_run(law=law, ticks=120, wiggle=0.3),
    }
    paths = write_comparison(runs, tmp_path)
    assert [p.name for p in paths] == names
    for path in paths:
        _assert_png(path)


def test_norm_comparison_rejects_bad_input_with_clear_errors(tmp_path):
    run = make_run()
    truncated = dataclasses.replace(run, qdot=run.qdot[:-3])
    cases = [
        ({}, 'qdot', 'results'),
        ({'ok': run, 'short': truncated}, 'qdot', 'qdot'),
        ({'no torques': dataclasses.replace(run, tau=np.zeros((0, 4)))}, 'tau', 'tau'),
        ({'ok': run}, 'speed', 'quantity'),
    ]
    for results, quantity, field in cases:
        with pytest.raises(InputError) as error:
            plot_norm_comparison(results, tmp_path / 'norm.png', quantity)
        assert error.value.field == field
        assert isinstance(error.value, CollidabilityError)
    assert not (tmp_path / 'norm.png').exists()


def test_snapshots_need_ticks_and_accept_more_instants_than_ticks(tmp_path):
    _assert_png(plot_snapshots(make_run(ticks=3), tmp_path / 'few.png', count=8))
    with pytest.raises(InputError, match='no ticks'):
        plot_snapshots(make_run(ticks=0), tmp_path / 'none.png')
    with pytest.raises(InputError, match='at least 1'):
        plot_snapshots(make_run(), tmp_path / 'zero.png', count=0)


@pytest.mark.parametrize('seed', range(5))
def test_ellipsoid_shadow_spans_the_support_of_the_ellipsoid(seed):
    # The extent of an ellipsoid along a world axis e is sqrt(e^T R diag(a², b², b²) R^T e).
    rng = np.random.default_rng(seed)
    R_WE, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    p_W, (a, b) = rng.normal(size=3), (0.5, 0.1)
    support = np.sqrt(np.diag((R_WE * [a, b, b]) @ (R_WE * [a, b, b]).T))
    ax = Figure().add_subplot()
    for dims in ((0, 1), (0, 2), (1, 2)):
        (patch,) = draw_ellipsoid(ax, p_W, R_WE, a, b, 'tab:blue', dims)
        offset = patch.get_xy() - p_W[list(dims)]
        np.testing.assert_allclose(offset.max(axis=0), support[list(dims)], rtol=5e-3)
        np.testing.assert_allclose(-offset.min(axis=0), support[list(dims)], rtol=5e-3)


def test_command_is_shown_only_when_it_is_not_the_measured_series():
    measured = np.cumsum(np.ones((10, 2)), axis=0)
    assert not _command_differs(measured, measured)
    assert not _command_differs(np.roll(measured, -1, axis=0), measured)  # one tick ahead
    assert _command_differs(1.5 * measured, measured)  # clipped by the plant
    assert not _command_differs(np.zeros((0, 2)), measured)  # no command recorded


def test_importing_the_package_imports_neither_matplotlib_nor_pyplot():
    code = (
        'import sys, collidability_ros, collidability_ros.plots as plots\n'
        "assert 'matplotlib' not in sys.modules\n"
        'plots.write_figures, plots.write_animation\n'
        "assert 'matplotlib.pyplot' not in sys.modules\n"
    )
    subprocess.run([sys.executable, '-c', code], check=True, timeout=60)
