"""Figures and animations of runs (optional extra: needs matplotlib and Pillow).

Importing this package is cheap: matplotlib is imported on first use of a name below, and
pyplot never (figures are rendered by Agg, without a display).
"""

from __future__ import annotations

from importlib import import_module

__all__ = [
    'plot_snapshots',
    'plot_joint_velocities',
    'plot_joint_torques',
    'plot_norm_comparison',
    'plot_clearance',
    'write_figures',
    'write_comparison',
    'write_animation',
]

_MODULE = {name: 'figures' for name in __all__} | {'write_animation': 'animation'}


def __getattr__(name: str):
    """Import the plotting module that defines ``name`` on first access."""
    if name not in _MODULE:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    return getattr(import_module(f'{__name__}.{_MODULE[name]}'), name)


def __dir__() -> list[str]:
    """The public names, for tab completion."""
    return sorted(__all__)
