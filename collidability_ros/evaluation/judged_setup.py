"""What the judge reads from a parameter file: the robot's files, the locked joints, the scene.

:func:`judged_setup` takes a parameter file's resolved values (``Scenario.values``: the file's
parameters with the schema's defaults, nothing built from them yet) and finds the files the
judge then loads itself:

- the URDF (``simulated_plant`` ``robot.urdf``: a named robot's file in example-robot-data or
  the package, else a path relative to the parameter file);
- the SRDF (``redundancy_controller`` ``self_collision.srdf``, else ``robot.srdf``, else the
  named robot's);
- every ``<mesh filename>`` of the URDF's ``<collision>`` elements, looked up by its own code:
  ``package://NAME/REL`` as ``DIR/NAME/REL`` in ``robot.package_dirs`` (relative to the file),
  ``ROS_PACKAGE_PATH``, every ``AMENT_PREFIX_PATH``'s ``share`` and example-robot-data's share;
  other paths relative to the URDF;
- the locked joints (the named robot's preset, then ``robot.locked_joints.*``; a ``<mimic>``
  joint whose leader is locked follows it, read from the URDF's XML);
- the spheres' uniform motion (``obstacle_tracker`` ``obstacles.*``: the true motion, without
  the tracker's noise), the keep-out plane of the controller if it is on, the plant's gravity.

Only the named robots' table (which file a name means) comes from the core; nothing else the
controller computes (its model, meshes, limits, ellipsoids) is read here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
import importlib.metadata
import os
from pathlib import Path
from typing import Any
import xml.etree.ElementTree as ET

import numpy as np

from ..core.exceptions import ConfigError, ModelError
from ..core.model.description import named_robot
from .judge import Judge, Sphere, example_robot_data_share

__all__ = ['JudgedSetup', 'judged_setup', 'mesh_search_dirs', 'find_mesh']

TRACKER, CONTROLLER, PLANT = 'obstacle_tracker', 'redundancy_controller', 'simulated_plant'


@dataclass(frozen=True)
class JudgedSetup:
    """The files and the scene of one parameter file, as the judge finds them.

    Attributes:
        urdf_path: The URDF.
        srdf_path: The SRDF whose disabled pairs the self-collision check skips, or None.
        package_dirs: Where ``package://`` URIs were looked up, in order.
        meshes: Every collision mesh URI of the URDF and the file it was found at.
        locked: Locked joint name -> position [rad or m] (mimic followers included).
        gravity_m_s2: The plant's gravity, shape (3,).
        spheres: The scripted spheres' true motion.
        plane: ``(unit normal, offset [m])`` of the controller's keep-out plane, or None (off).
        law: ``'kinematic'`` or ``'dynamic'``.
        safety_enabled: The file turns the safety filter on.
    """

    urdf_path: Path
    srdf_path: Path | None
    package_dirs: tuple[Path, ...]
    meshes: Mapping[str, Path]
    locked: Mapping[str, float]
    gravity_m_s2: tuple[float, float, float]
    spheres: tuple[Sphere, ...]
    plane: tuple[np.ndarray, float] | None
    law: str
    safety_enabled: bool

    @cached_property
    def judge(self) -> Judge:
        """The judge of this setup (built once), against the file's plane (none if it is off).

        ModelError (one line) when Pinocchio or coal cannot load the URDF or a mesh.
        """
        normal, offset = self.plane if self.plane is not None else (None, 0.0)
        try:
            return Judge(
                self.urdf_path,
                self.srdf_path,
                self.package_dirs,
                self.locked,
                plane_normal=normal,
                plane_offset_m=offset,
                gravity_m_s2=self.gravity_m_s2,
            )
        except (RuntimeError, ValueError) as err:
            text = str(err).strip().splitlines()
            raise ModelError(
                f'the judge cannot load {self.urdf_path}: {text[0] if text else repr(err)}'
            ) from err


def mesh_search_dirs(user_dirs: tuple[Path, ...] = ()) -> tuple[Path, ...]:
    """The ``package://`` search directories, in order (see the module docstring)."""
    dirs = list(user_dirs)
    for entry in os.environ.get('ROS_PACKAGE_PATH', '').split(os.pathsep):
        if entry:
            dirs.append(Path(entry))
    for entry in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if entry:
            dirs.append(Path(entry) / 'share')
    try:
        dirs.append(example_robot_data_share())
    except importlib.metadata.PackageNotFoundError:  # optional for a user's own robot
        pass
    unique: list[Path] = []
    for d in dirs:
        if d not in unique:
            unique.append(d)
    return tuple(unique)


