"""Drawing helpers shared by the figures and the animation (no pyplot, no global state).

Figures are plain :class:`matplotlib.figure.Figure` objects rendered by Agg when saved, so the
plots never touch a display or the pyplot backend.
"""

from __future__ import annotations

from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon
import numpy as np

from collidability_ros.core.exceptions import InputError
from collidability_ros.core.simulation.run_result import RunResult

__all__ = [
    'ARM_CMAP',
    'SPHERE_CMAP',
    'new_figure',
    'series',
    'sample_ticks',
    'fade_colours',
    'draw_ellipsoid',
    'draw_scene',
    'draw_paths',
    'scene_legend',
    'scene_bounds',
    'set_equal_limits',
    'run_title',
]

ARM_CMAP = 'Blues'
SPHERE_CMAP = 'Reds'
_MESH_U, _MESH_V = np.meshgrid(np.linspace(0.0, 2.0 * np.pi, 13), np.linspace(0.0, np.pi, 7))
_UNIT_SPHERE = np.stack(
    [np.cos(_MESH_U) * np.sin(_MESH_V), np.sin(_MESH_U) * np.sin(_MESH_V), np.cos(_MESH_V)]
)
_CIRCLE = np.linspace(0.0, 2.0 * np.pi, 49)


def new_figure(width_in: float, height_in: float) -> Figure:
    """A constrained-layout figure of the given size [inch], detached from pyplot."""
    return Figure(figsize=(width_in, height_in), layout='constrained')


def series(result: RunResult, name: str) -> np.ndarray:
    """The time series ``name`` of ``result``; raise if it has no row per tick."""
    values = np.asarray(getattr(result, name))
    if result.ticks == 0:
        raise InputError('t_s', result.t_s, 'the run has no ticks to plot')
    if values.ndim == 0 or len(values) != result.ticks:
        raise InputError(
            name, values.shape, f'expected one row per tick ({result.ticks} ticks in t_s)'
        )
    return values


def sample_ticks(ticks: int, count: int) -> np.ndarray:
    """At most ``count`` tick indices spread evenly over ``ticks``, first and last included."""
    if count < 1:
        raise InputError('count', count, 'must be at least 1')
    return np.unique(np.linspace(0, ticks - 1, min(count, ticks)).round().astype(int))


def fade_colours(cmap: str, count: int) -> np.ndarray:
    """``count`` RGBA colours of colormap ``cmap`` from light (early) to dark (late)."""
    from matplotlib import colormaps

    return colormaps[cmap](np.linspace(0.35, 1.0, count) if count > 1 else [1.0])


def draw_ellipsoid(ax, p_W, R_WE, a: float, b: float, colour, dims=(0, 1), alpha=0.25) -> list:
    """Draw the ellipsoid with centre ``p_W``, axes ``R_WE`` and semi-axes (a, b, b) [m].

    Column 0 of ``R_WE`` is the axis of semi-axis ``a``. On a 3D axes it is a translucent
    surface; on a 2D axes it is its exact orthographic shadow on the world coordinates ``dims``
    (the outline of the ellipse with shape matrix ``P R diag(a², b², b²) R^T P^T``).
    A sphere of radius r is the case ``R_WE = I, a = b = r``. Returns the artists drawn.
    """
    p_W, R_WE = np.asarray(p_W, float), np.asarray(R_WE, float)
    if ax.name == '3d':
        x, y, z = p_W[:, None, None] + np.einsum('ij,jkl->ikl', R_WE * [a, b, b], _UNIT_SPHERE)
        return [ax.plot_surface(x, y, z, color=colour, alpha=alpha, linewidth=0, shade=True)]
    rows = list(dims)
    shape = (R_WE * [a, b, b]) @ (R_WE * [a, b, b]).T
    L = np.linalg.cholesky(shape[np.ix_(rows, rows)] + 1e-12 * np.eye(2))
    outline = p_W[rows, None] + L @ np.stack([np.cos(_CIRCLE), np.sin(_CIRCLE)])
    patch = Polygon(outline.T, facecolor=colour, edgecolor=colour, alpha=alpha, linewidth=0.8)
    return [ax.add_artist(patch)]  # not add_patch: limits are set explicitly, and this is fast


def _coords(ax, points: np.ndarray, dims) -> list[np.ndarray]:
    """Columns of (…, 3) ``points`` to plot on ``ax``: all three in 3D, else ``dims``."""
    return [points[..., i] for i in ((0, 1, 2) if ax.name == '3d' else dims)]


