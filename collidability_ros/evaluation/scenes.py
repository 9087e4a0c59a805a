"""The sweep file and the random moving-obstacle scenes it describes.

A sweep file (``config/sweeps/<arm>.yaml``) has one top-level mapping ``sweep:`` with the base
parameter file per law, the measures and gain factors to run, and the distributions of a scene:

- start configuration: joint positions uniform within the robot's joint limits (less
  ``start.joint_margin_rad``; continuous joints in [-pi, pi]), manipulability
  ``H = sqrt(det(J J^T))`` at least ``start.manipulability_min`` at the start and along the
  task-only motion, no link-obstacle clearance below ``start.clearance_min_m`` at t = 0,
  (optionally) no two link ellipsoids that may collide closer than
  ``start.self_clearance_min_m`` (exact distances, :mod:`~collidability_ros.core.
  measures.self_collision`), (optionally) no two collision objects of the robot's real
  geometry closer than ``start.geometry_self_clearance_min_m`` (the convex hulls and pairs the
  run's metrics judge, :mod:`~collidability_ros.core.model.geometry`), and no link below the
  base file's keep-out plane, if it has one;
- a feasible path: the task-only motion (the roll-out below) ends on the path's end, keeps
  every bounded joint ``start.joint_margin_rad`` inside its limits, needs at most
  ``start.task_speed_max_fraction`` of the kinematic law's joint speed bound (at the path's
  constant velocity; the rest-to-rest peak is twice that) and at most
  ``start.task_torque_max_fraction`` of the dynamic law's torque bound (inverse dynamics of
  the rest-to-rest motion along the same joint path, gravity included), so that the null
  space keeps room for avoidance;
- end-effector path: a straight line, direction uniform on the sphere or in the horizontal
  plane, length and duration uniform; the kinematic law follows it at constant velocity, the
  dynamic law rest to rest (bang-bang), over the same segment and time;
- spheres: count, radius, speed uniform; each is aimed at a random point of the long axis of a
  random link (of ``obstacles.aim_links``, default every link ellipsoid) at a random time of
  the path, as that link moves under the task alone (a
  kinematic roll-out of ``qdot = J^+ (xdot_d + K_p (x_d - x))``), and offset from that point by
  a random miss distance perpendicular to its velocity; a miss of 0 sends the sphere's centre
  through the link's axis.

A draw that fails a start condition is redrawn (up to ``start.max_draws`` times); each scene
counts its redraws by reason: ``singular`` (manipulability, or the path's end out of reach),
``limit`` (a joint limit, the speed or the torque fraction along the path), ``collision``
(spheres, other links or the plane at t = 0). Scene k depends only on (seed, k): its generator
is seeded with ``numpy.random.SeedSequence(seed, spawn_key=(k,))``, the k-th child of
``SeedSequence(seed).spawn``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import os
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
import yaml

from ..core.config.scenario import SCHEMAS, Scenario, anchor_file_parameters, load_scenario
from ..core.control.controller import TrajectorySpec
from ..core.exceptions import ConfigError
from ..core.measures.conventional import clearances
from ..core.measures.plane import ellipsoid_plane_distance
from ..core.measures.self_collision import ellipsoid_pair_distances, self_collision_pairs
from ..core.model.geometry import RobotGeometry, geometry_of
from ..core.model.obstacles import SphereObstacles
from ..core.model.robot import RobotModel

__all__ = [
    'MEASURE_VARIANTS',
    'MeasureVariant',
    'Range',
    'SweepSpec',
    'Scene',
    'load_sweep',
    'scene_rng',
    'sample_scene',
    'base_scenario',
]


class MeasureVariant(NamedTuple):
    """What a measure label of a sweep runs.

    Attributes:
        measure: The controller's measure (``'none'`` for a peer).
        transition: The collidability transition (``'paper'`` or ``'smooth'``).
        safe: Run with the safety filter (:mod:`collidability_ros.core.laws.safety`): the base
            file's ``SafetyConfig`` if it has one, else the defaults; without it the filter is
            off whatever the base file says.
        peer: ``None`` (this package's controller) or the peer controller run instead
            (``'neo'``: NEO, :mod:`.neo`).
        laws: The laws the label runs with (a peer runs where it has a law).
    """

    measure: str
    transition: str = 'paper'
    safe: bool = False
    peer: str | None = None
    laws: tuple[str, ...] = ('kinematic', 'dynamic')

    @property
    def alpha_free(self) -> bool:
        """The run does not depend on ``alpha_measure`` (run once, at factor 1)."""
        return self.measure == 'none'


# Measure label of a sweep -> what it runs.
MEASURE_VARIANTS = {
    'collidability': MeasureVariant('collidability'),
    'conventional': MeasureVariant('conventional'),
    'none': MeasureVariant('none'),
    'collidability_smooth': MeasureVariant('collidability', 'smooth'),
    'collidability_safe': MeasureVariant('collidability', safe=True),
    'conventional_safe': MeasureVariant('conventional', safe=True),
    'none_safe': MeasureVariant('none', safe=True),
    'collidability_smooth_safe': MeasureVariant('collidability', 'smooth', safe=True),
    # NEO (Haviland and Corke 2021) is a velocity controller: the kinematic law's plant only.
    'neo': MeasureVariant('none', peer='neo', laws=('kinematic',)),
}
LAWS = ('kinematic', 'dynamic')
DIRECTIONS = ('sphere', 'horizontal')
# The keys of a sweep file's sweep: section.
SWEEP_KEYS = (
    'name', 'extends', 'base', 'laws', 'measures', 'alpha_factors', 'transition_band_rad',
    'tail_s', 'start', 'path', 'obstacles', 'parameters',
)  # fmt: skip
# Task-only roll-out used to aim the spheres and to check the path: step [s] and gain [1/s].
_ROLLOUT_STEP_S = 0.01
_ROLLOUT_GAIN_PER_S = 20.0
# The roll-out must end this close to the path's end [m], else the path is out of reach.
_ROLLOUT_TOLERANCE_M = 0.05


@dataclass(frozen=True)
class Range:
    """A closed interval [low, high] sampled uniformly (integers inclusive for counts)."""

    low: float
    high: float

    def draw(self, rng: np.random.Generator) -> float:
        return float(self.low + (self.high - self.low) * rng.random())

    def draw_int(self, rng: np.random.Generator) -> int:
        return int(rng.integers(int(self.low), int(self.high) + 1))


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file.

    Attributes:
        name: Sweep name (the arm).
        path: The sweep file.
        base: Base parameter file per law, in the order of ``laws``.
        laws: Laws to run.
        measures: Measure labels to run (keys of :data:`MEASURE_VARIANTS`).
        alpha_factors: Multiples of the base file's ``alpha_measure`` to run (the effort axis
            of the matched-avoidance comparison); ``none`` runs once.
        transition_band_rad: Band of the ``smooth`` transition [rad].
        tail_s: Simulated time after the path ends [s].
        manipulability_min: Lowest H at the start and along the task-only motion.
        clearance_min_m: Lowest link-obstacle clearance at t = 0 [m].
        joint_margin_rad: Start this far inside each bounded joint's limits [rad or m].
        self_clearance_min_m: Lowest distance between two link ellipsoids that may collide
            (the base file's self-collision pairs, else links not on adjacent joints) [m];
            ``None`` disables the check.
        geometry_self_clearance_min_m: Lowest self-clearance of the robot's real collision
            geometry at t = 0: the convex hulls and object pairs of the base file's plant robot
            that the run's metrics judge (``min_self_clearance_m``) [m]; ``None`` disables it.
        max_draws: Draws per scene before giving up.
        task_speed_max_fraction: Largest |qdot_i| / qdot_max_i of the task-only motion at the
            path's constant velocity (the kinematic base file's bound); ``None``: no check.
        task_torque_max_fraction: Largest |tau_i| / tau_max_i of the rest-to-rest task-only
            motion (the dynamic base file's robot and bound); ``None``: no check.
        path_direction: ``'sphere'`` or ``'horizontal'``.
        path_length_m: Path length [m].
        path_duration_s: Path duration [s].
        obstacle_count: Number of spheres.
        obstacle_radius_m: Sphere radius [m].
        obstacle_speed_m_s: Sphere speed [m/s].
        obstacle_direction: ``'sphere'`` or ``'horizontal'``.
        aim_time_fraction: Aim time as a fraction of the path duration.
        aim_links: Names of the link ellipsoids the spheres are aimed at; ``None``: every one.
        miss_distance_m: Offset of the sphere's centre from the aimed point [m].
        parameters: Node -> parameter name -> value, applied over every base file.
    """

    name: str
    path: Path
    base: tuple[Path, ...]
    laws: tuple[str, ...]
    measures: tuple[str, ...]
    alpha_factors: tuple[float, ...]
    transition_band_rad: float
    tail_s: float
    manipulability_min: float
    clearance_min_m: float
    joint_margin_rad: float
    self_clearance_min_m: float | None
    geometry_self_clearance_min_m: float | None
    max_draws: int
    task_speed_max_fraction: float | None
    task_torque_max_fraction: float | None
    path_direction: str
    path_length_m: Range
    path_duration_s: Range
    obstacle_count: Range
    obstacle_radius_m: Range
    obstacle_speed_m_s: Range
    obstacle_direction: str
    aim_time_fraction: Range
    miss_distance_m: Range
    aim_links: tuple[str, ...] | None
    parameters: dict = field(default_factory=dict, hash=False)
    raw: dict = field(default_factory=dict, compare=False, hash=False, repr=False)

    def base_for(self, law: str) -> Path:
        """The base parameter file of ``law``."""
        return self.base[self.laws.index(law)]

    def base_scenario(self, law: str | None = None) -> Scenario:
        """The base file of ``law`` (default: the first) with :attr:`parameters` over it."""
        return base_scenario(self.base[0] if law is None else self.base_for(law), self.parameters)


def _get(section: dict, key: str, where: str, default: Any = ...) -> Any:
    if key in section:
        return section[key]
    if default is ...:
        raise ConfigError(f'{where}.{key}', None, 'a value (missing)')
    return default


def _range(section: dict, key: str, where: str, low_min: float = 0.0) -> Range:
    value = _get(section, key, where)
    name = f'{where}.{key}'
    if isinstance(value, int | float):
        value = [value, value]
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, int | float) and np.isfinite(v) for v in value)
        or not low_min <= value[0] <= value[1]
    ):
        raise ConfigError(name, value, f'[low, high] with {low_min} <= low <= high, or a number')
    return Range(float(value[0]), float(value[1]))


