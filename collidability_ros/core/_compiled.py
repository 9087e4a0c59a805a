"""Lazy access to the compiled kernels of :mod:`._kernels` (private).

Importing :mod:`._kernels` imports Numba and loads (or, the first time, compiles) the kernels,
~0.3 s from the cache. Modules that only need the parameter and result types (configuration,
nodes that never evaluate a measure) should not pay that: the measures call :func:`kernels` at
their first evaluation instead of importing the module at import time.

Cache directory: Numba caches next to the source (``core/__pycache__``) when it can write
there, else in ``$XDG_CACHE_HOME/numba`` (``~/.cache/numba``). When neither is writable (a
read-only install run by a user without a writable home) Numba would silently recompile in
every process (~7 s); :func:`kernels` then sets ``NUMBA_CACHE_DIR`` to a per-user directory in
the temporary directory before loading the kernels. An explicit ``NUMBA_CACHE_DIR`` always wins.
"""

from __future__ import annotations

import os
from pathlib import Path
import sys
import tempfile
from types import ModuleType

import numpy as np

__all__ = ['kernels', 'as_kernel_array', 'call_kernel']

_MODULE: ModuleType | None = None


def kernels() -> ModuleType:
    """The :mod:`._kernels` module, imported on first use."""
    global _MODULE
    if _MODULE is None:
        _ensure_cache_dir()
        from . import _kernels

        _MODULE = _kernels
    return _MODULE


def _writable(directory: Path) -> bool:
    """Whether files can be created in ``directory`` (created if missing), as Numba tests it."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=directory).close()
    except OSError:
        return False
    return True


def _ensure_cache_dir() -> None:
    """Point Numba at a writable cache directory if its defaults are not (module docstring)."""
    if os.environ.get('NUMBA_CACHE_DIR'):
        return
    in_tree = Path(__file__).resolve().parent / '__pycache__'
    user_wide = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache') / 'numba'
    if _writable(in_tree) or _writable(user_wide):
        return
    uid = os.getuid() if hasattr(os, 'getuid') else 'user'
    os.environ['NUMBA_CACHE_DIR'] = str(Path(tempfile.gettempdir()) / f'collidability-numba-{uid}')
    if 'numba' in sys.modules:  # already configured from the environment: read it again
        from numba.core import config

        config.reload_config()


def as_kernel_array(x) -> np.ndarray:
    """``x`` as the kernels take arrays: float64, C-contiguous, writeable (copied if not)."""
    return np.require(x, dtype=np.float64, requirements='CW')


def call_kernel(kernel, arrays, *rest):
    """``kernel(*arrays, *rest)``, again with ``arrays`` through :func:`as_kernel_array` if needed.

    The kernels' explicit signatures reject an array of another dtype or layout with
    ``TypeError`` rather than compiling for it; only then are the arrays converted (copied), so
    the usual call costs nothing extra. ``rest`` (scalars, output arrays) is passed unchanged.
    """
    try:
        return kernel(*arrays, *rest)
    except TypeError:
        return kernel(*(as_kernel_array(x) for x in arrays), *rest)
