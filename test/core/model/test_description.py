"""Robot descriptions: named robots, mesh resolution and its errors, mimic joints."""

from pathlib import Path

import pinocchio as pin
import pytest

from collidability_ros.core.exceptions import ModelError
from collidability_ros.core.model.description import (
    NAMED_ROBOTS,
    Mimic,
    RobotDescription,
    package_search_dirs,
)

# A unit tetrahedron as an ASCII STL (4 facets).
STL = """solid t
facet normal 0 0 -1
outer loop
vertex 0 0 0
vertex 0 1 0
vertex 1 0 0
endloop
endfacet
facet normal 0 -1 0
outer loop
vertex 0 0 0
vertex 1 0 0
vertex 0 0 1
endloop
endfacet
facet normal -1 0 0
outer loop
vertex 0 0 0
vertex 0 0 1
vertex 0 1 0
endloop
endfacet
facet normal 1 1 1
outer loop
vertex 1 0 0
vertex 0 1 0
vertex 0 0 1
endloop
endfacet
endsolid t
"""


def urdf_with_mesh(uri: str) -> str:
    return f"""<robot name="one">
  <link name="base"/>
  <link name="arm">
    <inertial><mass value="1"/>
      <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="{uri}"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
</robot>
"""


def write(tmp_path: Path, uri: str) -> Path:
    path = tmp_path / 'robot' / 'one.urdf'
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(urdf_with_mesh(uri))
    return path


def mesh_package(root: Path) -> Path:
    mesh = root / 'mypkg' / 'meshes' / 'tet.stl'
    mesh.parent.mkdir(parents=True)
    mesh.write_text(STL)
    return mesh


@pytest.mark.parametrize('name', sorted(NAMED_ROBOTS))
def test_named_robots_resolve_to_files_with_their_frames(name):
    robot = NAMED_ROBOTS[name]
    description = RobotDescription.load(robot.urdf_path(), robot.srdf_path(), name=name)
    model = description.build_model()
    assert model.existFrame(robot.ee_frame)
    assert all(model.existJointName(j) for j in robot.locked_joints)
    if robot.srdf is not None:
        assert description.srdf_path.is_file()
    # Every collision mesh was found: the geometry has at least one object per moving link.
    geometry = description.build_geometry(model)
    moving = {o.parentJoint for o in geometry.geometryObjects} - {0}
    assert len(moving) == model.njoints - 1


def test_panda_mimic_joint_is_read_from_the_urdf():
    description = RobotDescription.load(NAMED_ROBOTS['panda'].urdf_path())
    assert description.mimics == {
        'panda_finger_joint2': Mimic('panda_finger_joint2', 'panda_finger_joint1', 1.0, 0.0)
    }


def test_package_uri_found_in_a_user_directory(tmp_path):
    mesh = mesh_package(tmp_path / 'pkgs')
    path = write(tmp_path, 'package://mypkg/meshes/tet.stl')
    description = RobotDescription.load(path, package_dirs=[tmp_path / 'pkgs'])
    assert str(mesh.resolve()) in description.urdf_xml
    geometry = description.build_geometry(description.build_model())
    assert geometry.geometryObjects[0].meshPath == str(mesh.resolve())


@pytest.mark.parametrize('variable', ['ROS_PACKAGE_PATH', 'AMENT_PREFIX_PATH'])
def test_package_uri_found_through_ros_environment(tmp_path, monkeypatch, variable):
    root = tmp_path / 'install'
    share = root / 'share' if variable == 'AMENT_PREFIX_PATH' else root
    mesh_package(share)
    monkeypatch.setenv(variable, f'/no/such/dir:{root}')
    description = RobotDescription.load(write(tmp_path, 'package://mypkg/meshes/tet.stl'))
    assert share in package_search_dirs()
    assert str((share / 'mypkg/meshes/tet.stl').resolve()) in description.urdf_xml


def test_relative_mesh_path_is_relative_to_the_urdf(tmp_path, monkeypatch):
    mesh_package(tmp_path / 'robot')
    monkeypatch.chdir(tmp_path)  # not the URDF's directory
    description = RobotDescription.load(write(tmp_path, 'mypkg/meshes/tet.stl'))
    geometry = description.build_geometry(description.build_model())
    assert (
        Path(geometry.geometryObjects[0].meshPath)
        == (tmp_path / 'robot/mypkg/meshes/tet.stl').resolve()
    )


def test_missing_mesh_is_one_line_naming_the_uri_and_the_directories(tmp_path, monkeypatch):
    monkeypatch.delenv('ROS_PACKAGE_PATH', raising=False)
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    path = write(tmp_path, 'package://nopkg/meshes/link0.stl')
    with pytest.raises(ModelError) as err:
        RobotDescription.load(path, package_dirs=[tmp_path / 'mine'])
    message = str(err.value)
    assert '\n' not in message
    assert "'package://nopkg/meshes/link0.stl'" in message
    assert str(tmp_path / 'mine') in message and 'robot.package_dirs' in message


def test_missing_urdf_and_srdf_are_model_errors(tmp_path):
    with pytest.raises(ModelError, match='robot description not found'):
        RobotDescription.load(tmp_path / 'none.urdf')
    path = write(tmp_path, 'package://x/y.stl')
    with pytest.raises(ModelError, match='SRDF not found'):
        RobotDescription.load(path, tmp_path / 'none.srdf')


def test_description_builds_the_same_model_as_pinocchio():
    path = NAMED_ROBOTS['ur5'].urdf_path()
    ours = RobotDescription.load(path).build_model()
    theirs = pin.buildModelFromUrdf(str(path))
    assert list(ours.names) == list(theirs.names)
    assert (ours.nq, ours.nv) == (theirs.nq, theirs.nv)


def test_geometry_loaded_once_is_given_out_as_copies_equal_to_a_fresh_load():
    path = NAMED_ROBOTS['ur5'].urdf_path()
    description = RobotDescription.load(path)
    model = description.build_model()
    first = description.build_geometry(model)
    first.geometryObjects[1].placement.translation[:] += 1.0  # a caller's change stays its own
    second = description.build_geometry(model)
    fresh = pin.buildGeomFromUrdfString(model, description.urdf_xml, pin.GeometryType.COLLISION)
    assert [o.name for o in second.geometryObjects] == [o.name for o in fresh.geometryObjects]
    for ours, theirs in zip(second.geometryObjects, fresh.geometryObjects, strict=True):
        assert ours.placement.isApprox(theirs.placement)
        assert ours.parentJoint == theirs.parentJoint and ours.parentFrame == theirs.parentFrame
    assert not first.geometryObjects[1].placement.isApprox(second.geometryObjects[1].placement)
    # The visual geometry is another load.
    visual = description.build_geometry(model, pin.GeometryType.VISUAL)
    assert visual.ngeoms > 0