def _choice(section: dict, key: str, where: str, choices: tuple[str, ...], default: str) -> str:
    value = section.get(key, default)
    if value not in choices:
        raise ConfigError(f'{where}.{key}', value, ' or '.join(choices))
    return value


def _positive(value: Any, name: str, allow_zero: bool = False) -> float:
    ok = isinstance(value, int | float) and np.isfinite(value)
    if not ok or value < 0.0 or (value == 0.0 and not allow_zero):
        raise ConfigError(name, value, 'a finite number ' + ('>= 0' if allow_zero else '> 0'))
    return float(value)


def _sweep_document(path: Path, seen: tuple[Path, ...] = ()) -> dict:
    """The sweep file's document with ``sweep.extends`` resolved.

    ``extends: other.yaml`` (relative to this file) starts from that file's ``sweep:``
    section: this file's keys replace its keys, and a mapping (``base``, ``start``, ``path``,
    ``obstacles``) is merged key by key; the other file's base files are rewritten relative
    to this file, and its ``name`` is not inherited (the default is this file's stem).
    """
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError('sweep file', str(path), f'a readable YAML file ({err})') from err
    if not isinstance(document, dict) or not isinstance(document.get('sweep'), dict):
        raise ConfigError('sweep file', str(path), 'a mapping with a top-level sweep: section')
    s = document['sweep']
    parent_name = s.get('extends')
    if parent_name is None:
        return document
    parent_path = (path.parent / str(parent_name)).resolve()
    if parent_path in seen or parent_path == path.resolve():
        raise ConfigError('sweep.extends', parent_name, 'a chain of sweep files without a cycle')
    parent = dict(_sweep_document(parent_path, (*seen, path.resolve()))['sweep'])
    parent.pop('name', None)
    parent.pop('extends', None)
    if isinstance(parent.get('base'), dict):
        here = path.parent.resolve()
        parent['base'] = {
            law: os.path.relpath((parent_path.parent / str(file)).resolve(), here)
            for law, file in parent['base'].items()
        }
    merged = dict(parent)
    for key, value in s.items():
        if isinstance(value, dict) and isinstance(parent.get(key), dict):
            merged[key] = {**parent[key], **value}
        else:
            merged[key] = value
    return {**document, 'sweep': merged}


