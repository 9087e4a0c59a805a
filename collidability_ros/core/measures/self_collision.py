"""Self-collision as a null-space term: keep pairs of link ellipsoids apart.

For each checked pair (i, j) coal gives the exact signed distance d_ij between the two
ellipsoids, the nearest points p_i, p_j and the unit normal n from i to j. Each nearest point
moves as a point of its link (envelope theorem), so

    dd_ij/dq = n^T (J_lin_j + [r_j]x^T J_ang_j) - n^T (J_lin_i + [r_i]x^T J_ang_i),

with ``r = p - c`` (``n.(w x r) = w.(r x n)``). The term ``S(q) = sum_ij c(d_ij)`` uses the
barrier of :func:`.plane.inverse_distance_barrier` (zero beyond an influence distance); the
controller adds ``alpha_self_collision grad S`` to g (negative descends S).

Checked pairs: the SRDF's enabled pairs when an SRDF is given (every pair of distinct links not
named in a ``<disable_collisions>``), else every pair of ellipsoids whose links are neither on
the same joint nor on a parent and child joint.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import xml.etree.ElementTree as ET

import coal
import numpy as np
import pinocchio as pin

from .._compiled import call_kernel, lazy_kernels
from ..exceptions import ConfigError, ModelError
from ..model.geometry import _REQUEST
from ..model.robot import EllipsoidKinematics, LinkEllipsoid

__all__ = [
    'SelfCollisionParams',
    'SelfCollisionResult',
    'srdf_disabled_pairs',
    'self_collision_pairs',
    'ellipsoid_pair_distances',
    'self_collision_term',
]

kernels = lazy_kernels(__package__)


@dataclass(frozen=True)
class SelfCollisionParams:
    """Barrier parameters and the checked ellipsoid pairs.

    Attributes:
        pairs: Index pairs (i, j), i < j, into the robot's ellipsoids.
        distance_floor_m: Smoothing floor eps [m].
        influence_distance_m: Pairs farther apart than this contribute nothing [m].
    """

    pairs: tuple[tuple[int, int], ...] = ()
    distance_floor_m: float = 1e-3
    influence_distance_m: float = 0.05

    def __post_init__(self) -> None:
        for name in ('distance_floor_m', 'influence_distance_m'):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise ConfigError(f'self_collision.{name}', value, 'a finite number > 0 [m]')
        pairs = tuple((int(i), int(j)) for i, j in self.pairs)
        if any(i == j or i < 0 or j < 0 for i, j in pairs):
            raise ConfigError('self_collision.pairs', pairs, 'pairs of distinct indices >= 0')
        object.__setattr__(self, 'pairs', pairs)
        index = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        object.__setattr__(self, '_pair_index', np.ascontiguousarray(index))


@dataclass(frozen=True)
class SelfCollisionResult:
    """The self-collision term at one configuration.

    Attributes:
        value: ``S = sum c(d_ij)`` [1/m].
        gradient: ``dS/dq``, shape (n,).
        distance_m: Signed distance of each checked pair [m], (P,); for pairs beyond the
            influence distance, a lower bound (bounding spheres).
    """

    value: float
    gradient: np.ndarray
    distance_m: np.ndarray


def srdf_disabled_pairs(srdf_path: str | Path) -> set[frozenset[str]]:
    """The link pairs of an SRDF's ``<disable_collisions link1= link2=>`` entries."""
    try:
        root = ET.parse(str(srdf_path)).getroot()
    except (OSError, ET.ParseError) as err:
        raise ModelError(f'cannot read the SRDF {srdf_path}: {err}') from err
    return {
        frozenset((e.get('link1', ''), e.get('link2', '')))
        for e in root.iter('disable_collisions')
    }


def self_collision_pairs(
    model: pin.Model, ellipsoids: tuple[LinkEllipsoid, ...], srdf_path: str | Path | None = None
) -> tuple[tuple[int, int], ...]:
    """The ellipsoid pairs to keep apart (see the module docstring).

    Args:
        model: The kinematic model the ellipsoids' frames belong to (``robot.model``).
        ellipsoids: The link ellipsoids (``robot.ellipsoids``); pairs index into them.
        srdf_path: SRDF whose ``<disable_collisions>`` entries are left out, or None.
    """
    frames = [model.frames[model.getFrameId(e.frame)] for e in ellipsoids]
    disabled = srdf_disabled_pairs(srdf_path) if srdf_path is not None else None
    pairs = []
    for i in range(len(frames)):
        for j in range(i + 1, len(frames)):
            fi, fj = frames[i], frames[j]
            if fi.name == fj.name:
                continue
            if disabled is not None:
                if frozenset((fi.name, fj.name)) in disabled:
                    continue
            else:
                ji, jj = fi.parentJoint, fj.parentJoint
                if ji == jj or model.parents[ji] == jj or model.parents[jj] == ji:
                    continue
            pairs.append((i, j))
    return tuple(pairs)


