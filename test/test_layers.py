"""The package's layers import downwards only, checked on the import statements of every module.

Layers, bottom up: ``core``; ``messages`` and ``runtime``; ``recording``, ``plots`` and
``evaluation`` (batch runs of the in-process simulator); ``nodes`` and ``cli``. A module may
import its own layer and those below, never one above; ``nodes`` does not import ``cli`` either
(a node never reaches into a console front-end). Every import counts, including the lazy ones
inside functions and ``importlib.import_module('collidability_ros...')``
with a literal name. test/core/test_no_ros_imports.py checks the core's third-party side.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import collidability_ros

PACKAGE_DIR = Path(collidability_ros.__file__).parent
PACKAGE = 'collidability_ros'

# What each subpackage must never import (of ours).
FORBIDDEN = {
    'core': {'messages', 'runtime', 'recording', 'plots', 'nodes', 'cli'},
    'messages': {'recording', 'plots', 'nodes', 'cli'},
    'runtime': {'recording', 'plots', 'nodes', 'cli'},
    'recording': {'nodes', 'cli'},
    'plots': {'nodes', 'cli'},
    'evaluation': {'nodes', 'cli'},
    'nodes': {'cli'},
    'cli': set(),
}


def module_name(path: Path) -> str:
    """``collidability_ros.x.y`` of a file under the package (``__init__`` is the package)."""
    parts = path.relative_to(PACKAGE_DIR.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def imported_modules(source: str, module: str, is_package: bool) -> set[str]:
    """Absolute names of every module ``source`` (the text of ``module``) imports."""
    # The package a relative import starts from: the module's own for an __init__.
    base = module.split('.') if is_package else module.split('.')[:-1]
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = base[: len(base) - node.level + 1]
                prefix = '.'.join(anchor + ([node.module] if node.module else []))
            else:
                prefix = node.module or ''
            # ``from pkg import sub`` may import the submodule ``pkg.sub``: count both.
            names.add(prefix)
            names |= {f'{prefix}.{alias.name}' for alias in node.names}
        elif (
            isinstance(node, ast.Call)
            and getattr(node.func, 'attr', getattr(node.func, 'id', None)) == 'import_module'
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            names.add(node.args[0].value)
    return names


def layer_violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """The imports of ``module`` that reach into a layer it must not import."""
    parts = module.split('.')
    if len(parts) < 2:
        return []
    forbidden = FORBIDDEN[parts[1]]
    found = []
    for name in sorted(imported_modules(source, module, is_package)):
        target = name.split('.')
        if target[0] == PACKAGE and len(target) > 1 and target[1] in forbidden:
            found.append(f'{module} imports {name}')
    return found


def package_files() -> list[Path]:
    return sorted(PACKAGE_DIR.rglob('*.py'))


def test_every_subpackage_has_a_layer():
    subpackages = {p.name for p in PACKAGE_DIR.iterdir() if (p / '__init__.py').is_file()}
    top_level_modules = {p.name for p in PACKAGE_DIR.glob('*.py')} - {'__init__.py'}
    assert subpackages == set(FORBIDDEN)
    assert top_level_modules == set(), 'a module outside every layer'


@pytest.mark.parametrize('path', package_files(), ids=lambda p: module_name(p))
def test_module_imports_only_its_layer_and_below(path):
    source = path.read_text()
    assert layer_violations(source, module_name(path), path.name == '__init__.py') == []


@pytest.mark.parametrize(
    ('module', 'is_package', 'source', 'expected'),
    [
        (
            'collidability_ros.recording.wire',
            False,
            'def f():\n    from collidability_ros.nodes.conversions import time_msg\n',
            [
                'collidability_ros.recording.wire imports collidability_ros.nodes.conversions',
                'collidability_ros.recording.wire imports '
                'collidability_ros.nodes.conversions.time_msg',
            ],
        ),
        (
            'collidability_ros.nodes.recorder',
            False,
            'from ..cli import sim\n',
            [
                'collidability_ros.nodes.recorder imports collidability_ros.cli',
                'collidability_ros.nodes.recorder imports collidability_ros.cli.sim',
            ],
        ),
        # In a package's __init__, '.' is the package itself: core.messages, not messages.
        ('collidability_ros.core', True, 'from .messages import telemetry\n', []),
        (
            'collidability_ros.core',
            True,
            'from ..messages import telemetry\n',
            [
                'collidability_ros.core imports collidability_ros.messages',
                'collidability_ros.core imports collidability_ros.messages.telemetry',
            ],
        ),
        (
            'collidability_ros.core.config',
            False,
            'from .. import runtime\n',
            ['collidability_ros.core.config imports collidability_ros.runtime'],
        ),
        (
            'collidability_ros.runtime',
            True,
            "import importlib\nimportlib.import_module('collidability_ros.plots.figures')\n",
            ['collidability_ros.runtime imports collidability_ros.plots.figures'],
        ),
        (
            'collidability_ros.cli.sim',
            False,
            'from collidability_ros.nodes import recorder\nfrom ..core.config import x\n',
            [],
        ),
    ],
)
def test_the_checker_finds_upward_imports(module, is_package, source, expected):
    assert layer_violations(source, module, is_package) == expected
