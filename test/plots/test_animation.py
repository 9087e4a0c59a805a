"""Tests of collidability_ros.plots.animation: a valid GIF with the expected frames."""

from __future__ import annotations

from PIL import Image, ImageSequence
from plot_helpers import make_run
import pytest

from collidability_ros.core.exceptions import InputError
from collidability_ros.plots import write_animation


@pytest.mark.parametrize(('ticks', 'max_frames', 'frames'), [(200, 12, 12), (5, 80, 5)])
def test_gif_has_one_frame_per_sampled_tick_at_the_given_rate(tmp_path, ticks, max_frames, frames):
    path = write_animation(
        make_run(ticks=ticks), tmp_path / 'run.gif', fps=10, max_frames=max_frames
    )
    with Image.open(path) as gif:
        assert gif.format == 'GIF'
        assert gif.n_frames == frames
        assert {frame.info['duration'] for frame in ImageSequence.Iterator(gif)} == {100}


def test_a_2000_tick_run_is_subsampled_to_max_frames(tmp_path):
    path = write_animation(make_run(ticks=2000, dt=1e-3, law='dynamic'), tmp_path / 'long.gif')
    with Image.open(path) as gif:
        assert gif.n_frames == 80
        first = gif.convert('RGB')
        gif.seek(79)
        assert first.tobytes() != gif.convert('RGB').tobytes()  # the arm moved


def test_bad_rates_and_empty_runs_raise(tmp_path):
    with pytest.raises(InputError, match='frame per second'):
        write_animation(make_run(), tmp_path / 'a.gif', fps=0)
    with pytest.raises(InputError, match='no ticks'):
        write_animation(make_run(ticks=0), tmp_path / 'b.gif')
    with pytest.raises(InputError, match='at least 1'):
        write_animation(make_run(), tmp_path / 'c.gif', max_frames=0)