def _parameters(section: Any, path: Path, base: tuple[Path, ...]) -> dict:
    """``sweep.parameters``: node -> parameter -> value, applied over every base file.

    Checked here by loading each base file with them (an error names the sweep file's key);
    file parameters are relative to the sweep file.
    """
    if section is None or section == {}:
        return {}
    nodes = ', '.join(SCHEMAS)
    if not isinstance(section, dict) or not all(
        node in SCHEMAS and isinstance(group, dict) for node, group in section.items()
    ):
        raise ConfigError(
            'sweep.parameters', section, f'a mapping node -> parameters; nodes {nodes}'
        )
    parameters = {
        node: anchor_file_parameters(group, path.parent.resolve())
        for node, group in section.items()
    }
    for file in base:
        try:
            base_scenario(file, parameters)
        except ConfigError as err:
            raise ConfigError(
                f'sweep.parameters.{err.name}', err.value, err.allowed, str(path)
            ) from err
    return parameters


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (base file paths are relative to it).

    The file may start from another one (``sweep.extends``, see :func:`_sweep_document`);
    :attr:`SweepSpec.raw` is then the merged document (a resumed sweep must match it).
    """
    path = Path(path)
    document = _sweep_document(path)
    s = document['sweep']
    unknown = sorted(set(s) - set(SWEEP_KEYS))
    if unknown:
        raise ConfigError(
            f'sweep.{unknown[0]}', s[unknown[0]], 'keys among ' + ', '.join(SWEEP_KEYS)
        )
    base_section = _get(s, 'base', 'sweep')
    if not isinstance(base_section, dict) or not base_section:
        raise ConfigError('sweep.base', base_section, 'a mapping law -> parameter file')
    laws = tuple(s.get('laws', list(base_section)))
    for law in laws:
        if law not in LAWS or law not in base_section:
            raise ConfigError('sweep.laws', list(laws), f'laws among {list(base_section)}')
    base = tuple((path.parent / base_section[law]).resolve() for law in laws)
    for law, file in zip(laws, base, strict=True):
        if not file.is_file():
            raise ConfigError(f'sweep.base.{law}', str(file), 'an existing parameter file')
    parameters = _parameters(s.get('parameters', {}), path, base)
    measures = tuple(s.get('measures', ['collidability', 'conventional', 'none']))
    for m in measures:
        if m not in MEASURE_VARIANTS:
            raise ConfigError('sweep.measures', m, ', '.join(MEASURE_VARIANTS))
    factors = tuple(_positive(f, 'sweep.alpha_factors') for f in s.get('alpha_factors', [1]))
    if not factors or len(set(factors)) != len(factors):
        raise ConfigError('sweep.alpha_factors', list(factors), 'distinct numbers > 0')
    start = s.get('start', {}) or {}
    path_section = _get(s, 'path', 'sweep')
    obstacles = _get(s, 'obstacles', 'sweep')
    self_clearance = start.get('self_clearance_min_m', None)
    geometry_self_clearance = start.get('geometry_self_clearance_min_m', None)
    max_draws = start.get('max_draws', 200)
    if not isinstance(max_draws, int) or max_draws < 1:
        raise ConfigError('sweep.start.max_draws', max_draws, 'a whole number >= 1')
    fractions = {}
    for key in ('task_speed_max_fraction', 'task_torque_max_fraction'):
        value = start.get(key, None)
        fractions[key] = None if value is None else _positive(value, f'sweep.start.{key}')
    count = _range(obstacles, 'count', 'sweep.obstacles', low_min=1.0)
    aim = _range(obstacles, 'aim_time_fraction', 'sweep.obstacles')
    if aim.high > 1.0:
        raise ConfigError(
            'sweep.obstacles.aim_time_fraction', [aim.low, aim.high], 'within [0, 1]'
        )
    aim_links = obstacles.get('aim_links', None)
    if aim_links is not None:
        if (
            not isinstance(aim_links, list)
            or not aim_links
            or not all(isinstance(n, str) for n in aim_links)
            or len(set(aim_links)) != len(aim_links)
        ):
            raise ConfigError(
                'sweep.obstacles.aim_links', aim_links, 'a list of distinct link ellipsoid names'
            )
        aim_links = tuple(aim_links)
    return SweepSpec(
        name=str(s.get('name', path.stem)),
        path=path.resolve(),
        base=base,
        laws=laws,
        measures=measures,
        alpha_factors=factors,
        transition_band_rad=_positive(
            s.get('transition_band_rad', 0.1), 'sweep.transition_band_rad'
        ),
        tail_s=_positive(s.get('tail_s', 0.5), 'sweep.tail_s', allow_zero=True),
        manipulability_min=_positive(
            start.get('manipulability_min', 0.0), 'sweep.start.manipulability_min', True
        ),
        clearance_min_m=_positive(
            start.get('clearance_min_m', 0.0), 'sweep.start.clearance_min_m', True
        ),
        joint_margin_rad=_positive(
            start.get('joint_margin_rad', 0.0), 'sweep.start.joint_margin_rad', True
        ),
        self_clearance_min_m=None
        if self_clearance is None
        else _positive(self_clearance, 'sweep.start.self_clearance_min_m', True),
        geometry_self_clearance_min_m=None
        if geometry_self_clearance is None
        else _positive(geometry_self_clearance, 'sweep.start.geometry_self_clearance_min_m', True),
        max_draws=max_draws,
        **fractions,
        path_direction=_choice(path_section, 'direction', 'sweep.path', DIRECTIONS, 'sphere'),
        path_length_m=_range(path_section, 'length_m', 'sweep.path'),
        path_duration_s=_range(path_section, 'duration_s', 'sweep.path'),
        obstacle_count=count,
        obstacle_radius_m=_range(obstacles, 'radius_m', 'sweep.obstacles'),
        obstacle_speed_m_s=_range(obstacles, 'speed_m_s', 'sweep.obstacles'),
        obstacle_direction=_choice(
            obstacles, 'direction', 'sweep.obstacles', DIRECTIONS, 'sphere'
        ),
        aim_time_fraction=aim,
        miss_distance_m=_range(obstacles, 'miss_distance_m', 'sweep.obstacles'),
        aim_links=aim_links,
        parameters=parameters,
        raw=document,
    )


@dataclass(frozen=True)
class Scene:
    """One random scene, the same for every law and measure.

    Attributes:
        index: k.
        q0: Start configuration, Pinocchio's q (nq,) (continuous joints as (cos, sin)).
        path_m: End-effector displacement over the path [m], (3,).
        path_duration_s: Path duration [s].
        duration_s: Simulated time [s] (path plus tail).
        p_WO: Sphere centres at t = 0 [m], (N, 3).
        v_WO: Sphere velocities [m/s], (N, 3).
        radius_m: Sphere radii [m], (N,).
        aim_link: Aimed link per sphere, (N,).
        aim_time_s: Aim time per sphere [s], (N,).
        miss_distance_m: Miss distance per sphere [m], (N,).
        redraws: Rejected draws before this one, by reason.
    """

    index: int
    q0: tuple[float, ...]
    path_m: tuple[float, float, float]
    path_duration_s: float
    duration_s: float
    p_WO: tuple[tuple[float, float, float], ...]
    v_WO: tuple[tuple[float, float, float], ...]
    radius_m: tuple[float, ...]
    aim_link: tuple[int, ...]
    aim_time_s: tuple[float, ...]
    miss_distance_m: tuple[float, ...]
    redraws: dict[str, int] = field(hash=False)

    @property
    def obstacles(self) -> SphereObstacles:
        """The spheres, stamped at t = 0."""
        names = tuple(f'sphere{j}' for j in range(len(self.radius_m)))
        return SphereObstacles(self.p_WO, self.v_WO, self.radius_m, 0.0, names)

    def trajectory(self, law: str) -> TrajectorySpec:
        """The path as the law follows it: constant velocity or rest-to-rest bang-bang."""
        d = np.asarray(self.path_m)
        T = self.path_duration_s
        if law == 'kinematic':
            return TrajectorySpec('constant_velocity', tuple(d / T), T)
        # Bang-bang: the first half accelerates at a, so the length is a T^2 / 4.
        return TrajectorySpec('bang_bang', tuple(4.0 * d / (T * T)), T)

    def describe(self) -> dict[str, float]:
        """Scalar descriptors of the scene for the results table."""
        return {
            'n_obstacles': len(self.radius_m),
            'path_length_m': float(np.linalg.norm(self.path_m)),
            'path_duration_s': self.path_duration_s,
            'min_miss_distance_m': float(min(self.miss_distance_m)),
            'redraws': int(sum(self.redraws.values())),
            'redraws_collision': int(self.redraws.get('collision', 0)),
            'redraws_singular': int(self.redraws.get('singular', 0)),
            'redraws_limit': int(self.redraws.get('limit', 0)),
        }


_BASES: dict[tuple[Path, str], Scenario] = {}


def base_scenario(path: Path, parameters: dict | None = None) -> Scenario:
    """The base parameter file with the sweep's ``parameters`` over it, loaded once per process."""
    key = (Path(path), repr(sorted((parameters or {}).items())))
    if key not in _BASES:
        _BASES[key] = load_scenario(key[0], parameters or None)
    return _BASES[key]


