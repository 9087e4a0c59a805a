"""A URDF's collision geometry read from its files, without Pinocchio's loader or coal.

The known answers of ``test_judge.py`` come from here: the ``<collision>`` elements parsed from
the URDF XML (origin ``xyz``/``rpy``, ``<mesh filename scale>`` or ``<box size>``), the mesh
vertices read from the STL files themselves (binary or ASCII), a box's eight corners from its
size. Only the links' placements come from Pinocchio's forward kinematics (``data.oMf`` of the
link's frame), so the geometry the judge loads (``pin.buildGeomFromUrdf``, coal's meshes and
convex hulls) is not what these numbers are computed with.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
import struct
import xml.etree.ElementTree as ET

import numpy as np

__all__ = ['CollisionElement', 'collision_elements', 'stl_vertices', 'rpy_matrix']


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def stl_vertices(path: str | Path) -> np.ndarray:
    """Every triangle corner of an STL file (k, 3), binary or ASCII, in the file's units."""
    raw = Path(path).read_bytes()
    if len(raw) >= 84:
        (count,) = struct.unpack_from('<I', raw, 80)
        if 84 + 50 * count == len(raw):  # binary: 80-byte header, count, 50 bytes per triangle
            rows = np.frombuffer(raw, dtype=np.uint8, offset=84).reshape(count, 50)
            corners = rows[:, 12:48].copy().view('<f4').reshape(count * 3, 3)
            return corners.astype(float)
    words = raw.decode('ascii').split()
    out = [
        [float(words[i + 1]), float(words[i + 2]), float(words[i + 3])]
        for i, word in enumerate(words)
        if word == 'vertex'
    ]
    return np.array(out, float)


@dataclass(frozen=True)
class CollisionElement:
    """One ``<collision>`` of a link: its points in the link frame [m] and what it is."""

    link: str
    kind: str  # 'mesh' or 'box'
    points_L: np.ndarray  # (k, 3): the mesh's vertices or the box's corners, link frame
    R_LG: np.ndarray  # the element's origin in the link frame: rotation
    p_LG: np.ndarray  # and translation [m]
    size: np.ndarray | None = None  # a box's edge lengths [m]


def _resolve(uri: str, package_dirs: list[Path], urdf: Path) -> Path:
    if uri.startswith('package://'):
        rel = uri.removeprefix('package://')
        for base in package_dirs:
            if (base / rel).is_file():
                return base / rel
        raise FileNotFoundError(uri)
    if uri.startswith('file://'):
        return Path(uri.removeprefix('file://'))
    return (urdf.parent / uri).resolve()


def collision_elements(urdf_path: str | Path, package_dirs) -> list[CollisionElement]:
    """Every ``<collision>`` of the URDF with a mesh (STL) or a box, in document order."""
    urdf = Path(urdf_path)
    dirs = [Path(p) for p in package_dirs]
    out = []
    for link in ET.parse(str(urdf)).getroot().iter('link'):
        for element in link.findall('collision'):
            origin = element.find('origin')
            origin = {} if origin is None else origin.attrib
            xyz = [float(x) for x in origin.get('xyz', '0 0 0').split()]
            rpy = [float(x) for x in origin.get('rpy', '0 0 0').split()]
            R, p = rpy_matrix(*rpy), np.array(xyz)
            geometry = element.find('geometry')
            mesh, box = geometry.find('mesh'), geometry.find('box')
            if mesh is not None:
                scale = np.array([float(s) for s in mesh.get('scale', '1 1 1').split()])
                local = stl_vertices(_resolve(mesh.get('filename'), dirs, urdf)) * scale
                kind, size = 'mesh', None
            elif box is not None:
                size = np.array([float(s) for s in box.get('size').split()])
                signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, 8).T
                local, kind = 0.5 * signs * size, 'box'
            else:
                continue
            points = local @ R.T + p
            out.append(CollisionElement(link.get('name'), kind, points, R, p, size))
    return out
