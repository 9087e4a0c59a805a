"""Lazy access to the compiled kernels (private): each sub-package's ``_kernels`` module.

The kernels (Numba) live beside the modules that call them: ``model/_kernels.py``,
``measures/_kernels.py`` and ``laws/_kernels.py`` (a kernel module is a sub-package's
``_*kernels.py``), with the helpers they share in :mod:`._kernel_math`. Importing a kernel
module imports Numba and loads (or, the first time, compiles) its kernels, ~0.3 s from the
cache. Modules that only need the parameter and result types (configuration, nodes that never
evaluate a measure) should not pay that: a caller makes ``kernels = lazy_kernels(__package__)``
at import and calls ``kernels()`` at its first evaluation, which imports its own sub-package's
kernel module then.

Compilation and cache: the kernels are compiled at the first import of their module and cached
on disk (``cache=True``): in ``__pycache__`` next to the module when that directory is writable
(a colcon install owned by its user, an editable checkout), else in ``$XDG_CACHE_HOME/numba``
(``~/.cache/numba``). When neither is writable (a read-only install run by a user without a
writable home) Numba would silently recompile in every process (see below);
:func:`lazy_kernels`'s loader then sets ``NUMBA_CACHE_DIR`` to a per-user directory in the
temporary directory before loading the kernels. An explicit ``NUMBA_CACHE_DIR`` always wins.
Measured on a 2-core machine: compiling all kernels takes ~90 s of CPU once per Python and
Numba version (half of it ``laws/_safety_kernels.py``, the filter's; ~50 s with
``compile_all(jobs=2)``); a fresh process importing the controller and evaluating a first
measure from the cache ~0.5 s, of which ~0.15 s is importing Numba and ~0.1-0.15 s loading the
kernels (``first_use`` in ``bench/results_controller.json``).

Stale caches: Numba checks a cached kernel against its own file only, not against the helpers
of other files compiled into it (numba/numba#1833): after :mod:`._kernel_math` or
``model/_kernels.py`` changes, the kernels of ``measures/_kernels.py`` would load their old
code. So before the first kernel module of a process loads, the in-tree cache files of every
kernel module that are older than a file it imports (:mod:`._kernel_math`, the kernel modules
of earlier sub-packages, recursively) are removed: those kernels compile again. Caches
elsewhere (user-wide, ``NUMBA_CACHE_DIR``) are left alone: clear them by hand after editing a
kernel file of a checkout that uses them.
"""

from __future__ import annotations

from collections.abc import Callable
import importlib
import os
from pathlib import Path
import re
import sys
import tempfile
from types import ModuleType

import numpy as np

__all__ = ['lazy_kernels', 'compile_all', 'as_kernel_array', 'call_kernel']

_CORE = __name__.rpartition('.')[0]
_CORE_DIR = Path(__file__).resolve().parent
_SHARED = _CORE_DIR / '_kernel_math.py'
_checked_caches = False


def lazy_kernels(package: str, module_name: str = '_kernels') -> Callable[[], ModuleType]:
    """``kernels()``: the kernel module ``module_name`` of the core sub-package ``package``.

    ``package`` is the caller's ``__package__`` (``collidability_ros.core.model``): a module
    loads the kernels of its own sub-package, whose kernel module imports those of earlier
    sub-packages only. The returned function imports ``<package>.<module_name>`` at its first
    call (after :func:`_prepare_cache`) and returns the module, a closure lookup from then on.

    Raises:
        ValueError: ``package`` is not a core sub-package with that kernel module.
    """
    sub = package.removeprefix(f'{_CORE}.')
    path = _CORE_DIR / sub / f'{module_name}.py'
    if sub == package or '.' in sub or path not in _kernel_files():
        raise ValueError(f'{package!r} is no core sub-package with a kernel module {module_name}')
    name = f'{package}.{module_name}'
    module: ModuleType | None = None

    def kernels() -> ModuleType:
        nonlocal module
        if module is None:
            _prepare_cache(_CORE_DIR / sub)
            module = importlib.import_module(name)
        return module

    kernels.__doc__ = f'The compiled kernels of ``{name}``, imported on first use.'
    return kernels


def _kernel_files() -> list[Path]:
    """The core's kernel modules, ``<sub-package>/_*kernels.py``."""
    return sorted(_CORE_DIR.glob('*/_*kernels.py'))


def _load_file(path: Path) -> str:
    """Load the kernel module of ``path``; its name."""
    return lazy_kernels(f'{_CORE}.{path.parent.name}', path.stem)().__name__


