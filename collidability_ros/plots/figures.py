"""Figures of a run (the paper's Figs. 3 to 8) and a diagnostic clearance figure, as PNG files.

Each ``plot_*`` function takes :class:`~collidability_ros.core.simulation.run_result.RunResult`
(s) and an output path, writes a PNG with the Agg renderer (no display, no pyplot) and returns the
path.
:func:`write_figures` and :func:`write_comparison` write the standard sets with stable names, so
the in-process simulator and the MCAP report produce the same files.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from collidability_ros.core.exceptions import InputError
from collidability_ros.core.simulation.run_result import RunResult
from collidability_ros.plots._draw import (
    ARM_CMAP,
    SPHERE_CMAP,
    draw_paths,
    draw_scene,
    fade_colours,
    new_figure,
    run_title,
    sample_ticks,
    scene_bounds,
    scene_legend,
    series,
    set_equal_limits,
)

__all__ = [
    'NORM_QUANTITIES',
    'plot_snapshots',
    'plot_joint_velocities',
    'plot_joint_torques',
    'plot_norm_comparison',
    'plot_clearance',
    'write_figures',
    'write_comparison',
]

#: Quantities :func:`plot_norm_comparison` accepts: field -> (description, axis label).
NORM_QUANTITIES = {
    'qdot': ('joint velocity norm', r'$\|\dot q\|$ [rad/s]'),
    'tau': ('joint torque norm', r'$\|\tau\|$ [N m]'),
    'qdot_N': ('null-space joint velocity norm', r'$\|\dot q_N\|$ [rad/s]'),
}
_DPI = 110


def _save(fig, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (creating its folder) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=_DPI)
    return path


def plot_snapshots(result: RunResult, path: str | Path, count: int = 8) -> Path:
    """Arm and spheres at ``count`` instants fading light to dark, with x_d and x_e.

    A 3D view and a top (x-y) view side by side, on equal axis scales (Figs. 3a, 4a, 6a, 7a).
    """
    ticks = sample_ticks(len(series(result, 'chain_W')), count)
    arm, sphere = fade_colours(ARM_CMAP, len(ticks)), fade_colours(SPHERE_CMAP, len(ticks))
    fig = new_figure(12.5, 6.0)
    fig.get_layout_engine().set(wspace=0.08)
    views = [fig.add_subplot(1, 2, 1, projection='3d'), fig.add_subplot(1, 2, 2)]
    bounds = scene_bounds(result, ticks)
    for ax in views:
        for k, arm_colour, sphere_colour in zip(ticks, arm, sphere, strict=True):
            draw_scene(ax, result, k, arm_colour, sphere_colour)
        draw_paths(ax, result)
        set_equal_limits(ax, bounds)
        ax.set_xlabel('x [m]')
        ax.set_ylabel('y [m]')
    views[0].set_zlabel('z [m]')
    views[0].set_title('3D view')
    views[1].set_title('top view (x-y)')
    views[1].grid(alpha=0.3)
    scene_legend(views[1], (result.t_s[ticks[0]], result.t_s[ticks[-1]]), loc='best')
    fig.suptitle(f'{run_title(result)}: trajectories')
    return _save(fig, path)


def _command_differs(command: np.ndarray, values: np.ndarray) -> bool:
    """Whether the command is not the measured series, at the same tick or one tick ahead."""
    if command.shape != values.shape:
        return False
    same = np.allclose(command, values, rtol=1e-6, atol=1e-9)
    return not (same or np.allclose(command[:-1], values[1:], rtol=1e-6, atol=1e-9))


def _plot_joint_series(
    result: RunResult, path, name: str, bound: Sequence[float], what: tuple[str, str], unit: str
) -> Path:
    """Per-joint ``name`` vs time with ± bound lines and, if it differs, the command.

    ``what`` is the (singular, plural) description, e.g. ('joint torque', 'joint torques').
    """
    values, t = series(result, name), result.t_s
    fig = new_figure(8.0, 4.5)
    ax = fig.add_subplot()
    for i, joint in enumerate(result.info.joint_names):
        ax.plot(t, values[:, i], color=f'C{i}', lw=1.5, label=joint)
    commanded = 'qdot' if result.info.law == 'kinematic' else 'tau'
    command = np.asarray(result.command)
    if name == commanded and _command_differs(command, values):
        for i in range(values.shape[1]):
            label = 'command (before clipping)' if i == 0 else None
            ax.plot(t, command[:, i], ':', color=f'C{i}', lw=1.2, label=label)
    bound = np.asarray(bound, float)
    if bound.size and np.allclose(bound, bound[0]):
        ax.axhline(bound[0], color='k', ls='--', lw=1.0, label=f'bound ±{bound[0]:g} {unit}')
        ax.axhline(-bound[0], color='k', ls='--', lw=1.0)
    else:
        for i, b in enumerate(bound):
            label = 'bounds (per joint)' if i == 0 else None
            ax.hlines([b, -b], t[0], t[-1], colors=f'C{i}', linestyles='--', lw=0.8, label=label)
    ax.set_xlabel('time [s]')
    ax.set_ylabel(f'{what[0]} [{unit}]')
    ax.set_title(f'{run_title(result)}: {what[1]}')
    ax.grid(alpha=0.3)
    ax.legend(fontsize='small', loc='best')
    return _save(fig, path)


def plot_joint_velocities(result: RunResult, path: str | Path) -> Path:
    """Joint velocities vs time with the ± velocity bounds (Figs. 3b, 4b)."""
    what = ('joint velocity', 'joint velocities')
    return _plot_joint_series(
        result, path, 'qdot', result.info.velocity_limit_rad_s, what, 'rad/s'
    )


def plot_joint_torques(result: RunResult, path: str | Path) -> Path:
    """Joint torques vs time with the ± torque bounds (Figs. 6b, 7b)."""
    what = ('joint torque', 'joint torques')
    return _plot_joint_series(result, path, 'tau', result.info.torque_limit_nm, what, 'N m')


def plot_norm_comparison(
    results: Mapping[str, RunResult], path: str | Path, quantity: str = 'qdot'
) -> Path:
    """Euclidean norm of ``quantity`` over time for several labelled runs (Figs. 5, 8).

    Args:
        results: Label -> run, e.g. ``{'collidability': r1, 'conventional': r2}``.
        path: Output PNG.
        quantity: ``'qdot'``, ``'tau'`` or ``'qdot_N'`` (see :data:`NORM_QUANTITIES`).

    Raises:
        InputError: No runs, an unknown quantity, or a run whose series has no row per tick.
    """
    if quantity not in NORM_QUANTITIES:
        raise InputError('quantity', quantity, f'must be one of {", ".join(NORM_QUANTITIES)}')
    if not results:
        raise InputError('results', results, 'needs at least one run to compare')
    what, ylabel = NORM_QUANTITIES[quantity]
    fig = new_figure(8.0, 4.5)
    ax = fig.add_subplot()
    for label, result in results.items():
        values = series(result, quantity)
        if values.ndim != 2 or values.shape[1] == 0:
            raise InputError(quantity, values.shape, f'run {label!r} has no per-joint series')
        norm = np.linalg.norm(values, axis=1)
        rms = np.sqrt(np.mean(norm**2))
        ax.plot(result.t_s, norm, lw=1.5, label=f'{label} (max {norm.max():.3g}, rms {rms:.3g})')
    scenarios = ', '.join(dict.fromkeys(r.info.name for r in results.values()))
    ax.set_xlabel('time [s]')
    ax.set_ylabel(ylabel)
    ax.set_ylim(bottom=0.0)
    ax.ticklabel_format(axis='y', useOffset=False)
    ax.set_title(f'{scenarios}: {what}')
    ax.grid(alpha=0.3)
    ax.legend(fontsize='small', loc='best')
    return _save(fig, path)


def plot_clearance(result: RunResult, path: str | Path) -> Path:
    """Diagnostics: exact clearance per link, measure value, task and null-space scales."""
    t, clearance = result.t_s, series(result, 'clearance_m')
    fig = new_figure(8.0, 7.0)
    ax_d, ax_m, ax_s = fig.subplots(3, 1, sharex=True, height_ratios=(2, 1, 1))
    if clearance.ndim == 3 and clearance.shape[2] > 0:
        per_link = np.min(clearance, axis=2)
        for i, link in enumerate(result.info.link_names):
            ax_d.plot(t, per_link[:, i], color=f'C{i}', lw=1.5, label=link)
        k = np.unravel_index(np.argmin(per_link), per_link.shape)
        title = f'min clearance {per_link[k]:.3g} m ({result.info.link_names[k[1]]}'
        ax_d.set_title(f'{title}, t = {t[k[0]]:.2f} s)', fontsize='medium')
        ax_d.legend(fontsize='small', loc='best', ncols=2)
    else:
        ax_d.text(0.5, 0.5, 'no obstacles', ha='center', va='center', transform=ax_d.transAxes)
    ax_d.axhline(0.0, color='k', lw=1.0)
    ax_d.set_ylabel('min clearance over obstacles [m]')
    ax_m.plot(t, series(result, 'measure_value'), color='tab:purple', lw=1.5)
    ax_m.set_ylabel(f'{result.info.measure}\nmeasure [1/m]')
    ax_s.plot(t, series(result, 'task_scale'), lw=1.5, label='task scale')
    ax_s.plot(t, series(result, 'null_scale'), '--', lw=1.5, label='null-space scale (Sat)')
    infeasible = np.asarray(result.infeasible, bool)
    if infeasible.shape == t.shape and infeasible.any():
        ax_s.fill_between(t, 0, 1, where=infeasible, color='r', alpha=0.2, label='infeasible')
    ax_s.set_ylim(-0.05, 1.05)
    ax_s.set_ylabel('scale [-]')
    ax_s.set_xlabel('time [s]')
    ax_s.legend(fontsize='small', loc='best')
    for ax in (ax_d, ax_m, ax_s):
        ax.grid(alpha=0.3)
    fig.suptitle(f'{run_title(result)}: clearance and scales')
    return _save(fig, path)


def write_figures(result: RunResult, out_dir: str | Path) -> list[Path]:
    """Write the per-run figures into ``out_dir``; return their paths.

    Files: ``snapshots.png``, ``joint_velocities.png``, ``joint_torques.png`` (dynamic law, or
    whenever the run has a torque per joint and tick) and ``clearance.png``.
    """
    out = Path(out_dir)
    paths = [
        plot_snapshots(result, out / 'snapshots.png'),
        plot_joint_velocities(result, out / 'joint_velocities.png'),
    ]
    if result.info.law == 'dynamic' or np.shape(result.tau) == np.shape(result.qdot):
        paths.append(plot_joint_torques(result, out / 'joint_torques.png'))
    paths.append(plot_clearance(result, out / 'clearance.png'))
    return paths


def write_comparison(results: Mapping[str, RunResult], out_dir: str | Path) -> list[Path]:
    """Write the norm comparisons of labelled runs into ``out_dir``; return their paths.

    Files: ``compare_joint_velocity_norm.png``, ``compare_torque_norm.png`` (if any run uses the
    dynamic law) and ``compare_nullspace_velocity_norm.png``.
    """
    out = Path(out_dir)
    paths = [plot_norm_comparison(results, out / 'compare_joint_velocity_norm.png', 'qdot')]
    if any(r.info.law == 'dynamic' for r in results.values()):
        paths.append(plot_norm_comparison(results, out / 'compare_torque_norm.png', 'tau'))
    nullspace = out / 'compare_nullspace_velocity_norm.png'
    paths.append(plot_norm_comparison(results, nullspace, 'qdot_N'))
    return paths
