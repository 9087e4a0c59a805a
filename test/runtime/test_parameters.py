"""Tests of collidability_ros.runtime.dds.parameters against rclpy's documented semantics.

Expected behaviour follows rclpy's ``rclpy/parameter.py`` and ``Node.declare_parameter`` /
``_apply_descriptor`` / ``_apply_integer_range`` / ``_apply_floating_point_range``.
"""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.runtime.dds.arguments import parse_ros_args, resolve_parameter_overrides
from collidability_ros.runtime.dds.parameters import (
    FloatingPointRange,
    IntegerRange,
    InvalidParameterException,
    InvalidParameterTypeException,
    InvalidParameterValueException,
    Parameter,
    ParameterAlreadyDeclaredException,
    ParameterDescriptor,
    ParameterImmutableException,
    ParameterNotDeclaredException,
    ParameterStore,
    ParameterUninitializedException,
    SetParametersResult,
)

T = Parameter.Type


@pytest.mark.parametrize(
    ('value', 'type_'),
    [
        (None, T.NOT_SET),
        (True, T.BOOL),
        (3, T.INTEGER),
        (3.0, T.DOUBLE),
        ('s', T.STRING),
        ([b'a', b'b'], T.BYTE_ARRAY),
        ([True], T.BOOL_ARRAY),
        ([1, 2], T.INTEGER_ARRAY),
        ((1.0, 2.0), T.DOUBLE_ARRAY),
        (['a'], T.STRING_ARRAY),
        ([], T.BYTE_ARRAY),  # rclpy: vacuously all bytes
    ],
)
def test_type_from_value_as_rclpy(value, type_):
    assert T.from_parameter_value(value) is type_
    assert Parameter('p', value=value).type_ is type_


def test_type_enum_values_are_rcl_interfaces_parameter_type():
    assert [t.value for t in T] == list(range(10))


def test_bad_values_and_mismatched_types():
    with pytest.raises(TypeError):
        T.from_parameter_value([1, 'a'])
    with pytest.raises(TypeError):
        T.from_parameter_value({'a': 1})
    with pytest.raises(ValueError):
        Parameter('p', T.DOUBLE, 1)


def _store_from_file(tmp_path: Path, text: str, fqn: str = '/node') -> tuple[ParameterStore, str]:
    path = tmp_path / 'params.yaml'
    path.write_text(text)
    args = parse_ros_args(['prog', '--ros-args', '--params-file', str(path)])
    return ParameterStore(resolve_parameter_overrides(args, fqn)), str(path)


def test_declare_uses_default_or_override(tmp_path):
    store, _ = _store_from_file(tmp_path, '/**:\n  ros__parameters:\n    rate: 50.0\n')
    assert store.declare('rate', 100.0).value == 50.0
    assert store.declare('other', 7).value == 7
    assert store.has('rate') and not store.has('nope')
    assert store.get('rate') == Parameter('rate', T.DOUBLE, 50.0)
    assert store.describe('rate').type == T.DOUBLE.value
    assert store.declare('ignored', 1.0, ignore_override=True).value == 1.0


def test_int_override_for_double_parameter_is_rejected_naming_the_file(tmp_path):
    store, path = _store_from_file(tmp_path, '/**:\n  ros__parameters:\n    rate: 100\n')
    with pytest.raises(InvalidParameterTypeException, match='decimal point') as info:
        store.declare('rate', 50.0)
    assert info.value.name == 'rate' and info.value.value == 100
    assert info.value.source == path and path in str(info.value)
    assert "expecting type 'DOUBLE'" in str(info.value)


def test_typed_declaration_and_array_override(tmp_path):
    store, _ = _store_from_file(tmp_path, '/**:\n  ros__parameters:\n    q: [0.1, 0.2]\n')
    assert store.declare('q', T.DOUBLE_ARRAY).value == [0.1, 0.2]
    store.declare('unset', T.STRING)
    with pytest.raises(ParameterUninitializedException):
        store.get('unset')
    with pytest.raises(ValueError):
        store.declare('bad', T.NOT_SET)


def test_empty_list_default_is_byte_array_so_double_list_override_fails(tmp_path):
    store, _ = _store_from_file(tmp_path, '/**:\n  ros__parameters:\n    q: [0.1]\n')
    with pytest.raises(InvalidParameterTypeException, match='BYTE_ARRAY'):
        store.declare('q', [])


def test_declaration_errors():
    store = ParameterStore()
    store.declare('a', 1)
    with pytest.raises(ParameterAlreadyDeclaredException):
        store.declare('a', 2)
    with pytest.raises(InvalidParameterException):
        store.declare('', 2)
    with pytest.raises(ParameterNotDeclaredException):
        store.get('b')
    with pytest.warns(UserWarning, match='deprecated'):
        assert store.declare('dyn').type_ is T.NOT_SET
    assert store.get('dyn').value is None  # dynamically typed: readable when unset


def _fp(lo: float, hi: float, step: float = 0.0) -> ParameterDescriptor:
    return ParameterDescriptor(floating_point_range=[FloatingPointRange(lo, hi, step)])


def test_floating_point_range_bounds_steps_and_message(tmp_path):
    store = ParameterStore({'gain': 1.5, 'at_bound': 1.0000001})
    with pytest.raises(InvalidParameterValueException, match='out of range') as info:
        store.declare('gain', 0.5, _fp(0.0, 1.0))
    message = str(info.value)
    assert 'gain' in message and '1.5' in message and '[0.0, 1.0]' in message
    assert store.declare('at_bound', 0.5, _fp(0.0, 1.0)).value == 1.0000001  # rel_tol 1e-6
    assert store.declare('stepped', 0.75, _fp(0.0, 1.0, 0.25)).value == 0.75
    with pytest.raises(InvalidParameterValueException, match='step'):
        store.declare('off_step', 0.3, _fp(0.0, 1.0, 0.25))
    assert store.declare('reversed', 0.5, _fp(1.0, 0.0)).value == 0.5