def scene_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of scene ``index``: the ``index``-th child of ``SeedSequence(seed)``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def _direction(rng: np.random.Generator, kind: str) -> np.ndarray:
    if kind == 'horizontal':
        angle = rng.uniform(-np.pi, np.pi)
        return np.array([np.cos(angle), np.sin(angle), 0.0])
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _perpendicular(rng: np.random.Generator, d: np.ndarray) -> np.ndarray:
    """A random unit vector perpendicular to the unit vector d."""
    while True:
        v = rng.normal(size=3)
        v -= v.dot(d) * d
        norm = np.linalg.norm(v)
        if norm > 1e-6:
            return v / norm


def _limits(robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    if getattr(robot, 'limits', None) is not None:
        return (
            np.array(robot.limits.lower_rad, dtype=float),
            np.array(robot.limits.upper_rad, dtype=float),
        )
    return (
        np.array(robot.model.lowerPositionLimit, dtype=float),
        np.array(robot.model.upperPositionLimit, dtype=float),
    )


def _bounded(robot: RobotModel) -> np.ndarray:
    """Joints with finite limits less than a turn apart, (nv,) bool."""
    low, high = _limits(robot)
    return np.isfinite(low) & np.isfinite(high) & (high - low <= 2.0 * np.pi + 1e-6)


def _joint_bounds(robot: RobotModel, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the joint positions per velocity DoF [rad or m], ``margin`` inside the limits.

    Continuous (unbounded) joints, and ranges wider than a turn, draw their angle in [-pi, pi].
    """
    low, high = _limits(robot)
    unbounded = ~_bounded(robot)
    low[unbounded], high[unbounded] = -np.pi, np.pi
    low[~unbounded] += margin
    high[~unbounded] -= margin
    if not np.all(low < high):
        raise ConfigError('sweep.start.joint_margin_rad', margin, 'less than half of each range')
    return low, high


def _configuration(robot: RobotModel, x: np.ndarray) -> np.ndarray:
    """Pinocchio's q of joint positions x (continuous joints as (cos, sin))."""
    if hasattr(robot, 'configuration'):
        return robot.configuration(x)
    return x


def _ee_jacobian(robot: RobotModel, data: pin.Data, q: np.ndarray):
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    J = pin.getFrameJacobian(robot.model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    return data.oMf[robot.ee_frame_id].translation.copy(), J


def _rollout(robot: RobotModel, data: pin.Data, q0: np.ndarray, path_m, T: float):
    """Task-only motion along the path at constant velocity.

    Returns the configurations (steps + 1, nq), the step [s], the lowest H and the error at the
    end [m].
    """
    p0, _ = _ee_jacobian(robot, data, q0)
    velocity = np.asarray(path_m) / T
    steps = int(np.ceil(T / _ROLLOUT_STEP_S))
    dt = T / steps
    q = q0.copy()
    qs, h_min = [q0.copy()], np.inf
    for k in range(steps):
        x, J = _ee_jacobian(robot, data, q)
        h_min = min(h_min, float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0))))
        x_d = p0 + velocity * (k * dt)
        xdot = velocity + _ROLLOUT_GAIN_PER_S * (x_d - x)
        q = pin.integrate(robot.model, q, np.linalg.pinv(J) @ xdot * dt)
        qs.append(q.copy())
    x, J = _ee_jacobian(robot, data, q)
    h_min = min(h_min, float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0))))
    error = float(np.linalg.norm(x - (p0 + np.asarray(path_m))))
    return np.array(qs), dt, h_min, error


