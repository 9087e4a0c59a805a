"""Scenario files: validation at load time names the parameter, the value and what is allowed."""

from pathlib import Path

import pytest
import yaml

from collidability_ros.core.config import load_scenario, parse_overrides
from collidability_ros.core.exceptions import ConfigError

CONFIG = Path(__file__).resolve().parents[2] / 'config'


@pytest.mark.parametrize('name', ['paper_kinematic', 'paper_dynamic'])
def test_shipped_scenarios_load(name):
    scenario = load_scenario(CONFIG / f'{name}.yaml')
    assert scenario.controller.robot.nv == 4
    assert scenario.tracker.scripted.count == 2


def write_modified(tmp_path, node, path, value):
    document = yaml.safe_load((CONFIG / 'paper_kinematic.yaml').read_text())
    section = document[node]['ros__parameters']
    *parents, leaf = path.split('.')
    for key in parents:
        section = section.setdefault(key, {})
    section[leaf] = value
    target = tmp_path / 'scenario.yaml'
    target.write_text(yaml.safe_dump(document))
    return target


@pytest.mark.parametrize(
    'node, name, value, needle',
    [
        ('redundancy_controller', 'law', 'fuzzy', "'kinematic'"),
        ('redundancy_controller', 'control_rate_hz', 1000, 'double'),
        ('redundancy_controller', 'control_rate_hz', -5.0, '> 0'),
        ('redundancy_controller', 'alpha_mesure', -0.4, 'known parameter'),
        ('redundancy_controller', 'kinematic.velocity_limit_rad_s', [3.0, 3.0], 'one per joint'),
        ('redundancy_controller', 'collidability.phi_max_rad', 2.0, '<= 1.5707'),
        ('simulated_plant', 'initial_position_rad', [0.0, 0.0], '4 values'),
        ('simulated_plant', 'mode', 'torque', "'velocity' for the kinematic law"),
        ('simulated_plant', 'robot.urdf', '/no/such.urdf', 'existing URDF'),
        ('obstacle_tracker', 'obstacles.oncoming.radius_m', 0.0, '> 0'),
        ('obstacle_tracker', 'obstacles.names', ['oncoming', 'ghost'], 'ghost.position_m'),
    ],
)
def test_bad_values_are_rejected_with_context(tmp_path, node, name, value, needle):
    path = write_modified(tmp_path, node, name, value)
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    message = str(err.value)
    assert needle in message
    if name != 'obstacles.names':
        assert name.split('.')[-1] in message and str(value) in message


def test_missing_section_is_named(tmp_path):
    path = tmp_path / 'scenario.yaml'
    path.write_text('obstacle_tracker:\n  ros__parameters: {}\n')
    with pytest.raises(ConfigError, match='redundancy_controller'):
        load_scenario(path)


def test_not_yaml(tmp_path):
    path = tmp_path / 'scenario.yaml'
    path.write_text('a: [unclosed\n')
    with pytest.raises(ConfigError, match='readable YAML'):
        load_scenario(path)


def test_overrides_apply_last():
    scenario = load_scenario(
        CONFIG / 'paper_kinematic.yaml', {'redundancy_controller': {'measure': 'conventional'}}
    )
    assert scenario.controller.controller.measure == 'conventional'


def test_parse_overrides_reads_values_as_yaml_per_node():
    parsed = parse_overrides(
        [
            'redundancy_controller.alpha_measure:=-0.3',
            'redundancy_controller.measure:=conventional',
            'simulated_plant.q0:=[0.1, 0.2]',
        ]
    )
    assert parsed == {
        'redundancy_controller': {'alpha_measure': -0.3, 'measure': 'conventional'},
        'simulated_plant': {'q0': [0.1, 0.2]},
    }
    scenario = load_scenario(
        CONFIG / 'paper_kinematic.yaml', parse_overrides(['redundancy_controller.measure:=none'])
    )
    assert scenario.controller.controller.measure == 'none'


@pytest.mark.parametrize(
    'item',
    [
        'alpha:=1',
        'nobody.alpha:=1',
        'redundancy_controller.alpha=1',
        'redundancy_controller.x:=[1',
    ],
)
def test_parse_overrides_rejects_naming_the_item(item):
    with pytest.raises(ConfigError, match='-p|redundancy_controller.x'):
        parse_overrides([item])