def test_range_error_names_the_override_source(tmp_path):
    store, path = _store_from_file(tmp_path, '/**:\n  ros__parameters:\n    alpha: 7.0\n')
    with pytest.raises(InvalidParameterValueException) as info:
        store.declare('alpha', 0.5, _fp(0.0, 1.0))
    assert info.value.source == path and info.value.value == 7.0


def test_integer_range():
    d = ParameterDescriptor(integer_range=[IntegerRange(0, 10, 2)])
    store = ParameterStore({'odd': 3, 'high': 12})
    assert store.declare('ok', 4, d).value == 4
    with pytest.raises(InvalidParameterValueException, match='not a valid step'):
        store.declare('odd', 4, d)
    with pytest.raises(InvalidParameterValueException, match='out of range'):
        store.declare('high', 4, d)
    assert store.declare('edge', 10, ParameterDescriptor(integer_range=[IntegerRange(0, 10, 3)]))


@settings(max_examples=200)
@given(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6), st.floats(-2e6, 2e6))
def test_range_property(a, b, x):
    lo, hi = min(a, b), max(a, b)
    store = ParameterStore({'x': x})
    inside = lo <= x <= hi
    try:
        store.declare('x', 0.0, _fp(a, b))
        accepted = True
    except InvalidParameterValueException:
        accepted = False
    if inside:
        assert accepted
    elif accepted:  # only within the relative tolerance of a bound
        assert min(abs(x - lo), abs(x - hi)) <= 1e-6 * max(abs(x), abs(lo), abs(hi))


def test_set_parameters_semantics():
    store = ParameterStore()
    store.declare('a', 1.0)
    store.declare('ro', 'x', ParameterDescriptor(read_only=True))
    assert store.set([Parameter('a', value=2.0)]) == [SetParametersResult(True, '')]
    assert store.get('a').value == 2.0
    (wrong,) = store.set([Parameter('a', value=3)])
    assert not wrong.successful and 'Wrong parameter type' in wrong.reason
    (ro,) = store.set([Parameter('ro', value='y')])
    assert not ro.successful and 'read-only' in ro.reason
    with pytest.raises(ParameterNotDeclaredException):
        store.set([Parameter('zzz', value=1)])
    with pytest.raises(ParameterImmutableException):
        store.undeclare('ro')
    result = store.set_atomically([Parameter('a', value=5.0), Parameter('ro', value='z')])
    assert not result.successful and store.get('a').value == 2.0  # all or nothing


def test_callbacks_can_reject_declarations_and_sets():
    store = ParameterStore()

    def positive(params):
        ok = all(p.value > 0 for p in params)
        return SetParametersResult(successful=ok, reason='' if ok else 'must be > 0')

    store.add_on_set_parameters_callback(positive)
    with pytest.raises(InvalidParameterValueException, match='must be > 0'):
        store.declare('k', -1.0)
    store.declare('k', 1.0)
    (result,) = store.set([Parameter('k', value=-2.0)])
    assert not result.successful and store.get('k').value == 1.0
    store.remove_on_set_parameters_callback(positive)
    assert store.set([Parameter('k', value=-2.0)])[0].successful


def test_prefix_and_declare_parameters():
    store = ParameterStore({'gains.kp': 2.0})
    store.declare_parameters('gains', [('kp', 1.0), ('kd', 0.1)])
    assert {k: p.value for k, p in store.get_by_prefix('gains').items()} == {'kp': 2.0, 'kd': 0.1}
    assert store.get_or('none').type_ is T.NOT_SET


def test_undeclared_overrides_are_reported_with_suggestions(tmp_path):
    text = '/**:\n  ros__parameters:\n    alpha: 1.0\n    alhpa_max: 2.0\n'
    store, path = _store_from_file(tmp_path, text)
    store.declare('alpha', 0.5)
    store.declare('alpha_max', 0.5)
    assert list(store.undeclared_overrides()) == ['alhpa_max']
    with pytest.raises(ConfigError, match='did you mean alpha_max') as info:
        store.check_overrides()
    assert info.value.name == 'alhpa_max' and info.value.source == path
    store.check_overrides(ignore=['alhpa_max'])


def test_plain_and_parameter_list_overrides():
    assert ParameterStore([Parameter('a', value=2)]).declare('a', 1).value == 2
    assert ParameterStore({'a': 3}).declare('a', 1).value == 3


def test_declare_set_and_undeclare_raise_parameter_events_as_rclpy_publishes_them():
    """Rclpy ``Node._set_parameters``: declared -> new, set -> changed, unset -> deleted."""
    events = []
    store = ParameterStore({'gain': 2.0})
    store.on_event = lambda new, changed, deleted: events.append(
        ([p.name for p in new], [(p.name, p.value) for p in changed], [p.name for p in deleted])
    )
    store.declare('gain', 1.0)
    store.declare('typed_only', Parameter.Type.DOUBLE)  # NOT_SET: no event
    store.declare('mode', 'a')
    assert not store.set_atomically([Parameter('gain', value='x')]).successful  # no event
    store.set([Parameter('gain', value=3.0)])
    store.undeclare('mode')
    assert events == [
        (['gain'], [], []),
        (['mode'], [], []),
        ([], [('gain', 3.0)], []),
        ([], [], ['mode']),
    ]
