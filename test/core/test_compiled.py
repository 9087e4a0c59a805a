"""The kernel loader (core/_compiled.py): lazy per sub-package, and no stale cache kept.

Numba checks a cached kernel against its own file only; the loader drops the in-tree caches of a
kernel module older than a file it imports. The dependencies it reads from the import lines are
compared here with those ``ast`` finds in the real kernel modules.
"""

import ast
import os
from pathlib import Path
import subprocess
import sys

import pytest

from collidability_ros.core import _compiled

CORE = 'collidability_ros.core'


def test_importing_the_core_loads_no_kernels_and_a_measure_only_its_own():
    code = (
        'import sys\n'
        'import numpy as np\n'
        'import collidability_ros.core\n'
        'from collidability_ros.core.measures.manipulability import manipulability\n'
        "ours = lambda m: m.startswith('collidability_ros') and 'kernel' in m\n"
        "loaded = lambda: sorted(m for m in sys.modules if m == 'numba' or ours(m))\n"
        'print(loaded())\n'
        'manipulability(np.eye(3, 4), np.ones((3, 4)))\n'
        'print(loaded())\n'
    )
    out = subprocess.run(
        [sys.executable, '-c', code], capture_output=True, text=True, check=True
    ).stdout.splitlines()
    assert out[0] == '[]'
    assert ast.literal_eval(out[1]) == [
        f'{CORE}._kernel_math',
        f'{CORE}.measures._kernels',
        f'{CORE}.model._kernels',
        'numba',
    ]


def write(path: Path, text: str, mtime: float) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    os.utime(path, (mtime, mtime))
    return path


def test_a_cache_older_than_a_file_its_module_imports_is_dropped(tmp_path):
    shared = write(tmp_path / '_kernel_math.py', 'import math\n', 100.0)
    model = write(tmp_path / 'model' / '_kernels.py', 'from .._kernel_math import _add\n', 100.0)
    measures = write(
        tmp_path / 'measures' / '_kernels.py',
        'from .._kernel_math import _add\nfrom ..model._kernels import (\n    f,\n)\n',
        100.0,
    )
    laws = write(tmp_path / 'laws' / '_kernels.py', 'import math\n', 100.0)
    files = [laws, measures, model]

    def cached(path: Path, name: str) -> list[Path]:
        return [
            write(path.parent / '__pycache__' / f'{name}.f-1.py311{suffix}', '', 200.0)
            for suffix in ('.nbi', '.1.nbc')
        ]

    caches = {path: cached(path, '_kernels') for path in files}
    others = cached(laws, '_safety_kernels') + cached(model, 'robot')

    def present() -> set[Path]:
        return {p for paths in [*caches.values(), others] for p in paths if p.exists()}

    everything = present()
    _compiled._drop_stale(shared, files)
    assert present() == everything  # nothing newer than the caches
    os.utime(model, (300.0, 300.0))  # the model's kernels change: Numba sees it for their own
    _compiled._drop_stale(shared, files)
    assert present() == everything - set(caches[measures])
    os.utime(shared, (400.0, 400.0))
    _compiled._drop_stale(shared, files)
    assert present() == set(caches[laws]) | set(others)


def ast_imports(path: Path, other: Path, core_dir: Path) -> bool:
    """Whether ``path`` imports ``other``, from its syntax tree (relative imports resolved)."""
    package = path.parent.relative_to(core_dir.parent).parts
    target = '.'.join(other.with_suffix('').relative_to(core_dir.parent).parts)
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else ()
            prefix = '.'.join([*base, *([node.module] if node.module else [])])
            names = {prefix} | {f'{prefix}.{alias.name}' for alias in node.names}
        elif isinstance(node, ast.Import):
            names = {alias.name.removeprefix('collidability_ros.') for alias in node.names}
        else:
            continue
        if target in {n.removeprefix('collidability_ros.') for n in names}:
            return True
    return False


def test_the_import_lines_give_the_dependencies_the_syntax_tree_gives():
    core_dir = Path(_compiled.__file__).resolve().parent
    files = _compiled._kernel_files()
    assert {f.relative_to(core_dir).as_posix() for f in files} >= {
        'model/_kernels.py',
        'measures/_kernels.py',
        'laws/_kernels.py',
    }
    for path in files:
        for other in [_compiled._SHARED, *files]:
            if other != path:
                want = ast_imports(path, other, core_dir)
                assert _compiled._imports(path, other) == want, (path, other)
    deps = _compiled._dependencies(files, _compiled._SHARED)
    assert core_dir / 'model' / '_kernels.py' in deps[core_dir / 'measures' / '_kernels.py']


@pytest.mark.parametrize(
    ('package', 'module_name'),
    [
        (f'{CORE}.config', '_kernels'),
        (CORE, '_kernels'),
        (f'{CORE}.model', 'robot'),
        (f'{CORE}.model.robot', '_kernels'),
        ('numpy', '_kernels'),
    ],
)
def test_lazy_kernels_refuses_what_is_no_kernel_module(package, module_name):
    with pytest.raises(ValueError, match='no core sub-package'):
        _compiled.lazy_kernels(package, module_name)


def test_compile_all_loads_every_kernel_module():
    names = _compiled.compile_all()
    assert {f'{CORE}.{sub}._kernels' for sub in ('model', 'measures', 'laws')} <= set(names)
    assert all(name in sys.modules for name in names)


def test_compile_all_in_processes_names_the_same_modules_in_the_same_order():
    assert _compiled.compile_all(jobs=2) == _compiled.compile_all()


def test_compile_all_leaves_the_skipped_modules_and_refuses_unknown_names():
    every = _compiled.compile_all()
    names = _compiled.compile_all(skip=('laws._safety_kernels',))
    assert names == [name for name in every if name != f'{CORE}.laws._safety_kernels']
    with pytest.raises(ValueError, match=r"skip=\['laws._nope'\]: not kernel modules"):
        _compiled.compile_all(skip=('laws._nope',))
