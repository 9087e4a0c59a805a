"""Scenario files: validation at load time names the parameter, the value and what is allowed."""

from pathlib import Path
import re

import numpy as np
import pinocchio as pin
import pytest
import yaml

from collidability_ros.core.config.scenario import load_scenario, parse_overrides
from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.model.description import NAMED_ROBOTS, paper_arm_urdf_path
from collidability_ros.core.simulation.simulator import simulate

CONFIG = Path(__file__).resolve().parents[3] / 'config'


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


# --- Real robots (issue 8): named robots, locked joints, limits, paths, errors -----------------


def robot_scenario(tmp_path, robot: dict, plant: dict | None = None, controller=None) -> Path:
    """The paper kinematic file with another robot in both nodes (and extra plant values)."""
    document = yaml.safe_load((CONFIG / 'paper_kinematic.yaml').read_text())
    for node in ('redundancy_controller', 'simulated_plant'):
        section = document[node]['ros__parameters']
        section['robot'] = {
            'gravity_m_s2': [0.0, 0.0, -9.81],
            'ellipsoids': {'fit': 'joints'},
            **robot,
        }
        section.pop('velocity_limit_rad_s', None)
        section.pop('torque_limit_nm', None)
        section.get('kinematic', {}).pop('velocity_limit_rad_s', None)
    document['simulated_plant']['ros__parameters'].update(plant or {})
    document['redundancy_controller']['ros__parameters'].update(controller or {})
    target = tmp_path / 'robot.yaml'
    target.write_text(yaml.safe_dump(document))
    return target


PANDA_Q0 = [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8]


def test_named_panda_presets_frame_fingers_and_urdf_limits(tmp_path):
    path = robot_scenario(tmp_path, {'urdf': 'panda'}, {'initial_position_rad': PANDA_Q0})
    scenario = load_scenario(path)
    robot = scenario.controller.robot
    assert robot.ee_frame == 'panda_hand_tcp' and robot.nv == 7
    assert set(robot.locked_joints) == {'panda_finger_joint1', 'panda_finger_joint2'}
    assert robot.srdf_path.name == 'panda.srdf'
    # Left out of the parameters, the limits are the URDF's (the wrist: 2.61 rad/s, 12 N m).
    velocity = scenario.controller.controller.kinematic.velocity_limit_rad_s
    assert velocity == (2.175,) * 4 + (2.61,) * 3
    assert scenario.plant.plant.torque_limit_nm == (87.0,) * 4 + (12.0,) * 3
    assert scenario.plant.robot.joint_names == robot.joint_names


def test_explicit_parameters_override_the_preset(tmp_path):
    robot = {
        'urdf': 'panda',
        'ee_frame': 'panda_hand',
        'locked_joints': {'names': ['panda_joint7'], 'positions_rad': [0.5]},
    }
    scenario = load_scenario(
        robot_scenario(tmp_path, robot, {'initial_position_rad': PANDA_Q0[:6]})
    )
    robot_model = scenario.plant.robot
    assert robot_model.ee_frame == 'panda_hand' and robot_model.nv == 6
    assert robot_model.locked_joints['panda_joint7'] == 0.5
    assert 'panda_finger_joint1' in robot_model.locked_joints  # the preset's stay


def test_kinova_initial_positions_are_angles(tmp_path):
    angles = [1.57, 3.0, 4.7, 0.0, 2.4, 0.0]
    path = robot_scenario(tmp_path, {'urdf': 'kinova'}, {'initial_position_rad': angles})
    scenario = load_scenario(path)
    assert scenario.plant.q0.shape == (9,)
    assert np.allclose(scenario.plant.robot.positions(scenario.plant.q0), angles)
    nine = [1.0, 0.0, 3.0, 4.7, 1.0, 0.0, 2.4, 1.0, 0.0]
    with pytest.raises(ConfigError) as err:
        load_scenario(robot_scenario(tmp_path, {'urdf': 'kinova'}, {'initial_position_rad': nine}))
    message = str(err.value)
    assert 'simulated_plant.initial_position_rad' in message and '6 values' in message
    assert 'j2s6s200_joint_1' in message and 'not (cos, sin)' in message


