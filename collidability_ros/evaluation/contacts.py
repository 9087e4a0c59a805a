"""Which parts of the robot a run's spheres hit, and whether the arm could have outrun them.

A sweep row says whether a run collided (:func:`~collidability_ros.core.simulation.metrics.
compute_metrics`, the URDF meshes). This module says where: for every collision object and
sphere whose mesh distance went below zero, the deepest penetration, when it started, and the
**retreat margin** at the last sampled tick before it, the fastest the object's witness point
could move away from the sphere within the joint speed bounds, less the sphere's approach
speed along the same normal:

    ``n^T v_O + sum_j |n^T J_p[:, j]| v_max_j``   [m/s]

with ``n`` the unit normal from the object's witness point to the sphere's, ``J_p`` the
translational Jacobian of the witness point (Pinocchio, the object's parent joint) and
``v_max`` the law's joint speed bounds. A negative margin means that, from that state, no
command within the bounds keeps this object and this sphere apart: the sphere outruns the
object. The fixed base (no joint moves it) always has a negative margin against an approaching
sphere; a link turning about an axis through itself nearly always does.

This is the evaluation's own computation (coal distances on the meshes, Pinocchio Jacobians),
independent of the safety filter's rows; it runs after the fact on the runs that collided.
"""

from __future__ import annotations

from collections.abc import Callable
import contextlib
import csv
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from ..core.exceptions import ConfigError
from ..core.model.geometry import _REQUEST, RobotGeometry
from ..core.model.joint_space import configuration
from ..core.simulation.metrics import compute_metrics
from ..core.simulation.run_result import RunResult
from ..core.simulation.simulator import simulate
from .out_lock import writing
from .runner import (
    RESULTS_FILE,
    RunKey,
    build_scenario,
    read_rows,
    record_commit,
    results_as_completed,
)
from .scenes import MEASURE_VARIANTS, SweepSpec, sample_scene

