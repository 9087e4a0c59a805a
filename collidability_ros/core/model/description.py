"""Robot descriptions: named robots, URDF/SRDF/mesh file resolution, mimic joints.

A :class:`RobotDescription` is a URDF whose mesh URIs are all resolved to existing files, so that
Pinocchio never searches on its own (and never fails with a traceback): every ``package://NAME/
REL`` is looked up as ``DIR/NAME/REL`` in, in this order,

1. the directories given by the user (``robot.package_dirs``, relative to the parameter file),
2. every entry of ``ROS_PACKAGE_PATH``, and ``PREFIX/share`` of every ``AMENT_PREFIX_PATH``
   entry (as ROS 2 installs packages),
3. the share directory of example-robot-data when it is installed (its ``example_robot_data``
   Python module, or the cmeel prefix ``.../cmeel.prefix/share`` next to Pinocchio),

``file://PATH`` and plain paths are taken relative to the URDF's own directory. A mesh found
nowhere is a :class:`~.exceptions.ModelError` of one line naming the URI and the directories
searched.

Named robots (``robot.urdf: paper_arm | panda | ur5 | kinova``) resolve to the package's own URDF
or to example-robot-data's, with their end-effector frame, SRDF and locked joints preset.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
import os
from pathlib import Path
import xml.etree.ElementTree as ET

import pinocchio as pin

from ..exceptions import ModelError

__all__ = [
    'NamedRobot',
    'NAMED_ROBOTS',
    'Mimic',
    'RobotDescription',
    'example_robot_data_share',
    'package_search_dirs',
    'resolve_mesh_uri',
    'named_robot',
    'paper_arm_urdf_path',
]

# Loaded geometry models by URDF text, geometry kind and model (build_geometry).
_GEOMETRIES: dict[tuple, pin.GeometryModel] = {}
_GEOMETRIES_MAX = 16


def paper_arm_urdf_path() -> Path:
    """Path of the shipped URDF of the paper's four-link spatial arm."""
    return Path(str(resources.files('collidability_ros') / 'description' / 'paper_arm.urdf'))


def example_robot_data_share() -> Path | None:
    """The directory holding ``example-robot-data/robots/...``, or None when not installed.

    Tries the ``example_robot_data`` Python module (its ``EXAMPLE_ROBOT_DATA_MODEL_DIR`` is
    ``.../share/example-robot-data/robots``), then the cmeel prefix that the ``pin`` and
    ``example-robot-data`` wheels share (``.../site-packages/cmeel.prefix/share``).
    """
    candidates: list[Path] = []
    try:
        import example_robot_data  # noqa: PLC0415 (optional dependency)

        model_dir = getattr(example_robot_data, 'EXAMPLE_ROBOT_DATA_MODEL_DIR', None)
        if model_dir:
            candidates.append(Path(model_dir).parents[1])
    except ImportError:
        pass
    # pinocchio lives in cmeel.prefix/lib/pythonX.Y/site-packages/pinocchio/__init__.py
    candidates.append(Path(pin.__file__).resolve().parents[4] / 'share')
    for share in candidates:
        if (share / 'example-robot-data' / 'robots').is_dir():
            return share
    return None


def package_search_dirs(user_dirs: Sequence[Path] = ()) -> tuple[Path, ...]:
    """Where ``package://`` URIs are looked up, in order (see the module docstring)."""
    dirs = [Path(d) for d in user_dirs]
    for entry in os.environ.get('ROS_PACKAGE_PATH', '').split(os.pathsep):
        if entry:
            dirs.append(Path(entry))
    for entry in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if entry:
            dirs.append(Path(entry) / 'share')
    share = example_robot_data_share()
    if share is not None:
        dirs.append(share)
    unique: list[Path] = []
    for d in dirs:
        if d not in unique:
            unique.append(d)
    return tuple(unique)


def resolve_mesh_uri(uri: str, base_dir: Path, dirs: Sequence[Path]) -> Path:
    """The existing file a mesh URI names; ModelError naming the URI and the places searched.

    Args:
        uri: ``package://NAME/REL``, ``file://PATH`` or a path (relative: to ``base_dir``).
        base_dir: Directory of the URDF.
        dirs: Package search directories (:func:`package_search_dirs`).
    """
    if uri.startswith('package://'):
        rest = uri[len('package://') :]
        tried = [Path(d) / rest for d in dirs]
        where = ', '.join(str(d) for d in dirs) or 'none'
        hint = 'add the directory holding the package to robot.package_dirs'
    else:
        path = Path(uri[len('file://') :] if uri.startswith('file://') else uri).expanduser()
        tried = [path if path.is_absolute() else base_dir / path]
        where = str(tried[0])
        hint = 'mesh paths are relative to the URDF file'
    for candidate in tried:
        if candidate.is_file():
            return candidate.resolve()
    raise ModelError(f'mesh {uri!r} not found (searched: {where}); {hint}')


@dataclass(frozen=True)
class Mimic:
    """A URDF ``<mimic>``: ``q[joint] = multiplier * q[leader] + offset``."""

    joint: str
    leader: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class NamedRobot:
    """A robot known by name: where its files are and what it presets.

    Attributes:
        name: The name, as given to ``robot.urdf``.
        urdf: URDF path, relative to ``root`` (None: the package's own paper arm).
        srdf: SRDF path relative to ``root``, or None.
        ee_frame: End-effector frame.
        locked_joints: Joint name -> locked position [rad or m].
        root: ``'package'`` or ``'example-robot-data'``.
    """

    name: str
    urdf: str | None
    srdf: str | None
    ee_frame: str
    locked_joints: Mapping[str, float] = field(default_factory=dict)
    root: str = 'example-robot-data'

    def urdf_path(self) -> Path:
        """The URDF file; ModelError when example-robot-data is not installed."""
        if self.root == 'package':
            return paper_arm_urdf_path()
        return self._erd() / self.urdf

    def srdf_path(self) -> Path | None:
        """The SRDF file, or None."""
        return None if self.srdf is None else self._erd() / self.srdf

    def _erd(self) -> Path:
        share = example_robot_data_share()
        if share is None:
            raise ModelError(
                f'robot {self.name!r} needs example-robot-data: pip install example-robot-data'
            )
        return share / 'example-robot-data' / 'robots'


