"""Joint command interfaces: wire order is a permutation of the model's, validated once."""

from hypothesis import given
from hypothesis import strategies as st
import numpy as np
import pytest

from collidability_ros.core.commands.command_io import CommandIO, command_io
from collidability_ros.core.exceptions import ConfigError

MODEL = ('a', 'b', 'c', 'd', 'e')


@given(st.permutations(MODEL), st.lists(st.floats(-10, 10), min_size=5, max_size=5))
def test_wire_order_round_trips_and_puts_each_value_under_its_name(wire, values):
    io = command_io('x.command_out', 'float64_multi_array', 't', wire, MODEL)
    x = np.array(values)
    on_wire = io.to_wire(x)
    assert dict(zip(io.joints, on_wire, strict=True)) == dict(zip(MODEL, x, strict=True))
    np.testing.assert_array_equal(io.to_model(on_wire), x)


def test_default_order_is_the_models():
    io = command_io('x.command_out', 'joint_state', 'joint_command', None, MODEL)
    assert io.joints == MODEL and io.index == tuple(range(5))
    assert CommandIO().type == 'joint_state'


@pytest.mark.parametrize(
    ('kind', 'topic', 'joints', 'field'),
    [
        ('twist', 't', None, 'x.command_out.type'),
        ('joint_state', '', None, 'x.command_out.topic'),
        ('joint_state', 't', ('a', 'b'), 'x.command_out.joints'),
        ('joint_state', 't', ('a', 'b', 'c', 'd', 'd'), 'x.command_out.joints'),
        ('joint_state', 't', ('a', 'b', 'c', 'd', 'z'), 'x.command_out.joints'),
    ],
)
def test_bad_settings_name_the_parameter(kind, topic, joints, field):
    with pytest.raises(ConfigError) as err:
        command_io('x.command_out', kind, topic, joints, MODEL)
    assert field in str(err.value) and '\n' not in str(err.value)
