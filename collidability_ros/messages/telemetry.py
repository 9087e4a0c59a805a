"""Layout of the controller's per-step telemetry (``~/telemetry``, std_msgs/Float64MultiArray).

Pure Python: packs a :class:`~collidability_ros.core.control.controller.ControllerOutput` into a
flat list of floats plus block labels, and unpacks it, so that the node, the in-process simulator's
recording and the report share one definition. Blocks, in order (``layout.dim[k].label`` is
the block name, ``layout.dim[k].size`` its length):

- ``scalars`` (:data:`SCALARS`): time [s], measure value, manipulability H, null-space speed
  ``|qdot_N|`` [rad/s], task scale, null scale, pseudoinverse damping, infeasible (0/1),
  controller step time [us];
- ``qdot_N`` (n): null-space joint velocity [rad/s];
- ``pair_region`` (L x N, row-major by link): collidability region codes
  (:class:`~collidability_ros.core.measures.collidability.Region`);
- ``pair_distance_m`` (L x N): predicted distance per pair [m];
- ``joint_saturation`` (n): per joint 0 (free), 1 (the law's command, or for the dynamic law
  its torque or acceleration, on a bound) or 2 (held at a bound by SNS, removed from the task);
  of the law's command, before the safety filter;
- ``safety`` (:data:`SAFETY`): the safety filter's step
  (:mod:`collidability_ros.core.laws.safety`): its status (0 unchanged, 4 slowed for a collision,
  5 halted: no command within the bounds held every pair clear), the pairs it constrained, the
  smallest signed distance it saw [m] (inf: none within its influence distance), the largest
  excess of a row over its bound [m/s] and what the change cost the task ([m/s] kinematic, [m/s^2]
  dynamic); NaN when the filter is off.

Recordings made before ``joint_saturation`` (four blocks) or ``safety`` (five) existed still
decode, with those blocks empty.

The first dimension's ``stride`` holds L (links) and the second's N (obstacles) is implied by
``size / L`` of the pair blocks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from collidability_ros.core.exceptions import InputError

__all__ = ['SCALARS', 'SAFETY', 'Telemetry', 'pack', 'unpack']

SCALARS = (
    't_s',
    'measure_value',
    'manipulability',
    'nullspace_speed_rad_s',
    'task_scale',
    'null_scale',
    'damping',
    'infeasible',
    'controller_step_us',
)
SAFETY = ('status', 'active_rows', 'min_distance_m', 'max_violation_m_s', 'task_change')
BLOCKS = ('scalars', 'qdot_N', 'pair_region', 'pair_distance_m', 'joint_saturation', 'safety')
_LEGACY_BLOCKS = (BLOCKS[:4], BLOCKS[:5])
JOINT_FREE, JOINT_ON_BOUND, JOINT_SNS = 0, 1, 2


@dataclass(frozen=True)
class Telemetry:
    """One decoded telemetry sample.

    Attributes:
        scalars: Values named by :data:`SCALARS`.
        qdot_N: Null-space joint velocity [rad/s], (n,).
        pair_region: Region codes, (L, N).
        pair_distance_m: Predicted distances [m], (L, N).
        joint_saturation: Per-joint saturation codes (``JOINT_*``), (n,); empty for old
            recordings.
        safety: Values named by :data:`SAFETY` (NaN: the filter is off); empty for old
            recordings.
    """

    scalars: dict[str, float]
    qdot_N: np.ndarray
    pair_region: np.ndarray
    pair_distance_m: np.ndarray
    joint_saturation: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    safety: dict[str, float] = field(default_factory=dict)


def _joint_saturation(output) -> list[float]:
    """The ``joint_saturation`` block of a controller output."""
    codes = [float(JOINT_FREE)] * len(output.qdot_N)
    for j in getattr(output, 'saturated_joints', ()):
        codes[j] = float(JOINT_ON_BOUND)
    for j in getattr(output, 'sns_joints', ()):
        codes[j] = float(JOINT_SNS)
    return codes


def _safety(output) -> list[float]:
    """The ``safety`` block of a controller output (NaN when the filter is off)."""
    safety = getattr(output, 'safety', None)
    if safety is None:
        return [float('nan')] * len(SAFETY)
    return [
        float(safety.status),
        float(safety.active_rows),
        float(safety.min_distance_m),
        float(safety.max_violation_m_s),
        float(safety.task_change),
    ]


def pack(output, step_us: float, n_links: int) -> tuple[list[tuple[str, int, int]], list[float]]:
    """``(dims, data)`` for a controller output: dims are ``(label, size, stride)``."""
    pairs = output.measure.pairs
    if pairs is None:
        region = distance = np.zeros((n_links, 0))
    else:
        region, distance = pairs.region, pairs.predicted_distance_m
    scalars = [
        output.t_s,
        output.measure.value,
        output.manipulability.value,
        float(np.linalg.norm(output.qdot_N)),
        output.task_scale,
        output.null_scale,
        output.damping,
        float(output.infeasible),
        step_us,
    ]
    blocks = [
        scalars,
        list(output.qdot_N),
        region.ravel().tolist(),
        distance.ravel().tolist(),
        _joint_saturation(output),
        _safety(output),
    ]
    dims = [(label, len(b), n_links) for label, b in zip(BLOCKS, blocks, strict=True)]
    return dims, [float(x) for b in blocks for x in b]


def unpack(dims: list[tuple[str, int, int]], data: list[float]) -> Telemetry:
    """Inverse of :func:`pack`; a wrong layout raises InputError naming what is wrong."""
    labels = tuple(d[0] for d in dims)
    if labels != BLOCKS and labels not in _LEGACY_BLOCKS:
        raise InputError('telemetry.layout.dim', labels, f'expected blocks {BLOCKS}')
    sizes = [d[1] for d in dims]
    if sum(sizes) != len(data) or sizes[0] != len(SCALARS):
        raise InputError('telemetry.data', len(data), f'expected {sum(sizes)} values')
    n_links = dims[0][2]
    values = np.asarray(data, dtype=float)
    edges = np.cumsum([0] + sizes)
    parts = [values[edges[k] : edges[k + 1]] for k in range(len(labels))]
    n_obs = sizes[2] // n_links if n_links else 0
    return Telemetry(
        scalars=dict(zip(SCALARS, parts[0].tolist(), strict=True)),
        qdot_N=parts[1],
        pair_region=parts[2].reshape(n_links, n_obs).astype(np.int8),
        pair_distance_m=parts[3].reshape(n_links, n_obs),
        joint_saturation=(parts[4] if len(parts) > 4 else np.zeros(0)).astype(np.int8),
        safety=dict(zip(SAFETY, parts[5].tolist(), strict=True)) if len(parts) > 5 else {},
    )