def compile_all(jobs: int = 1, skip: tuple[str, ...] = ()) -> list[str]:
    """Load every kernel module (compiling what the cache lacks); their names, loaded.

    For the scripts that fill the cache before many processes would compile at once
    (``scripts/test.sh``, ``scripts/ci_colcon.sh``, ``scripts/mutations.py``); the list is the
    kernel files on disk. ``jobs`` > 1: that many processes, one module each, the largest files
    first (Numba compiles on one core; the modules do not share compiled code). ``skip``: kernel
    modules left to compile at their first use, named from the core (``'laws._safety_kernels'``).

    Raises:
        ValueError: ``skip`` names a module that is not a kernel module of the core.
    """
    files = _kernel_files()
    names = {f'{p.parent.name}.{p.stem}': p for p in files}
    unknown = sorted(set(skip) - set(names))
    if unknown:
        known = sorted(names)
        raise ValueError(f'compile_all skip={unknown}: not kernel modules; they are {known}')
    files = [p for name, p in names.items() if name not in skip]
    if jobs <= 1:
        return [_load_file(p) for p in files]
    import concurrent.futures  # noqa: PLC0415 (only the cache-filling scripts need it)

    largest_first = sorted(files, key=lambda p: p.stat().st_size, reverse=True)
    with concurrent.futures.ProcessPoolExecutor(jobs) as pool:
        loaded = dict(zip(largest_first, pool.map(_load_file, largest_first), strict=True))
    return [loaded[p] for p in files]


def _writable(directory: Path) -> bool:
    """Whether files can be created in ``directory`` (created if missing), as Numba tests it."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=directory).close()
    except OSError:
        return False
    return True


def _prepare_cache(source_dir: Path) -> None:
    """Point Numba at a writable cache directory if its defaults are not (module docstring).

    Once per process with the in-tree cache, also drop its stale files (:func:`_drop_stale`).
    """
    global _checked_caches
    if os.environ.get('NUMBA_CACHE_DIR'):
        return
    in_tree = source_dir / '__pycache__'
    user_wide = Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache') / 'numba'
    if _writable(in_tree):
        if not _checked_caches:
            _drop_stale(_SHARED, _kernel_files())
            _checked_caches = True
        return
    if _writable(user_wide):
        return
    uid = os.getuid() if hasattr(os, 'getuid') else 'user'
    os.environ['NUMBA_CACHE_DIR'] = str(Path(tempfile.gettempdir()) / f'collidability-numba-{uid}')
    if 'numba' in sys.modules:  # already configured from the environment: read it again
        from numba.core import config

        config.reload_config()


def _imports(path: Path, other: Path) -> bool:
    """Whether the kernel file ``path`` imports ``other`` (:mod:`._kernel_math` or a kernel file).

    Read from the first line of its import statements (``from ..model._kernels import (``,
    ``from . import _kernels``), fast enough for every process's first kernel use.
    """
    sub, stem = other.parent.name, other.stem
    own, root = other.parent == path.parent, path.parent.parent  # root: the core's own modules
    for line in path.read_text().splitlines():
        if not line.startswith(('from ', 'import ')) or not re.search(rf'\b{stem}\b', line):
            continue
        if other.parent == root or re.search(rf'\b{sub}(\.{stem}\b|\s+import\b)', line):
            return True
        if own and re.match(rf'from \.({stem}\b|\s+import\b)', line):
            return True
    return False


def _dependencies(kernel_files: list[Path], shared: Path) -> dict[Path, set[Path]]:
    """The files each kernel file's kernels may be compiled from: what it imports, recursively."""
    direct = {
        path: {o for o in [shared, *kernel_files] if o != path and _imports(path, o)}
        for path in kernel_files
    }
    closure = {path: set(files) for path, files in direct.items()}
    changed = True
    while changed:
        changed = False
        for files in closure.values():
            more = set().union(*(closure.get(f, set()) for f in files)) - files
            if more:
                files |= more
                changed = True
    return closure


def _drop_stale(shared: Path, kernel_files: list[Path]) -> None:
    """Remove the in-tree cache files of ``kernel_files`` older than a file they import.

    Numba names them ``__pycache__/<module>.<function>-<line>.py<version>.nbi`` (the index)
    and ``.nbc`` (the code) next to the module; one it cannot remove is left (a read-only
    directory, which Numba then does not use).
    """
    for path, files in _dependencies(kernel_files, shared).items():
        if not files:
            continue
        newest = max(f.stat().st_mtime for f in files)
        for cached in (path.parent / '__pycache__').glob(f'{path.stem}.*.nb[ic]'):
            try:
                if cached.stat().st_mtime < newest:
                    cached.unlink()
            except OSError:
                continue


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