def find_mesh(uri: str, urdf_path: Path, dirs: tuple[Path, ...]) -> Path:
    """The file a mesh URI names; ModelError (one line: the URI, where it was looked for)."""
    if uri.startswith('package://'):
        rest = uri.removeprefix('package://')
        for base in dirs:
            if (base / rest).is_file():
                return base / rest
        where = ', '.join(str(d) for d in dirs) or 'nowhere'
        raise ModelError(
            f'mesh {uri!r} of {urdf_path.name} not found (searched: {where}); '
            'add the directory holding its package to robot.package_dirs'
        )
    path = Path(uri.removeprefix('file://')).expanduser()
    path = path if path.is_absolute() else urdf_path.parent / path
    if not path.is_file():
        raise ModelError(f'mesh {uri!r} of {urdf_path.name} not found at {path}')
    return path


def _file(value: str, base_dir: Path) -> Path:
    path = Path(value).expanduser()
    return path if path.is_absolute() else base_dir / path


def _locked(urdf_root: ET.Element, p: Mapping[str, Any], preset: Mapping[str, float]):
    locked = dict(preset)
    names = p.get('robot.locked_joints.names')
    if names:
        values = list(p.get('robot.locked_joints.positions_rad') or [0.0])
        if len(values) == 1:
            values = values * len(names)
        locked.update(zip(names, (float(v) for v in values), strict=True))
    for joint in urdf_root.iter('joint'):
        mimic = joint.find('mimic')
        if mimic is not None and mimic.get('joint') in locked and joint.get('name') not in locked:
            leader = locked[mimic.get('joint')]
            multiplier = float(mimic.get('multiplier', 1.0))
            locked[joint.get('name')] = multiplier * leader + float(mimic.get('offset', 0.0))
    return locked


def _spheres(p: Mapping[str, Any]) -> tuple[Sphere, ...]:
    out = []
    for name in p.get('obstacles.names') or ():
        out.append(
            Sphere(
                name,
                np.asarray(p[f'obstacles.{name}.position_m'], float),
                np.asarray(p.get(f'obstacles.{name}.velocity_m_s', (0.0, 0.0, 0.0)), float),
                float(p[f'obstacles.{name}.radius_m']),
            )
        )
    return tuple(out)


def judged_setup(values: Mapping[str, Mapping[str, Any]], path: str | Path) -> JudgedSetup:
    """The judge's setup of a parameter file, from its resolved values (``Scenario.values``).

    Raises:
        ConfigError: The URDF or SRDF the file names does not exist.
        ModelError: A mesh of the URDF is found nowhere (one line naming it).
    """
    base_dir = Path(path).resolve().parent
    plant, controller = values[PLANT], values[CONTROLLER]
    urdf_value = plant['robot.urdf']
    named = named_robot(urdf_value)
    try:
        urdf = named.urdf_path() if named is not None else _file(urdf_value, base_dir)
        srdf = named.srdf_path() if named is not None else None
    except ModelError as err:
        raise ConfigError(f'{PLANT}.robot.urdf', urdf_value, str(err)) from err
    if not urdf.is_file():
        raise ConfigError(f'{PLANT}.robot.urdf', urdf_value, f'an existing URDF ({urdf})')
    for node, name, p in (
        (PLANT, 'robot.srdf', plant),
        (CONTROLLER, 'self_collision.srdf', controller),
    ):
        if p.get(name):
            srdf = _file(p[name], base_dir)
            if not srdf.is_file():
                raise ConfigError(f'{node}.{name}', p[name], f'an existing SRDF ({srdf})')
    try:
        root = ET.parse(str(urdf)).getroot()
    except (OSError, ET.ParseError) as err:
        raise ConfigError(f'{PLANT}.robot.urdf', urdf_value, f'a readable URDF ({err})') from err
    dirs = mesh_search_dirs(
        tuple(_file(d, base_dir) for d in plant.get('robot.package_dirs') or ())
    )
    meshes = {}
    for element in root.iter('collision'):
        for mesh in element.iter('mesh'):
            uri = mesh.get('filename')
            if uri and uri not in meshes:
                meshes[uri] = find_mesh(uri, urdf, dirs)
    plane = None
    if controller.get('plane.enabled'):
        n = np.asarray(controller['plane.normal'], float)
        plane = (n / np.linalg.norm(n), float(controller['plane.offset_m']))
    return JudgedSetup(
        urdf_path=urdf,
        srdf_path=srdf,
        package_dirs=dirs,
        meshes=meshes,
        locked=_locked(root, plant, dict(named.locked_joints) if named is not None else {}),
        gravity_m_s2=tuple(float(g) for g in plant['robot.gravity_m_s2']),
        spheres=_spheres(values[TRACKER]),
        plane=plane,
        law=controller['law'],
        safety_enabled=bool(controller.get('safety.enabled')),
    )