NAMED_ROBOTS: dict[str, NamedRobot] = {
    'paper_arm': NamedRobot('paper_arm', None, None, 'ee', root='package'),
    # Franka Emika Panda: 7 arm joints; the two finger joints (the second a <mimic>) locked
    # closed. panda_hand_tcp is the tool centre point between the fingers.
    'panda': NamedRobot(
        'panda',
        'panda_description/urdf/panda.urdf',
        'panda_description/srdf/panda.srdf',
        'panda_hand_tcp',
        {'panda_finger_joint1': 0.0, 'panda_finger_joint2': 0.0},
    ),
    # Universal Robots UR5: 6 joints, tool0 is the ROS-Industrial tool flange frame.
    'ur5': NamedRobot(
        'ur5', 'ur_description/urdf/ur5_robot.urdf', 'ur_description/srdf/ur5.srdf', 'tool0'
    ),
    # Kinova Jaco 2 (j2s6s200): 6 joints, 1, 4 and 6 continuous; fingers are fixed joints.
    'kinova': NamedRobot(
        'kinova',
        'kinova_description/robots/kinova.urdf',
        'kinova_description/srdf/kinova.srdf',
        'j2s6s200_end_effector',
    ),
}


def named_robot(name: str) -> NamedRobot | None:
    """The named robot of that name, or None (then ``name`` is a file path)."""
    return NAMED_ROBOTS.get(name)


def _parse(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except (OSError, ET.ParseError) as err:
        raise ModelError(f'cannot read URDF {path}: {err}') from err


@dataclass(frozen=True)
class RobotDescription:
    """A URDF with every mesh resolved, its optional SRDF and its mimic joints.

    Build it with :meth:`load`. ``urdf_xml`` is the URDF text with each mesh ``filename``
    replaced by the absolute path of the file found, so that Pinocchio reads exactly it.

    Attributes:
        name: The named robot, or the URDF file stem.
        urdf_path: The URDF file.
        urdf_xml: Its text with absolute mesh paths.
        srdf_path: The SRDF file, or None.
        package_dirs: The package search directories used.
        mimics: The ``<mimic>`` joints, by joint name.
    """

    name: str
    urdf_path: Path
    urdf_xml: str
    srdf_path: Path | None
    package_dirs: tuple[Path, ...]
    mimics: Mapping[str, Mimic]

    @classmethod
    def load(
        cls,
        urdf_path: str | Path,
        srdf_path: str | Path | None = None,
        package_dirs: Sequence[str | Path] = (),
        name: str | None = None,
    ) -> RobotDescription:
        """Read a URDF, resolve its meshes (ModelError naming a missing one), note its mimics."""
        path = Path(urdf_path).expanduser()
        if not path.is_file():
            raise ModelError(f'robot description not found: {path}')
        srdf = None if srdf_path is None else Path(srdf_path).expanduser()
        if srdf is not None and not srdf.is_file():
            raise ModelError(f'SRDF not found: {srdf}')
        dirs = package_search_dirs([Path(d) for d in package_dirs])
        root = _parse(path)
        for mesh in root.iter('mesh'):
            uri = mesh.get('filename')
            if uri:
                mesh.set('filename', str(resolve_mesh_uri(uri, path.parent, dirs)))
        mimics = {}
        for joint in root.iter('joint'):
            tag = joint.find('mimic')
            if tag is not None:
                mimics[joint.get('name')] = Mimic(
                    joint.get('name'),
                    tag.get('joint'),
                    float(tag.get('multiplier', 1.0)),
                    float(tag.get('offset', 0.0)),
                )
        return cls(
            name=name or path.stem,
            urdf_path=path.resolve(),
            urdf_xml=ET.tostring(root, encoding='unicode'),
            srdf_path=None if srdf is None else srdf.resolve(),
            package_dirs=dirs,
            mimics=mimics,
        )

    def build_model(self) -> pin.Model:
        """The full Pinocchio model (every joint free; mimic joints as independent joints)."""
        try:
            return pin.buildModelFromXML(self.urdf_xml)
        except (RuntimeError, ValueError) as err:
            raise ModelError(f'cannot parse URDF {self.urdf_path}: {err}') from err

    def build_geometry(
        self, model: pin.Model, kind: pin.GeometryType = pin.GeometryType.COLLISION
    ) -> pin.GeometryModel:
        """The collision (or visual) geometry of :meth:`build_model`'s model.

        Each URDF's meshes are loaded once per process (a controller and its plant load the
        same ones; 0.6 s for the Kinova's): later calls get a copy of the loaded model (its
        objects and placements are the copy's own; the meshes, never modified, are shared).
        """
        key = (self.urdf_xml, int(kind), tuple(model.names), tuple(f.name for f in model.frames))
        loaded = _GEOMETRIES.get(key)
        if loaded is None:
            try:
                loaded = pin.buildGeomFromUrdfString(model, self.urdf_xml, kind)
            except (RuntimeError, ValueError) as err:
                raise ModelError(f'cannot load the geometry of {self.urdf_path}: {err}') from err
            if len(_GEOMETRIES) >= _GEOMETRIES_MAX:
                _GEOMETRIES.clear()
            _GEOMETRIES[key] = loaded
        return loaded.copy()
