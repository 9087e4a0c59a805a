"""Goal sequences: on arrival within tolerance, or at a time; settings validated once."""

from hypothesis import assume, given
from hypothesis import strategies as st
import numpy as np
import pytest

from collidability_ros.core.config.params import SEQUENCER
from collidability_ros.core.config.sequence import Target, TargetSequence, sequencer_settings
from collidability_ros.core.exceptions import ConfigError

POINT = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(tuple)


@given(st.lists(POINT, min_size=1, max_size=5))
def test_on_arrival_each_goal_follows_only_once_the_previous_is_reached(points):
    for a, b in zip(points, points[1:], strict=False):  # next goal not already reached
        assume(np.linalg.norm(np.subtract(a, b)) > 0.05)
    seq = TargetSequence([Target(f't{i}', p) for i, p in enumerate(points)], 0.01)
    far = np.array([10.0, 10.0, 10.0])
    for i, p in enumerate(points):
        assert seq.index == i
        seq.update(0.0, far)  # far from every goal: nothing moves on
        assert seq.index == i and not seq.reached[i]
        seq.update(0.0, np.array(p) + 0.005)  # within tolerance
        assert seq.reached[i]
    assert seq.done and seq.index == len(points) - 1


def test_timed_goals_follow_at_their_time_whatever_the_arm_does():
    seq = TargetSequence(
        [Target('a', (0, 0, 0)), Target('b', (1, 0, 0), 2.0), Target('c', (2, 0, 0), 3.0)], 0.01
    )
    far = np.array([5.0, 5.0, 5.0])
    assert not seq.update(1.9, far) and seq.index == 0
    assert seq.update(2.0, far) and seq.current.name == 'b'
    assert seq.update(10.0, far) and seq.current.name == 'c' and not seq.done
    seq.update(10.0, np.array([2.0, 0.0, 0.0]))
    assert seq.done and seq.reached == [False, False, True]


def test_settings_from_parameters_and_one_line_errors():
    values = SEQUENCER.resolve(
        {
            'robot.urdf': 'panda',
            'robot.ellipsoids.fit': 'joints',
            'targets.names': ['up', 'down'],
            'targets.up.position_m': [0.3, 0.0, 0.6],
            'targets.down.position_m': [0.3, 0.0, 0.4],
            'targets.down.time_s': 4.0,
        }
    )
    s = sequencer_settings(values)
    assert [t.name for t in s.targets] == ['up', 'down']
    assert s.targets[1].time_s == 4.0 and s.targets[0].time_s < 0
    assert s.robot.ee_frame
    with pytest.raises(ConfigError) as err:
        SEQUENCER.resolve(
            {'robot.urdf': 'panda', 'robot.ellipsoids.fit': 'joints', 'targets.names': ['a']}
        )
    assert 'targets.a.position_m' in str(err.value)
    with pytest.raises(ConfigError):
        TargetSequence([], 0.01)
    with pytest.raises(ConfigError):
        Target('n', (0.0, float('nan'), 0.0))


def _resolve(**targets):
    given = {'robot.urdf': 'panda', 'robot.ellipsoids.fit': 'joints', 'targets.names': ['a', 'b']}
    given['targets.a.position_m'] = given['targets.b.position_m'] = [0.3, 0.0, 0.5]
    given.update({f'targets.{k}': v for k, v in targets.items()})
    return sequencer_settings(SEQUENCER.resolve(given))


def test_a_goal_orientation_is_normalised_and_the_others_hold_the_start_orientation():
    s = _resolve(**{'b.orientation_xyzw': [0.0, 0.0, 0.7071, 0.7071]})
    assert s.targets[0].xyzw is None
    np.testing.assert_allclose(s.targets[1].xyzw, [0.0, 0.0, 2**-0.5, 2**-0.5], atol=1e-15)
    assert np.linalg.norm(s.targets[1].xyzw) == pytest.approx(1.0, abs=1e-15)
    seq = TargetSequence(list(s.targets), 0.01)
    assert seq.current_xyzw is None  # before the first joint state: nothing to hold
    seq.hold_xyzw = (1.0, 0.0, 0.0, 0.0)
    assert seq.current_xyzw == (1.0, 0.0, 0.0, 0.0)  # a: no orientation of its own
    seq.update(0.0, np.array([0.3, 0.0, 0.5]))
    assert seq.index == 1 and seq.current_xyzw == s.targets[1].xyzw  # b: its own


@pytest.mark.parametrize(
    ('value', 'allowed'),
    [
        ([0.0, 0.0, 1.0], 'length 4'),  # the schema: 4 values
        ([0.0, 0.0, 0.5, 0.5], 'norm 1'),
        ([1.0, 1.0, 1.0, 1.0], 'norm 1'),
        ([0.0, float('nan'), 0.0, 1.0], 'double array'),  # the schema: finite values
    ],
)
def test_a_bad_goal_orientation_is_a_one_line_error_naming_it(value, allowed):
    with pytest.raises(ConfigError) as err:
        _resolve(**{'a.orientation_xyzw': value})
    text = str(err.value)
    assert 'targets.a.orientation_xyzw' in text and allowed in text and '\n' not in text