__all__ = [
    'Contact',
    'run_contacts',
    'retreat_margin',
    'CONTACTS_FILE',
    'contacts_of_run',
    'sweep_contacts',
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class Contact:
    """One collision object hit by one sphere in a run.

    Attributes:
        object_name: The URDF collision object.
        link_name: The link (frame) it belongs to.
        obstacle: Index of the sphere.
        depth_m: Deepest penetration over the run (the most negative mesh distance) [m].
        t_s: Time of the first sampled tick in contact [s].
        retreat_margin_m_s: The object's fastest retreat from the sphere within the speed
            bounds less the sphere's approach, at the last sampled tick before the contact
            [m/s]; negative: outrun.
    """

    object_name: str
    link_name: str
    obstacle: int
    depth_m: float
    t_s: float
    retreat_margin_m_s: float

    @property
    def outrun(self) -> bool:
        """No command within the bounds could keep the object clear from that state."""
        return self.retreat_margin_m_s < 0.0


def _witness(shape, pose: pin.SE3, p_WO: np.ndarray, radius_m: float) -> tuple[float, np.ndarray]:
    """Signed distance [m] and the object's witness point in world [m]."""
    result = coal.DistanceResult()
    distance = coal.distance(
        shape,
        coal.Transform3s(pose.rotation, pose.translation),
        coal.Sphere(float(radius_m)),
        coal.Transform3s(np.eye(3), np.asarray(p_WO, dtype=float)),
        _REQUEST,
        result,
    )
    return float(distance), np.array(result.getNearestPoint1())


def _sphere_velocity(result: RunResult, k: int, j: int) -> np.ndarray:
    """Sphere j's velocity at tick k [m/s], from its recorded centres (one-sided at the end)."""
    k0, k1 = (k, k + 1) if k + 1 < len(result.t_s) else (k - 1, k)
    dt = float(result.t_s[k1] - result.t_s[k0])
    return (result.obstacle_p_W[k1, j] - result.obstacle_p_W[k0, j]) / dt


def retreat_margin(
    geometry: RobotGeometry,
    data: pin.Data,
    i: int,
    q: np.ndarray,
    p_WO: np.ndarray,
    v_WO: np.ndarray,
    radius_m: float,
    velocity_limit: np.ndarray,
) -> float:
    """The retreat margin [m/s] of object i from one sphere at configuration q (see module)."""
    model = geometry.model
    placements = geometry.placements(q, data)
    shape = geometry.geom_model.geometryObjects[i].geometry
    _, p_WP = _witness(shape, placements[i], p_WO, radius_m)
    away = np.asarray(p_WO, dtype=float) - p_WP
    norm = float(np.linalg.norm(away))
    if norm < 1e-12:
        return -np.inf  # the centre on the surface: no normal, treat as outrun
    n = away / norm
    joint = geometry.geom_model.geometryObjects[i].parentJoint
    pin.computeJointJacobians(model, data, q)
    J = pin.getJointJacobian(model, data, joint, _LWA)
    r = p_WP - data.oMi[joint].translation
    J_p = J[:3] - pin.skew(r) @ J[3:]
    return float(n @ np.asarray(v_WO, dtype=float) + np.abs(n @ J_p) @ velocity_limit)


def run_contacts(
    result: RunResult,
    geometry: RobotGeometry,
    velocity_limit: np.ndarray,
    stride: int = 5,
) -> tuple[Contact, ...]:
    """Every (object, sphere) of ``result`` whose mesh distance fell below zero.

    Ticks are sampled every ``stride`` (and the last one); a contact shorter than the stride
    between two samples can be missed, so callers compare the deepest depth found with the
    run's own minimum clearance.
    """
    model = geometry.model
    data = model.createData()
    velocity_limit = np.asarray(velocity_limit, dtype=float)
    ticks = list(range(0, len(result.t_s), stride))
    if ticks[-1] != len(result.t_s) - 1:
        ticks.append(len(result.t_s) - 1)
    objects = geometry.geom_model.geometryObjects
    first: dict[tuple[int, int], int] = {}
    before: dict[tuple[int, int], int] = {}
    depth: dict[tuple[int, int], float] = {}
    previous = ticks[0]
    for k in ticks:
        q = configuration(model, result.q[k])
        placements = geometry.placements(q, data)
        d = geometry.obstacle_clearances(
            placements, result.obstacle_p_W[k], result.obstacle_radius_m
        )
        for i, j in zip(*np.nonzero(d < 0.0), strict=True):
            key = (int(i), int(j))
            if key not in first:
                first[key], before[key] = k, previous
            depth[key] = min(depth.get(key, 0.0), float(d[i, j]))
        previous = k
    contacts = []
    for (i, j), k in sorted(first.items()):
        kb = before[(i, j)]
        margin = retreat_margin(
            geometry,
            data,
            i,
            configuration(model, result.q[kb]),
            result.obstacle_p_W[kb, j],
            _sphere_velocity(result, kb, j),
            float(np.asarray(result.obstacle_radius_m).reshape(-1)[j]),
            velocity_limit,
        )
        contacts.append(
            Contact(
                objects[i].name,
                model.frames[objects[i].parentFrame].name,
                j,
                depth[(i, j)],
                float(result.t_s[k]),
                margin,
            )
        )
    return tuple(contacts)


# --- the contacts of a sweep's collided runs ---------------------------------------------------

CONTACTS_FILE = 'contacts.csv'
CONTACT_COLUMNS = (
    'scene',
    'law',
    'measure',
    'alpha_factor',
    'object',
    'link',
    'obstacle',
    'depth_m',
    't_s',
    'retreat_margin_m_s',
    'run_min_clearance_m',
)


def _velocity_limit(result: RunResult, model: pin.Model) -> np.ndarray:
    """The run's joint speed bounds [rad/s]: the law's, else the plant's, else the URDF's."""
    for limit in (result.info.velocity_limit_rad_s, result.info.plant_velocity_limit_rad_s):
        if len(limit) == model.nv and np.all(np.isfinite(limit)):
            return np.asarray(limit, dtype=float)
    return np.asarray(model.velocityLimit, dtype=float)


def contacts_of_run(spec: SweepSpec, seed: int, key: RunKey) -> list[dict[str, Any]]:
    """Simulate a sweep run again and return its contacts as rows of :data:`CONTACTS_FILE`.

    A run with no contact found (a graze between two sampled ticks) gets one row with an
    empty ``object``, so that a later call does not simulate it again.
    """
    scenario = build_scenario(spec, sample_scene(spec, seed, key.scene), key)
    if MEASURE_VARIANTS[key.measure].peer == 'neo':
        from .neo import simulate_neo  # noqa: PLC0415 (roboticstoolbox: .venv-bench)

        result, _ = simulate_neo(scenario, minimum_only=True)
    else:
        result = simulate(scenario, minimum_only=True)
    geometry = RobotGeometry.of(scenario.controller.robot)
    if geometry is None:
        raise ConfigError('robot', scenario.name, 'a robot with URDF collision geometry')
    # The row's ``min_clearance_after_start_m``: the smallest over the spheres.
    per_sphere = [v for _, v in compute_metrics(result).min_clearance_after_start_m]
    clearance = min(per_sphere) if per_sphere else math.nan
    base = dict(zip(('scene', 'law', 'measure', 'alpha_factor'), key.as_strings(), strict=True))
    base['run_min_clearance_m'] = clearance
    found = run_contacts(result, geometry, _velocity_limit(result, geometry.model))
    if not found:
        return [dict(base, object='', link='', obstacle='', depth_m='', t_s='')]
    return [
        dict(
            base,
            object=c.object_name,
            link=c.link_name,
            obstacle=c.obstacle,
            depth_m=c.depth_m,
            t_s=c.t_s,
            retreat_margin_m_s=c.retreat_margin_m_s,
        )
        for c in found
    ]


def sweep_contacts(
    spec: SweepSpec,
    out: Path,
    seed: int = 0,
    log: Callable[[str], None] | None = None,
    workers: int = 1,
) -> Path:
    """Add to ``out/contacts.csv`` the contacts of every collided run of ``out/results.csv``.

    Resumable: runs already in the file are skipped; rows are written as runs finish, so with
    ``workers`` > 1 (that many spawned processes) their order is the order of finishing. A run
    whose label cannot run here (``neo`` without roboticstoolbox) is skipped, with one line per
    measure to ``log``.
    """
    if not isinstance(workers, int) or workers < 1:
        raise ConfigError('--workers', workers, 'a whole number >= 1')
    out = Path(out)
    with writing(out):
        rows = read_rows(out / RESULTS_FILE)
        path = out / CONTACTS_FILE
        done = {tuple(r[c] for c in CONTACT_COLUMNS[:4]) for r in read_rows(path)}
        keys = [
            RunKey(int(r['scene']), r['law'], r['measure'], float(r['alpha_factor']))
            for r in rows
            if r.get('status') == 'ok'
            and r.get('collided') == 'True'
            and tuple(r[c] for c in CONTACT_COLUMNS[:4]) not in done
        ]
        new = not path.is_file() or path.stat().st_size == 0
        skipped: set[str] = set()
        recorded = False  # the commit, with the first run located
        calls = [(spec, seed, key) for key in keys]
        found_rows = results_as_completed(_contacts_or_error, calls, workers)
        with path.open('a', newline='') as stream, contextlib.closing(found_rows):
            writer = csv.DictWriter(stream, CONTACT_COLUMNS, extrasaction='ignore')
            if new:
                writer.writeheader()
            for key, found, error in found_rows:
                if error is not None:
                    if key.measure not in skipped:
                        skipped.add(key.measure)
                        (log or print)(f'contacts: {key.measure} runs skipped: {error}')
                    continue
                writer.writerows(found)
                stream.flush()
                if not recorded:
                    record_commit(out, 'contacts_commits')
                    recorded = True
    return path


def _contacts_or_error(spec: SweepSpec, seed: int, key: RunKey):
    """``(key, rows, None)``, or ``(key, None, reason)`` when the run's peer cannot run here."""
    try:
        return key, contacts_of_run(spec, seed, key), None
    except ImportError as err:
        return key, None, str(err)
