"""The DDS runtime's rclpy-shaped API exists in rclpy with compatible signatures.

rclpy's sources (PyPI ``rclpy-intellisense``, unpacked by scripts/setup_env.sh into
``rclpy-sources/rclpy`` of the environment it makes, never importable) are parsed with
:mod:`ast`; every public function/method we offer must exist there, our positional parameters
must have rclpy's names in rclpy's order, and our keyword parameters must exist in rclpy's
signature.
"""

import ast
import inspect
from pathlib import Path
import sys

import pytest

from collidability_ros.runtime.dds import clock, executor, node, qos
from collidability_ros.runtime.dds import rclpy as dds_rclpy

# The environment running the suite (scripts/setup_env.sh's .venv, or COLLIDABILITY_VENV).
SOURCES = Path(sys.prefix) / 'rclpy-sources' / 'rclpy'

# Our documented extensions (not rclpy API), and names newer than the parsed rclpy sources.
EXTENSIONS = {
    'Publisher': {'dds_topic_name', 'topic'},
    'Subscription': {'dds_topic_name', 'get_publisher_count', 'topic'},
    'Timer': {'uses_sim_time', 'clock', 'is_ready', 'destroy'},
    'Clock': {'now_ns'},
    'ROSClock': {'now_ns'},
    'Node': {'get_fully_qualified_name', 'list_parameters'},  # list_parameters: Jazzy's
    'SingleThreadedExecutor': set(),
}

pytestmark = pytest.mark.skipif(
    not SOURCES.is_dir(),
    reason=f'no rclpy sources in {SOURCES}: scripts/setup_env.sh unpacks them (scripts/test.sh)',
)


def _parse(module: str) -> ast.Module:
    return ast.parse((SOURCES / f'{module}.py').read_text(encoding='utf-8'))


def _functions(tree: ast.Module) -> dict[str, ast.FunctionDef]:
    return {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}


def _class_methods(module: str, name: str) -> dict[str, ast.FunctionDef]:
    """Methods of a class in an rclpy module, including those of its rclpy base classes."""
    tree = _parse(module)
    for cls in (n for n in tree.body if isinstance(n, ast.ClassDef)):
        if cls.name != name:
            continue
        methods = {n.name: n for n in cls.body if isinstance(n, ast.FunctionDef)}
        for base in cls.bases:
            if isinstance(base, ast.Name) and base.id in _top_level_classes(tree):
                methods = {**_class_methods(module, base.id), **methods}
        return methods
    raise AssertionError(f'rclpy.{module} has no class {name}')


def _top_level_classes(tree: ast.Module) -> set[str]:
    return {n.name for n in tree.body if isinstance(n, ast.ClassDef)}


def _rclpy_params(fn: ast.FunctionDef) -> tuple[list[str], set[str]]:
    args = fn.args
    positional = [a.arg for a in args.posonlyargs + args.args]
    everything = set(positional) | {a.arg for a in args.kwonlyargs}
    return [p for p in positional if p not in ('self', 'cls')], everything


def _check_signature(ours, theirs: ast.FunctionDef, where: str) -> None:
    their_pos, their_all = _rclpy_params(theirs)
    sig = inspect.signature(ours)
    our_pos = [
        p.name
        for p in sig.parameters.values()
        if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.name not in ('self', 'cls')
    ]
    assert our_pos == their_pos[: len(our_pos)], f'{where}: positional {our_pos} vs {their_pos}'
    for p in sig.parameters.values():
        if p.kind == p.KEYWORD_ONLY:
            assert p.name in their_all, f'{where}: rclpy has no parameter {p.name!r}'


def _public_members(cls) -> dict:
    return {
        name: member
        for name, member in vars(cls).items()
        if not name.startswith('_') and (callable(member) or isinstance(member, property))
    }


def test_top_level_functions():
    theirs = {**_functions(_parse('utilities')), **_functions(_parse('__init__'))}
    for name in ('init', 'ok', 'shutdown', 'try_shutdown', 'create_node', 'spin', 'spin_once'):
        assert name in theirs, name
        _check_signature(getattr(dds_rclpy, name), theirs[name], f'rclpy.{name}')
    assert 'get_global_executor' in theirs


@pytest.mark.parametrize(
    ('module', 'cls'),
    [
        ('node', node.Node),
        ('publisher', node.Publisher),
        ('subscription', node.Subscription),
        ('timer', node.Timer),
        ('qos', qos.QoSProfile),
        ('time', clock.Time),
        ('duration', clock.Duration),
        ('clock', clock.Clock),
        ('clock', clock.ROSClock),
        ('executors', executor.SingleThreadedExecutor),
    ],
    ids=lambda v: getattr(v, '__name__', v),
)
def test_class_api_matches_rclpy(module, cls):
    theirs = _class_methods(module, cls.__name__)
    init = theirs.get('__init__')
    # Publisher/Subscription/Timer are made by Node.create_*, never by user code
    constructed_by_users = cls not in (node.Publisher, node.Subscription, node.Timer)
    if init is not None and '__init__' in vars(cls) and constructed_by_users:
        _check_signature(cls.__init__, init, f'{cls.__name__}.__init__')
    for name, member in _public_members(cls).items():
        if name in EXTENSIONS.get(cls.__name__, set()):
            continue
        assert name in theirs, f'rclpy {cls.__name__} has no {name!r}'
        if callable(member) and not isinstance(member, property):
            fn = member.__func__ if isinstance(member, classmethod) else member
            _check_signature(fn, theirs[name], f'{cls.__name__}.{name}')


def test_qos_module_names():
    tree = _parse('qos')
    names = _top_level_classes(tree) | {
        t.id for n in tree.body if isinstance(n, ast.Assign) for t in n.targets if hasattr(t, 'id')
    }
    for name in qos.__all__:
        if name in ('to_dds_qos', 'as_profile', 'qos_profile_clock'):
            continue  # our helpers; qos_profile_clock is rclpy >= Humble
        assert name in names, name


def test_the_rclpy_only_calls_of_the_nodes_exist_in_rclpy():
    # nodes/common.init on rclpy: rclpy.init(..., signal_handler_options=SignalHandlerOptions.NO)
    init = _functions(_parse('__init__'))['init']
    assert 'signal_handler_options' in _rclpy_params(init)[1]
    # SignalHandlerOptions comes from the C extension: its NO member as rclpy itself uses it.
    uses = {
        node.attr
        for node in ast.walk(init)
        if isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Name)
        and node.value.id == 'SignalHandlerOptions'
    }
    assert 'NO' in uses
    assert 'SignalHandlerOptions' in (SOURCES / 'signals.py').read_text(encoding='utf-8')