def test_wrong_number_of_initial_positions_names_the_joints_and_locked_ones(tmp_path):
    nine = PANDA_Q0 + [0.0, 0.0]
    with pytest.raises(ConfigError) as err:
        load_scenario(robot_scenario(tmp_path, {'urdf': 'panda'}, {'initial_position_rad': nine}))
    message = str(err.value)
    assert "'simulated_plant.initial_position_rad'" in message and '7 values' in message
    assert 'panda_joint7' in message and 'panda_finger_joint1' in message and '\n' not in message


def test_unknown_ee_frame_is_blamed_on_robot_ee_frame_with_valid_frames(tmp_path):
    path = robot_scenario(
        tmp_path, {'urdf': 'panda', 'ee_frame': 'nose'}, {'initial_position_rad': PANDA_Q0}
    )
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    assert err.value.name == 'redundancy_controller.robot.ee_frame'
    assert err.value.value == 'nose'
    assert 'panda_hand_tcp' in err.value.allowed and '\n' not in str(err.value)


def test_bad_command_line_value_is_reported_as_from_the_command_line(tmp_path):
    overrides = parse_overrides(['redundancy_controller.control_rate_hz:=-5.0'])
    with pytest.raises(ConfigError) as err:
        load_scenario(CONFIG / 'paper_kinematic.yaml', overrides)
    assert 'command line' in str(err.value) and 'paper_kinematic.yaml' not in str(err.value)
    overrides = parse_overrides(['simulated_plant.robot.ee_frame:=nose'])
    with pytest.raises(ConfigError, match='simulated_plant.robot.ee_frame.*command line'):
        load_scenario(CONFIG / 'paper_kinematic.yaml', overrides)
    # A bad value in the file is still the file's.
    path = write_modified(tmp_path, 'redundancy_controller', 'control_rate_hz', -5.0)
    with pytest.raises(ConfigError, match='scenario.yaml'):
        load_scenario(path, parse_overrides(['redundancy_controller.measure:=none']))


def test_urdf_path_is_relative_to_the_parameter_file(tmp_path, monkeypatch):
    (tmp_path / 'robots').mkdir()
    (tmp_path / 'robots' / 'arm.urdf').write_text(paper_arm_urdf_path().read_text())
    path = write_modified(tmp_path, 'simulated_plant', 'robot.urdf', 'robots/arm.urdf')
    monkeypatch.chdir(Path('/'))
    assert load_scenario(path).plant.robot.description.urdf_path == tmp_path / 'robots/arm.urdf'
    # On the command line, a relative path is relative to the current directory.
    monkeypatch.chdir(tmp_path / 'robots')
    overrides = parse_overrides(['redundancy_controller.robot.urdf:=arm.urdf'])
    scenario = load_scenario(CONFIG / 'paper_kinematic.yaml', overrides)
    assert scenario.controller.robot.description.urdf_path == tmp_path / 'robots/arm.urdf'


def test_a_command_line_self_collision_srdf_is_relative_to_the_current_directory(
    tmp_path, monkeypatch
):
    # The Kinova file names config/kinova.srdf; a copy that disables every pair, given with -p
    # from its own directory, must be the one read (no pair left to check).
    text = (CONFIG / 'kinova.srdf').read_text()
    links = sorted(set(re.findall(r'link[12]="([^"]+)"', text)))
    every = ''.join(
        f'<disable_collisions link1="{a}" link2="{b}" reason="test"/>'
        for i, a in enumerate(links)
        for b in links[i + 1 :]
    )
    (tmp_path / 'none.srdf').write_text(f'<robot name="kinova">{every}</robot>')
    monkeypatch.chdir(tmp_path)
    overrides = parse_overrides(['redundancy_controller.self_collision.srdf:=none.srdf'])
    scenario = load_scenario(CONFIG / 'kinova_kinematic.yaml', overrides)
    assert scenario.controller.controller.self_collision.pairs == ()
    shipped = load_scenario(CONFIG / 'kinova_kinematic.yaml').controller.controller
    assert shipped.self_collision.pairs


