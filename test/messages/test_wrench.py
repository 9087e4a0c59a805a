"""The plant's external_wrench input: frames, values, malformed messages (no DDS)."""

import math

import pytest

from collidability_ros.core.exceptions import InputError
from collidability_ros.messages.wrench import parse_wrench
from collidability_ros.runtime.msgs import WrenchStamped

EE = 'tool0'


def wrench_msg(frame: str, force=(1.0, 2.0, 3.0), torque=(0.1, 0.2, 0.3)) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.frame_id = frame
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = force
    m.x, m.y, m.z = torque
    return msg


@pytest.mark.parametrize(
    ('frame', 'expressed_in'), [('', 'world'), ('world', 'world'), (EE, 'ee')]
)
def test_the_frame_id_says_where_the_wrench_is_expressed(frame, expressed_in):
    wrench = parse_wrench(wrench_msg(frame), EE)
    assert wrench.expressed_in == expressed_in
    assert wrench.force_n == (1.0, 2.0, 3.0) and wrench.torque_nm == (0.1, 0.2, 0.3)


def test_another_frame_is_malformed_input_naming_the_allowed_ones():
    with pytest.raises(InputError, match="'world' or 'tool0'") as err:
        parse_wrench(wrench_msg('base_link'), EE)
    assert err.value.field == 'external_wrench.header.frame_id'


def test_a_non_finite_value_is_malformed_input():
    with pytest.raises(InputError):
        parse_wrench(wrench_msg('world', force=(math.nan, 0.0, 0.0)), EE)