def _joint_speeds(robot: RobotModel, qs: np.ndarray, dt: float) -> np.ndarray:
    """Joint velocities between consecutive configurations of a roll-out, (steps, nv)."""
    steps = zip(qs[:-1], qs[1:], strict=True)
    return np.array([pin.difference(robot.model, a, b) / dt for a, b in steps])


def _rest_to_rest_torque(robot: RobotModel, qs: np.ndarray, qdot: np.ndarray, T: float):
    """Inverse-dynamics torque of the rest-to-rest (bang-bang) motion along a roll-out's path.

    The roll-out samples the joint path q(s) at s = k / steps; the bang-bang timing s(t)
    accelerates at 4 / T^2 over the first half and decelerates over the second, so
    qdot = q' sdot and qddot = q' sddot + q'' sdot^2. Returns |tau| per sample, (steps, nv).
    """
    steps = len(qdot)
    dq = qdot * (T / steps)  # q(s_k+1) - q(s_k)
    a_s = 4.0 / (T * T)
    data = robot.create_data()
    torques = np.empty_like(qdot)
    previous = dq[0]
    for k in range(steps):
        s = (k + 0.5) / steps
        q = pin.interpolate(robot.model, qs[k], qs[k + 1], 0.5)
        q1 = dq[k] * steps
        q2 = (dq[k] - previous) * steps * steps if k else np.zeros_like(q1)
        previous = dq[k]
        sdot2 = 2.0 * a_s * min(s, 1.0 - s)
        sddot = a_s if s < 0.5 else -a_s
        torques[k] = pin.rnea(robot.model, data, q, q1 * np.sqrt(sdot2), q1 * sddot + q2 * sdot2)
    return np.abs(torques)