def test_missing_mesh_names_the_uri_the_directories_and_the_parameter(tmp_path, monkeypatch):
    monkeypatch.delenv('ROS_PACKAGE_PATH', raising=False)
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    urdf = paper_arm_urdf_path().read_text()
    urdf = urdf.replace('<cylinder', '<mesh filename="package://my_arm/meshes/l1.stl"/><x', 1)
    (tmp_path / 'arm.urdf').write_text(urdf)
    robot = {'urdf': 'arm.urdf', 'package_dirs': ['pkgs'], 'ee_frame': 'ee'}
    with pytest.raises(ConfigError) as err:
        load_scenario(robot_scenario(tmp_path, robot))
    message = str(err.value)
    assert err.value.name == 'redundancy_controller.robot.package_dirs'
    assert 'package://my_arm/meshes/l1.stl' in message and str(tmp_path / 'pkgs') in message
    assert '\n' not in message


def test_a_joint_without_limits_names_it_and_the_parameter(tmp_path):
    urdf = paper_arm_urdf_path().read_text()
    urdf = urdf.replace('velocity="3.0"', 'velocity="0.0"', 1)  # joint1 loses its limit
    (tmp_path / 'arm.urdf').write_text(urdf)
    with pytest.raises(ConfigError) as err:
        load_scenario(robot_scenario(tmp_path, {'urdf': 'arm.urdf', 'ee_frame': 'ee'}))
    assert err.value.name == 'redundancy_controller.kinematic.velocity_limit_rad_s'
    assert "['joint1']" in err.value.allowed
    controller = {'kinematic': {'velocity_limit_rad_s': [2.0]}}
    plant = {'velocity_limit_rad_s': [2.0, 3.0, 3.0, 3.0]}
    scenario = load_scenario(
        robot_scenario(tmp_path, {'urdf': 'arm.urdf', 'ee_frame': 'ee'}, plant, controller)
    )
    assert scenario.plant.plant.velocity_limit_rad_s == (2.0, 3.0, 3.0, 3.0)


def test_locked_positions_without_names_are_refused(tmp_path):
    robot = {'urdf': 'panda', 'locked_joints': {'positions_rad': [0.1]}}
    with pytest.raises(ConfigError, match='robot.locked_joints.positions_rad'):
        load_scenario(robot_scenario(tmp_path, robot, {'initial_position_rad': PANDA_Q0}))
    robot = {'urdf': 'panda', 'locked_joints': {'names': ['elbow']}}
    with pytest.raises(ConfigError, match='robot.locked_joints.names.*elbow'):
        load_scenario(robot_scenario(tmp_path, robot, {'initial_position_rad': PANDA_Q0}))


def test_a_locked_joint_never_moves_in_closed_loop(tmp_path):
    # Panda with joint 3 locked at 0.3 rad (and the fingers): the run's end-effector path must
    # be the full 9-joint model's with joint 3 at 0.3 and the measured angles of the others.
    robot = {'urdf': 'panda', 'locked_joints': {'names': ['panda_joint3'], 'positions_rad': [0.3]}}
    q0 = [0.0, -0.5, -2.0, 0.0, 1.6, 0.8]
    plant = {'initial_position_rad': q0, 'duration_s': 0.3}
    controller = {'trajectory': {'kind': 'constant_velocity', 'vector': [0.1, 0.1, 0.0]}}
    scenario = load_scenario(robot_scenario(tmp_path, robot, plant, controller))
    result = simulate(scenario)
    assert result.info.joint_names == tuple(f'panda_joint{i}' for i in (1, 2, 4, 5, 6, 7))
    assert result.q.shape[1] == 6
    full = pin.buildModelFromUrdf(str(NAMED_ROBOTS['panda'].urdf_path()))
    data, tcp = full.createData(), full.getFrameId('panda_hand_tcp')
    for k in range(0, len(result.q), 50):
        x = np.concatenate([result.q[k, :2], [0.3], result.q[k, 2:], [0.0, 0.0]])
        pin.framesForwardKinematics(full, data, x)
        assert np.allclose(data.oMf[tcp].translation, result.x_e[k], atol=1e-9)
    moved = np.linalg.norm(result.x_e[-1] - result.x_e[0])
    assert moved > 0.01  # the arm did move
