"""How tight the ``fit: collision`` ellipsoids are: volumes against the meshes' convex hulls.

For the Panda, UR5 and Kinova of example-robot-data, one row per link: the fitted prolate
ellipsoid's semi-axes and volume, the general minimum-volume enclosing ellipsoid's volume
(Khachiyan), the convex hull's volume (coal), and the previous fit (``sqrt(3)`` times the two
largest half extents of each object's local bounding box) for comparison. Also checks that every
collision vertex is inside its ellipsoid. Prints a Markdown table; ``--json FILE`` writes rows.

    python bench/ellipsoid_fit_volumes.py [--json bench/results_ellipsoid_fit.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import time

import numpy as np
import pinocchio as pin

from collidability_ros.core.model.ellipsoid_fit import fit_link_ellipsoids, shape_points

SHARE = Path(pin.__file__).parents[4] / 'share'
ROBOTS = SHARE / 'example-robot-data/robots'
URDFS = {
    'panda': ROBOTS / 'panda_description/urdf/panda.urdf',
    'ur5': ROBOTS / 'ur_description/urdf/ur5_robot.urdf',
    'kinova': ROBOTS / 'kinova_description/robots/kinova.urdf',
}


def _box_fit_volume(points: np.ndarray) -> tuple[float, float]:
    """The previous fit: a = sqrt(3) h1, b = sqrt(3) h2 of the local bounding box; (a, V)."""
    half = np.sort(0.5 * (points.max(axis=0) - points.min(axis=0)))[::-1]
    a, b = np.sqrt(3) * half[0], np.sqrt(3) * half[1]
    return float(a), float(4 / 3 * np.pi * a * b * b)


def rows_for(robot: str) -> list[dict]:
    urdf = URDFS[robot]
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(
        model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(SHARE)]
    )
    start = time.perf_counter()
    ellipsoids, reports = fit_link_ellipsoids(model, geom)
    fit_s = time.perf_counter() - start
    rows = []
    for ell, rep in zip(ellipsoids, reports, strict=True):
        frame = model.frames[model.getFrameId(ell.frame)]
        worst, old_a, old_v = 0.0, 0.0, 0.0
        for obj in geom.geometryObjects:
            if obj.name not in rep.objects:
                continue
            local = shape_points(obj.geometry)
            a, v = _box_fit_volume(local)
            old_a, old_v = max(old_a, a), old_v + v
            L_M_G = frame.placement.inverse() * obj.placement
            p = local @ L_M_G.rotation.T + L_M_G.translation - ell.p_LC
            s = p @ ell.axis_L
            r2 = np.einsum('ij,ij->i', p, p) - s * s
            worst = max(worst, float(np.max(s * s / ell.a**2 + r2 / ell.b**2)))
        rows.append(
            {
                'robot': robot,
                'link': rep.name,
                'a_m': rep.semi_axes_m[0],
                'b_m': rep.semi_axes_m[1],
                'volume_l': rep.volume_m3 * 1e3,
                'mvee_volume_l': rep.mvee_volume_m3 * 1e3,
                'hull_volume_l': rep.hull_volume_m3 * 1e3,
                'ratio_to_hull': rep.volume_ratio,
                'box_fit_a_m': old_a,
                'box_fit_volume_l': old_v * 1e3,
                'max_normalised_radius_sq': worst,
                'fit_time_s': fit_s,
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--json', type=Path, help='also write the rows to this file')
    args = parser.parse_args()
    rows = [row for robot in URDFS for row in rows_for(robot)]
    cols = [
        'robot', 'link', 'a_m', 'b_m', 'volume_l', 'mvee_volume_l', 'hull_volume_l',
        'ratio_to_hull', 'box_fit_a_m', 'box_fit_volume_l', 'max_normalised_radius_sq',
    ]  # fmt: skip
    print('| ' + ' | '.join(cols) + ' |')
    print('|' + '---|' * len(cols))
    for row in rows:
        cells = [row[c] if isinstance(row[c], str) else f'{row[c]:.4g}' for c in cols]
        print('| ' + ' | '.join(cells) + ' |')
    for robot in URDFS:
        mine = [r for r in rows if r['robot'] == robot]
        ratio = np.median([r['ratio_to_hull'] for r in mine])
        old = np.median([r['box_fit_volume_l'] / r['hull_volume_l'] for r in mine])
        print(
            f'{robot}: median volume / hull {ratio:.2f} (box fit {old:.2f}), '
            f'fit time {mine[0]["fit_time_s"]:.2f} s'
        )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + '\n')


if __name__ == '__main__':
    main()
