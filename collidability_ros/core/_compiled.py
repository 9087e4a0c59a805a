"""Lazy access to the compiled kernels of :mod:`._kernels` (private).

Importing :mod:`._kernels` imports Numba and loads (or, the first time, compiles) the kernels,
~0.3 s from the cache. Modules that only need the parameter and result types (configuration,
nodes that never evaluate a measure) should not pay that: the measures call :func:`kernels` at
their first evaluation instead of importing the module at import time.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

__all__ = ['kernels', 'as_kernel_array']

_MODULE: ModuleType | None = None


def kernels() -> ModuleType:
    """The :mod:`._kernels` module, imported on first use."""
    global _MODULE
    if _MODULE is None:
        from . import _kernels

        _MODULE = _kernels
    return _MODULE


def as_kernel_array(x) -> np.ndarray:
    """``x`` as the kernels take arrays: float64, C-contiguous, writeable (copied if not)."""
    return np.require(x, dtype=np.float64, requirements='CW')
