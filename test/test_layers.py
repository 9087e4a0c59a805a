"""The package's layers import downwards only, checked on the import statements of every module.

Layers, bottom up: ``core``; ``messages`` and ``runtime``; ``recording``, ``plots`` and
``evaluation`` (batch runs of the in-process simulator); ``nodes`` and ``cli``. A module may
import its own layer and those below, never one above; ``nodes`` does not import ``cli`` either
(a node never reaches into a console front-end). Every import counts, including the lazy ones
inside functions and ``importlib.import_module('collidability_ros...')``
with a literal name. test/core/test_no_ros_imports.py checks the core's third-party side.

Inside ``core`` the sub-packages have an order of their own, bottom up: ``model`` (the robot and
its world), ``plant``, ``measures``, ``commands``, ``laws``, ``control``, ``config``,
``simulation``; each imports the core's root modules (exceptions, argument checks), itself and
the sub-packages before it. No two core modules import each other, even through others.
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
            'collidability_ros.core.config.scenario',
            False,
            'from ... import runtime\n',
            ['collidability_ros.core.config.scenario imports collidability_ros.runtime'],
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
            'from collidability_ros.nodes import recorder\nfrom ..core.config.scenario import x\n',
            [],
        ),
    ],
)
def test_the_checker_finds_upward_imports(module, is_package, source, expected):
    assert layer_violations(source, module, is_package) == expected


CORE = f'{PACKAGE}.core'
CORE_ORDER = ('model', 'plant', 'measures', 'commands', 'laws', 'control', 'config', 'simulation')


def core_order_violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """The imports of the core module ``module`` that reach a later core sub-package."""
    parts = module.split('.')
    if parts[:2] != CORE.split('.') or len(parts) < 3:
        return []  # the core's own __init__ gathers the public names of every sub-package
    if parts[2] not in CORE_ORDER:
        allowed = set()  # a root module (exceptions, checks, kernels) imports no sub-package
    else:
        allowed = set(CORE_ORDER[: CORE_ORDER.index(parts[2]) + 1])
    found = []
    for name in sorted(imported_modules(source, module, is_package)):
        target = name.split('.')
        if target[:2] == parts[:2] and len(target) > 2 and target[2] in CORE_ORDER:
            if target[2] not in allowed:
                found.append(f'{module} imports {name}')
    return found


def core_files() -> list[Path]:
    return sorted((PACKAGE_DIR / 'core').rglob('*.py'))


def test_every_core_subpackage_has_a_place_in_the_order():
    core_dir = PACKAGE_DIR / 'core'
    subpackages = {p.name for p in core_dir.iterdir() if (p / '__init__.py').is_file()}
    assert subpackages == set(CORE_ORDER)


@pytest.mark.parametrize('path', core_files(), ids=lambda p: module_name(p))
def test_core_module_imports_only_earlier_subpackages(path):
    source = path.read_text()
    assert core_order_violations(source, module_name(path), path.name == '__init__.py') == []


@pytest.mark.parametrize(
    ('module', 'source', 'expected'),
    [
        ('collidability_ros.core.laws.safety', 'from ..model.geometry import geometry_of\n', []),
        (
            'collidability_ros.core.model.geometry',
            'def f():\n    from ..measures import conventional\n',
            [
                'collidability_ros.core.model.geometry imports collidability_ros.core.measures',
                'collidability_ros.core.model.geometry imports '
                'collidability_ros.core.measures.conventional',
            ],
        ),
        (
            'collidability_ros.core.exceptions',
            'from .model.robot import RobotModel\n',
            [
                'collidability_ros.core.exceptions imports collidability_ros.core.model.robot',
                'collidability_ros.core.exceptions imports '
                'collidability_ros.core.model.robot.RobotModel',
            ],
        ),
    ],
)
def test_the_checker_finds_imports_of_later_core_subpackages(module, source, expected):
    assert core_order_violations(source, module, False) == expected


def core_import_graph() -> dict[str, set[str]]:
    """Each core module and the core modules it imports (lazy imports included)."""
    modules = {module_name(p): p for p in core_files()}
    graph = {}
    for name, path in modules.items():
        imported = imported_modules(path.read_text(), name, path.name == '__init__.py')
        # ``from .x import y`` names both ``.x`` and ``.x.y``: keep the names that are modules.
        graph[name] = {m for m in imported if m in modules and m != name}
    return graph


def import_cycle(graph: dict[str, set[str]], skip: set[str]) -> list[str]:
    """One cycle of ``graph`` (as a list of modules, first repeated last), or [] if none."""
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    path: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node] - skip):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return []

    for node in sorted(set(graph) - skip):
        if node not in state and (cycle := visit(node)):
            return cycle
    return []


def test_no_core_modules_import_each_other():
    # Package __init__ files only gather names; a module importing its own package's
    # __init__ is not a dependency of the module on its siblings.
    graph = core_import_graph()
    inits = {name for name in graph if (PACKAGE_DIR.parent / name.replace('.', '/')).is_dir()}
    assert import_cycle(graph, inits) == []


def test_the_cycle_finder_finds_a_cycle():
    graph = {'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}
    assert import_cycle(graph, set()) == ['a', 'b', 'c', 'a']
    assert import_cycle({'a': {'b'}, 'b': set()}, set()) == []