def draw_scene(ax, result: RunResult, k: int, arm_colour, sphere_colour, dims=(0, 1)) -> list:
    """Draw the arm (chain polyline, link ellipsoids) and the spheres at tick ``k``."""
    artists = ax.plot(*_coords(ax, result.chain_W[k], dims), '-o', color=arm_colour, lw=1.8, ms=3)
    for p_WC, R_WE, (a, b) in zip(result.p_WC[k], result.R_WE[k], result.semi_axes_m, strict=True):
        artists += draw_ellipsoid(ax, p_WC, R_WE, a, b, arm_colour, dims, alpha=0.18)
    for p_WO, r in zip(result.obstacle_p_W[k], result.obstacle_radius_m, strict=True):
        artists += draw_ellipsoid(ax, p_WO, np.eye(3), r, r, sphere_colour, dims, alpha=0.3)
    return artists


def draw_paths(ax, result: RunResult, dims=(0, 1)) -> None:
    """Draw the desired (x_d, dashed) and actual (x_e, solid) end-effector paths."""
    ax.plot(*_coords(ax, result.x_d, dims), '--', color='k', lw=1.2)
    ax.plot(*_coords(ax, result.x_e, dims), '-', color='tab:green', lw=1.5)


def scene_legend(ax, times_s: tuple[float, float] | None = None, **kwargs) -> None:
    """Legend of :func:`draw_scene` and :func:`draw_paths`; ``times_s`` notes the fading."""
    arm, sphere = fade_colours(ARM_CMAP, 1)[0], fade_colours(SPHERE_CMAP, 1)[0]
    handles = [
        Line2D([], [], color=arm, marker='o', ms=3, label='arm (joints, link ellipsoids)'),
        Patch(color=sphere, alpha=0.5, label='spherical obstacles'),
        Line2D([], [], color='k', ls='--', label='desired path $x_d$'),
        Line2D([], [], color='tab:green', label='actual path $x_e$'),
    ]
    title = None if times_s is None else 'light → dark: t = {:.2f} … {:.2f} s'.format(*times_s)
    ax.legend(handles=handles, title=title, fontsize='small', title_fontsize='small', **kwargs)


def scene_bounds(result: RunResult, ticks: np.ndarray | None = None) -> np.ndarray:
    """Lower and upper corners (2, 3) [m] of everything drawn at ``ticks`` (default: all)."""
    k = slice(None) if ticks is None else ticks
    a = np.max(result.semi_axes_m, initial=0.0)
    r = np.asarray(result.obstacle_radius_m)[None, :, None]
    points = [
        result.chain_W[k].reshape(-1, 3),
        result.x_d.reshape(-1, 3),
        result.x_e.reshape(-1, 3),
        (result.p_WC[k] - a).reshape(-1, 3),
        (result.p_WC[k] + a).reshape(-1, 3),
        (result.obstacle_p_W[k] - r).reshape(-1, 3),
        (result.obstacle_p_W[k] + r).reshape(-1, 3),
    ]
    points = np.concatenate(points)
    points = points[np.all(np.isfinite(points), axis=1)]
    return np.stack([points.min(axis=0), points.max(axis=0)])


def set_equal_limits(ax, bounds: np.ndarray, dims=(0, 1), margin=0.05) -> None:
    """Limits around ``bounds`` (2, 3) [m] with one scale on every axis (3D or ``dims`` in 2D).

    A range under a tenth of the largest is widened to it, so a flat scene keeps a usable box.
    """
    dims = [0, 1, 2] if ax.name == '3d' else list(dims)
    low, high = bounds[:, dims]
    half = np.maximum((high - low) / 2.0, 0.1 * np.max(high - low) / 2.0 + 1e-3) * (1.0 + margin)
    centre = (low + high) / 2.0
    setters = (ax.set_xlim, ax.set_ylim, getattr(ax, 'set_zlim', None))
    for setter, c, h in zip(setters, centre, half, strict=False):  # no z in 2D
        setter(c - h, c + h)
    if ax.name == '3d':
        ax.set_box_aspect(half, zoom=0.9)  # zoom < 1 keeps the tick labels inside
    else:
        ax.set_aspect('equal', adjustable='box')


def run_title(result: RunResult) -> str:
    """'<scenario>: <law> law, <measure> measure'."""
    info = result.info
    return f'{info.name}: {info.law} law, {info.measure} measure'