def _path_within_limits(spec: SweepSpec, robot: RobotModel, qs, dt, T, low, high) -> bool:
    """The roll-out keeps the joint margin, the speed fraction and the torque fraction.

    ``low``, ``high``: the bounds of the start draw; a joint drawn in [-pi, pi] because it is
    continuous (or spans more than a turn) is not bounded along the path.
    """
    x = np.array([robot.positions(q) for q in qs])
    bounded = _bounded(robot)
    if np.any(x[:, bounded] < low[bounded]) or np.any(x[:, bounded] > high[bounded]):
        return False
    qdot = _joint_speeds(robot, qs, dt)
    if spec.task_speed_max_fraction is not None:
        limit = _speed_limit(spec)
        if np.max(np.abs(qdot) / limit) > spec.task_speed_max_fraction:
            return False
    if spec.task_torque_max_fraction is not None and 'dynamic' in spec.laws:
        dynamic = spec.base_scenario('dynamic').controller
        if dynamic.robot.model.nq != robot.model.nq:
            raise ConfigError(
                'sweep.base.dynamic',
                str(spec.base_for('dynamic')),
                f'the same arm as sweep.base.{spec.laws[0]} (nq {robot.model.nq})',
            )
        limit = np.broadcast_to(dynamic.controller.dynamic.torque_limit_nm, robot.nv)
        torque = _rest_to_rest_torque(dynamic.robot, qs, qdot, T)
        if np.max(torque / limit) > spec.task_torque_max_fraction:
            return False
    return True


