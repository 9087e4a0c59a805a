"""Parameter schema: per-item groups read only when their condition holds, empty arrays."""

from pathlib import Path

import pytest
import yaml

from collidability_ros.core.config.params import CONTROLLER, PLANT, flatten
from collidability_ros.core.exceptions import ConfigError


@pytest.mark.parametrize('schema', [CONTROLLER, PLANT], ids=lambda s: s.node)
def test_fit_collision_needs_no_explicit_entries(schema):
    # Default names (link1..link4) and no entries: fine for a fit, which ignores them.
    values = schema.resolve({'robot.ellipsoids.fit': 'collision'})
    assert not any(k.startswith('robot.ellipsoids.link1.') for k in values)
    # An empty list of names is a valid value (issue 8 item 5: was 'allowed: string array').
    values = schema.resolve({'robot.ellipsoids.fit': 'collision', 'robot.ellipsoids.names': []})
    assert values['robot.ellipsoids.names'] == ()
    # Entries left over from an explicit setup are accepted and ignored, not 'unknown'.
    given = {'robot.ellipsoids.fit': 'joints', 'robot.ellipsoids.link1.frame': 'link1'}
    assert 'robot.ellipsoids.link1.frame' not in schema.resolve(given)


def test_fit_explicit_still_requires_every_entry():
    with pytest.raises(ConfigError, match='robot.ellipsoids.link1.frame') as err:
        CONTROLLER.resolve({'robot.ellipsoids.fit': 'explicit'})
    assert 'required' in str(err.value)
    values = CONTROLLER.resolve({'robot.ellipsoids.fit': 'explicit', 'robot.ellipsoids.names': []})
    assert values['robot.ellipsoids.names'] == ()


def test_other_arrays_stay_non_empty_and_new_parameters_are_validated():
    with pytest.raises(ConfigError, match='obstacles.names'):
        from collidability_ros.core.config.params import TRACKER

        TRACKER.resolve({'obstacles.names': []})
    with pytest.raises(ConfigError, match='robot.ellipsoids.group'):
        CONTROLLER.resolve({'robot.ellipsoids.group': 'body'})
    with pytest.raises(ConfigError, match='plane.influence_distance_m'):
        CONTROLLER.resolve({'plane.influence_distance_m': 0.0})
    defaults = CONTROLLER.resolve({'robot.ellipsoids.fit': 'collision'})
    assert defaults['plane.enabled'] is False and defaults['self_collision.enabled'] is False


@pytest.mark.parametrize('schema', [CONTROLLER, PLANT])
def test_a_param_dump_file_with_rclpys_own_parameters_resolves(schema):
    """``ros2 param dump`` writes rclpy's use_sim_time and start_type_description_service."""
    path = Path(__file__).resolve().parents[3] / 'config' / 'paper_kinematic.yaml'
    given = flatten(yaml.safe_load(path.read_text())[schema.node]['ros__parameters'])
    dumped = {**given, 'use_sim_time': False, 'start_type_description_service': True}
    assert schema.resolve(dumped) == schema.resolve(given)
    with pytest.raises(ConfigError, match='start_type_description'):
        schema.resolve({**given, 'start_type_description': True})


def test_a_double_given_as_an_integer_is_told_how_to_write_it():
    with pytest.raises(ConfigError, match=r'0\.0 not 0') as err:
        PLANT.resolve({'initial_position_rad': [0, 0.0, 0.0, 0.0]})
    assert 'initial_position_rad' in str(err.value) and '\n' not in str(err.value)
    with pytest.raises(ConfigError, match=r'0\.0 not 0'):
        CONTROLLER.resolve({'alpha_measure': -1})
    with pytest.raises(ConfigError) as err:  # a string is wrong for another reason: no hint
        CONTROLLER.resolve({'alpha_measure': 'fast'})
    assert '0.0 not 0' not in str(err.value)