# coal shapes by semi-axes (a, b): a link's ellipsoid is built once, not at every step.
_ELLIPSOIDS: dict[tuple[float, float], coal.Ellipsoid] = {}


def ellipsoid_pair_distances(
    kin: EllipsoidKinematics, pairs: tuple[tuple[int, int], ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distances [m], (P,), and their gradients ``dd/dq``, (P, n), for the pairs."""
    nv = kin.J_lin.shape[-1]
    distance = np.empty(len(pairs))
    grad = np.empty((len(pairs), nv))
    shapes: dict[int, object] = {}

    def shape(i: int):
        if i not in shapes:
            a, b = float(kin.a[i]), float(kin.b[i])
            ellipsoid = _ELLIPSOIDS.get((a, b))
            if ellipsoid is None:
                ellipsoid = _ELLIPSOIDS.setdefault((a, b), coal.Ellipsoid(a, b, b))
            shapes[i] = (ellipsoid, coal.Transform3s(kin.R_WE[i], kin.p_WC[i]))
        return shapes[i]

    result = coal.DistanceResult()
    normal, nearest = np.empty((len(pairs), 3)), np.empty((len(pairs), 2, 3))
    for k, (i, j) in enumerate(pairs):
        result.clear()
        (shape_i, pose_i), (shape_j, pose_j) = shape(i), shape(j)
        d = coal.distance(shape_i, pose_i, shape_j, pose_j, _REQUEST, result)
        if np.isfinite(d) and d > -1e3:
            normal[k] = result.normal
            nearest[k, 0], nearest[k, 1] = result.getNearestPoint1(), result.getNearestPoint2()
        else:
            # Deep penetration where EPA gives up: centre-line estimate, only its sign matters.
            x = kin.p_WC[j] - kin.p_WC[i]
            norm = float(np.linalg.norm(x))
            normal[k] = x / norm if norm > 0.0 else (0.0, 0.0, 1.0)
            d = norm - float(kin.a[i] + kin.a[j])
            nearest[k, 0], nearest[k, 1] = kin.p_WC[i], kin.p_WC[j]
        distance[k] = d
    # The gradient rows of all pairs in one compiled loop (numpy cost ~10 us a pair).
    index = np.array(pairs, dtype=np.int64).reshape(len(pairs), 2)
    arrays = (kin.J_lin, kin.J_ang, kin.p_WC, index, normal, nearest)
    call_kernel(kernels().pair_distance_rows, arrays, grad)
    return distance, grad


def self_collision_term(
    kin: EllipsoidKinematics, params: SelfCollisionParams
) -> SelfCollisionResult:
    """``S(q) = sum_ij c(d_ij)`` over the checked pairs, with its gradient.

    Pairs whose bounding capsules (radius ``b`` around the ellipsoid's long axis) are farther
    apart than the influence distance contribute nothing and skip coal; their ``distance_m``
    is that lower bound.
    """
    nv = kin.J_lin.shape[-1]
    if not params.pairs:
        return SelfCollisionResult(0.0, np.zeros(nv), np.zeros(0))
    arrays = (kin.p_WC, kin.R_WE, kin.a, kin.b)
    gaps = call_kernel(kernels().capsule_gaps, arrays, params._pair_index)
    near = np.flatnonzero(gaps < params.influence_distance_m)
    if near.size == 0:
        return SelfCollisionResult(0.0, np.zeros(nv), gaps)
    distance = gaps.copy()
    d, dd_dq = ellipsoid_pair_distances(kin, tuple(params.pairs[k] for k in near))
    distance[near] = d
    gradient = np.empty(nv)  # inverse_distance_barrier's value and slope, summed, compiled
    limits = (params.distance_floor_m, params.influence_distance_m)
    value = call_kernel(kernels().barrier_sum, (d, dd_dq), *limits, gradient)
    return SelfCollisionResult(float(value), gradient, distance)
