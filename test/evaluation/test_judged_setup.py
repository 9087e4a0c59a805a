"""The judge's own reading of a parameter file's robot: files, meshes, locked joints, scene.

Expected values come from the URDF's text (its <mimic> tag) and from the inputs themselves.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from collidability_ros.core.exceptions import ConfigError, ModelError
from collidability_ros.evaluation.judge import example_robot_data_share
from collidability_ros.evaluation.judged_setup import find_mesh, judged_setup

PANDA_URDF = (
    example_robot_data_share() / 'example-robot-data/robots/panda_description/urdf/panda.urdf'
)


def _values(urdf: str, **plant) -> dict:
    """The resolved values judged_setup reads (as Scenario.values holds them)."""
    return {
        'obstacle_tracker': {
            'obstacles.names': ['a'],
            'obstacles.a.position_m': [1.0, 2.0, 3.0],
            'obstacles.a.velocity_m_s': [0.0, -0.5, 0.0],
            'obstacles.a.radius_m': 0.1,
        },
        'redundancy_controller': {
            'law': 'kinematic',
            'plane.enabled': True,
            'plane.normal': [0.0, 0.0, 2.0],
            'plane.offset_m': -0.1,
            'self_collision.srdf': '',
            'safety.enabled': False,
        },
        'simulated_plant': {
            'robot.urdf': urdf,
            'robot.srdf': None,
            'robot.package_dirs': None,
            'robot.gravity_m_s2': [0.0, 0.0, -9.81],
            **plant,
        },
    }


def test_a_mimic_joint_follows_its_locked_leader(tmp_path):
    """panda_finger_joint2 mimics joint 1 (multiplier 1 in panda.urdf): locked with it."""
    (tmp_path / 'panda.urdf').write_text(PANDA_URDF.read_text())
    values = _values(
        'panda.urdf',
        **{
            'robot.locked_joints.names': ['panda_finger_joint1'],
            'robot.locked_joints.positions_rad': [0.02],
        },
    )
    setup = judged_setup(values, tmp_path / 'my_robot.yaml')
    assert dict(setup.locked) == {'panda_finger_joint1': 0.02, 'panda_finger_joint2': 0.02}
    assert setup.urdf_path == tmp_path / 'panda.urdf' and setup.srdf_path is None
    # The sphere's true motion and the plane, normalised, as the file gives them.
    (sphere,) = setup.spheres
    assert sphere.at(2.0).tolist() == [1.0, 1.0, 3.0] and sphere.radius_m == 0.1
    assert setup.plane[0].tolist() == [0.0, 0.0, 1.0] and setup.plane[1] == -0.1


def test_a_mesh_found_nowhere_names_the_uri_and_the_directories(tmp_path):
    urdf = tmp_path / 'arm.urdf'
    with pytest.raises(ModelError, match='missing_description/meshes/a.stl') as caught:
        find_mesh('package://missing_description/meshes/a.stl', urdf, (tmp_path / 'pkgs',))
    message = str(caught.value)
    assert str(tmp_path / 'pkgs') in message and 'robot.package_dirs' in message
    (tmp_path / 'meshes').mkdir()
    (tmp_path / 'meshes' / 'b.stl').write_bytes(b'')
    assert find_mesh('meshes/b.stl', urdf, ()) == tmp_path / 'meshes' / 'b.stl'
    with pytest.raises(ModelError, match='not found at'):
        find_mesh('meshes/c.stl', urdf, ())


def test_a_missing_urdf_is_the_parameter_naming_it(tmp_path):
    with pytest.raises(ConfigError, match='simulated_plant.robot.urdf'):
        judged_setup(_values('nowhere.urdf'), tmp_path / 'my_robot.yaml')


def test_the_judge_loads_what_the_setup_found():
    setup = judged_setup(_values(str(PANDA_URDF)), Path('my_robot.yaml'))
    assert len(setup.meshes) == 9  # link0-7 and the hand: STL files
    judge = setup.judge
    assert judge is setup.judge  # built once
    assert len(judge.object_names) == 17
