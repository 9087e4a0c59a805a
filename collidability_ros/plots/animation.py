"""GIF animation of a run: the arm and the spheres over time in a top and a side view."""

from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from PIL import Image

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

__all__ = ['write_animation']

_VIEWS = (((0, 1), 'top view (x-y)', 'y [m]'), ((0, 2), 'side view (x-z)', 'z [m]'))


def write_animation(
    result: RunResult, path: str | Path, fps: int = 20, max_frames: int = 80
) -> Path:
    """Write a GIF of the arm and the spheres at up to ``max_frames`` evenly spaced ticks.

    The static parts (axes, legend, paths x_d and x_e) are rendered once; each frame restores
    that background and draws only the arm, the spheres and the clock on it (blitting), so a
    2000-tick run renders in a few seconds. Frames are written by Pillow as matplotlib's
    ``PillowWriter`` does, whose ``grab_frame`` would re-render the whole figure every frame.
    Every frame is labelled with its number, so Pillow never merges two frames into one.
    Returns ``path``.
    """
    if fps < 1:
        raise InputError('fps', fps, 'must be at least 1 frame per second')
    ticks = sample_ticks(len(series(result, 'chain_W')), max_frames)
    arm, sphere = fade_colours(ARM_CMAP, 1)[0], fade_colours(SPHERE_CMAP, 1)[0]
    bounds = scene_bounds(result)
    fig = new_figure(9.0, 4.6)
    fig.set_dpi(80)
    axes = fig.subplots(1, 2)
    for ax, (dims, title, ylabel) in zip(axes, _VIEWS, strict=True):
        draw_paths(ax, result, dims)
        set_equal_limits(ax, bounds, dims)
        ax.set(title=title, xlabel='x [m]', ylabel=ylabel)
        ax.grid(alpha=0.3)
    scene_legend(axes[0], loc='best')
    fig.suptitle(run_title(result))
    clock = axes[1].text(
        0.98, 0.97, '', ha='right', va='top', transform=axes[1].transAxes, animated=True
    )
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    frames = []
    for i, k in enumerate(ticks):
        canvas.restore_region(background)
        for ax, (dims, _, _) in zip(axes, _VIEWS, strict=True):
            for artist in draw_scene(ax, result, k, arm, sphere, dims):
                ax.draw_artist(artist)
                artist.remove()
        clock.set_text(f't = {result.t_s[k]:.3f} s   (frame {i + 1}/{len(ticks)})')
        axes[1].draw_artist(clock)
        rgba = canvas.buffer_rgba()
        frame = Image.frombuffer('RGBA', canvas.get_width_height(), rgba).convert('RGB')
        frames.append(frame.quantize(method=Image.Quantize.FASTOCTREE))  # GIF palette, fast
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(
        path, save_all=True, append_images=frames[1:], duration=round(1000 / fps), loop=0
    )
    return path
