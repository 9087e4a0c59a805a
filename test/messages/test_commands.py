"""Joint commands in the three ros2_control types: content and round trips (no DDS)."""

from hypothesis import given
from hypothesis import strategies as st
import numpy as np
import pytest

from collidability_ros.core.commands.command_io import command_io
from collidability_ros.core.exceptions import InputError
from collidability_ros.messages import commands
from collidability_ros.messages.conversions import JointOrder, stamp_ns
from collidability_ros.runtime.msgs import Float64MultiArray, JointState, JointTrajectory

MODEL = ('j1', 'j2', 'j3', 'j4')
T_NS = 1_797_000_000_123_456_789
FINITE = st.floats(-50, 50, allow_nan=False)


@given(
    st.sampled_from(('joint_state', 'float64_multi_array', 'joint_trajectory')),
    st.sampled_from(('velocity', 'effort')),
    st.permutations(MODEL),
    st.lists(FINITE, min_size=4, max_size=4),
)
def test_every_type_round_trips_in_any_joint_order(kind, field, wire, values):
    io = command_io('c', kind, 'cmd', wire, MODEL)
    x = np.array(values)
    msg = commands.command_message(io, T_NS, x, field, np.zeros(4), 0.004)
    assert isinstance(msg, commands.message_class(io))
    t_ns, back = commands.parse_command_message(io, JointOrder(MODEL), msg, field, 0)
    assert t_ns == T_NS
    np.testing.assert_array_equal(back, x)


def test_float64_multi_array_is_in_joints_order_as_forward_controllers_read_it():
    io = command_io('c', 'float64_multi_array', 'cmd', ('j3', 'j1', 'j4', 'j2'), MODEL)
    msg = commands.command_message(io, T_NS, np.array([1.0, 2.0, 3.0, 4.0]), 'velocity')
    assert list(msg.data) == [3.0, 1.0, 4.0, 2.0]
    assert msg.layout.dim[0].size == 4 and msg.layout.data_offset == 0


def test_float64_multi_array_without_our_label_answers_at_arrival():
    io = command_io('c', 'float64_multi_array', 'cmd', None, MODEL)
    t_ns, x = commands.parse_command_message(
        io, JointOrder(MODEL), Float64MultiArray(data=[0.0, 1.0, 2.0, 3.0]), 'velocity', 42
    )
    assert t_ns == 42 and list(x) == [0.0, 1.0, 2.0, 3.0]


def test_joint_trajectory_point_content():
    io = command_io('c', 'joint_trajectory', 'cmd', ('j2', 'j1', 'j3', 'j4'), MODEL)
    qdot, q = np.array([0.1, -0.2, 0.3, -0.4]), np.array([1.0, 2.0, 3.0, 4.0])
    dt = 0.004
    msg = commands.command_message(io, T_NS, qdot, 'velocity', q, dt)
    assert isinstance(msg, JointTrajectory) and stamp_ns(msg.header.stamp) == T_NS
    assert list(msg.joint_names) == ['j2', 'j1', 'j3', 'j4'] and len(msg.points) == 1
    point = msg.points[0]
    pairs = zip(point.positions, point.velocities, strict=True)
    by_name = dict(zip(msg.joint_names, pairs, strict=True))
    for i, name in enumerate(MODEL):
        assert by_name[name][1] == qdot[i]
        assert by_name[name][0] == pytest.approx(q[i] + qdot[i] * dt, abs=1e-15)
    assert point.time_from_start.sec == 0 and point.time_from_start.nanosec == 4_000_000
    assert not point.effort
    tau = commands.command_message(io, T_NS, qdot, 'effort', q, dt).points[0]
    assert list(tau.effort) == [-0.2, 0.1, 0.3, -0.4] and not tau.positions


@pytest.mark.parametrize('kind', ['float64_multi_array', 'joint_trajectory', 'joint_state'])
def test_malformed_commands_are_input_errors(kind):
    io = command_io('c', kind, 'cmd', None, MODEL)
    bad = {
        'float64_multi_array': Float64MultiArray(data=[0.0, float('nan'), 0.0, 0.0]),
        'joint_trajectory': JointTrajectory(joint_names=list(MODEL), points=[]),
        'joint_state': JointState(name=['j1', 'j2'], velocity=[0.0, 0.0]),
    }[kind]
    with pytest.raises(InputError):
        commands.parse_command_message(io, JointOrder(MODEL), bad, 'velocity', 0)