def _speed_limit(spec: SweepSpec) -> np.ndarray:
    """The joint speed bound: the kinematic base file's, else the robot's limits."""
    if 'kinematic' in spec.laws:
        controller = spec.base_scenario('kinematic').controller
        bound = controller.controller.kinematic.velocity_limit_rad_s
        return np.broadcast_to(bound, controller.robot.nv)
    return np.asarray(spec.base_scenario().controller.robot.limits.velocity_rad_s)


def _aim_indices(spec: SweepSpec, robot: RobotModel) -> tuple[int, ...]:
    """Indices of the ellipsoids the spheres may be aimed at."""
    names = [e.name for e in robot.ellipsoids]
    if spec.aim_links is None:
        return tuple(range(len(names)))
    unknown = [n for n in spec.aim_links if n not in names]
    if unknown:
        raise ConfigError('sweep.obstacles.aim_links', unknown, f'names among {names}')
    return tuple(names.index(n) for n in spec.aim_links)


def _self_pairs(spec: SweepSpec) -> tuple[tuple[int, int], ...]:
    """The ellipsoid pairs the start keeps apart: the controller's, else the core's default.

    The default: pairs whose links are neither on the same joint nor on a parent and child joint.
    """
    controller = spec.base_scenario().controller
    configured = getattr(controller.controller, 'self_collision', None)
    if configured is not None:
        return configured.pairs
    robot = controller.robot
    return self_collision_pairs(robot.model, robot.ellipsoids)


def _real_geometry(spec: SweepSpec) -> RobotGeometry | None:
    """The geometry the start's real self-clearance is checked on, if the sweep asks for it."""
    if spec.geometry_self_clearance_min_m is None:
        return None
    geometry = geometry_of(spec.base_scenario().plant.robot)
    if geometry is None:
        raise ConfigError(
            'sweep.start.geometry_self_clearance_min_m',
            spec.geometry_self_clearance_min_m,
            'null for a robot without collision geometry',
            str(spec.path),
        )
    return geometry


def _start_clear(spec: SweepSpec, kin, obstacles: SphereObstacles, pairs, real, q0) -> bool:
    """Spheres, other links and the keep-out plane (if the base file has one) clear at t = 0.

    ``real``: the geometry whose self-clearance at ``q0`` is checked (:func:`_real_geometry`),
    or None.
    """
    if np.min(clearances(kin, obstacles).distance_m) < spec.clearance_min_m:
        return False
    if spec.self_clearance_min_m is not None and pairs:
        if np.min(ellipsoid_pair_distances(kin, pairs)[0]) < spec.self_clearance_min_m:
            return False
    if real is not None and real.self_pairs:
        distances = real.self_clearances(real.placements(q0))
        if np.min(distances) < spec.geometry_self_clearance_min_m:
            return False
    plane = getattr(spec.base_scenario().controller.controller, 'plane', None)
    if plane is not None:
        if np.min(ellipsoid_plane_distance(kin, np.array(plane.normal), plane.offset_m)[0]) < 0:
            return False
    return True


def sample_scene(spec: SweepSpec, seed: int, index: int) -> Scene:
    """Scene ``index`` of the sweep with ``seed`` (a function of (seed, index) only).

    Raises:
        ConfigError: No draw met the start conditions within ``start.max_draws``.
    """
    rng = scene_rng(seed, index)
    robot = spec.base_scenario().controller.robot
    data = robot.create_data()
    low, high = _joint_bounds(robot, spec.joint_margin_rad)
    pairs = _self_pairs(spec)
    real = _real_geometry(spec)
    aim = _aim_indices(spec, robot)
    redraws = {'collision': 0, 'singular': 0, 'limit': 0}
    for _ in range(spec.max_draws):
        # Every draw takes the same numbers in the same order, whatever is rejected later.
        q0 = _configuration(robot, low + (high - low) * rng.random(robot.nv))
        direction = _direction(rng, spec.path_direction)
        path_m = direction * spec.path_length_m.draw(rng)
        T = spec.path_duration_s.draw(rng)
        n_obs = spec.obstacle_count.draw_int(rng)
        draws = [
            (
                aim[int(rng.integers(len(aim)))],
                rng.uniform(-1.0, 1.0),
                spec.aim_time_fraction.draw(rng),
                spec.miss_distance_m.draw(rng),
                spec.obstacle_radius_m.draw(rng),
                spec.obstacle_speed_m_s.draw(rng),
                _direction(rng, spec.obstacle_direction),
                rng.normal(size=3),
            )
            for _ in range(n_obs)
        ]
        qs, dt, h_min, error = _rollout(robot, data, q0, path_m, T)
        if h_min < spec.manipulability_min or error > _ROLLOUT_TOLERANCE_M:
            redraws['singular'] += 1
            continue
        if not _path_within_limits(spec, robot, qs, dt, T, low, high):
            redraws['limit'] += 1
            continue
        p_WO, v_WO, radius, links, times, misses = [], [], [], [], [], []
        for link, s, fraction, miss, r, speed, d, normal in draws:
            t_aim = fraction * T
            q_aim = qs[min(int(round(t_aim / dt)), len(qs) - 1)]
            kin = robot.ellipsoid_kinematics(data, q_aim)
            p_aim = kin.p_WC[link] + s * kin.a[link] * kin.R_WE[link][:, 0]
            offset = normal - normal.dot(d) * d
            offset = offset / max(np.linalg.norm(offset), 1e-12)
            centre = p_aim + miss * offset
            p_WO.append(tuple((centre - speed * t_aim * d).tolist()))
            v_WO.append(tuple((speed * d).tolist()))
            radius.append(r)
            links.append(link)
            times.append(t_aim)
            misses.append(float(miss))
        obstacles = SphereObstacles(p_WO, v_WO, radius)
        kin0 = robot.ellipsoid_kinematics(data, q0)
        if not _start_clear(spec, kin0, obstacles, pairs, real, q0):
            redraws['collision'] += 1
            continue
        return Scene(
            index=index,
            q0=tuple(q0.tolist()),
            path_m=tuple(path_m.tolist()),
            path_duration_s=T,
            duration_s=T + spec.tail_s,
            p_WO=tuple(p_WO),
            v_WO=tuple(v_WO),
            radius_m=tuple(radius),
            aim_link=tuple(links),
            aim_time_s=tuple(times),
            miss_distance_m=tuple(misses),
            redraws=redraws,
        )
    raise ConfigError(
        'sweep.start',
        redraws,
        f'distributions that meet the start conditions within {spec.max_draws} draws '
        f'(scene {index})',
        str(spec.path),
    )
