"""The parameters of the three nodes: names, types, defaults, units, ranges, in one table.

The same table serves the nodes (each :class:`ParamSpec` becomes a ``declare_parameter`` with a
descriptor) and the in-process simulator (which validates a ROS 2 parameter file section
against it). Values are typed as ROS 2 types them: a double parameter needs a floating-point
value (``1.0``, not ``1``), as rclpy requires.

Per-item data use nested names under a list of item names, as ROS 2 parameters are scalars and
flat arrays only: ``obstacles.names: [a, b]`` then ``obstacles.a.radius_m``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from typing import Any

from ..exceptions import ConfigError

__all__ = [
    'ParamSpec',
    'NodeSchema',
    'TRACKER',
    'CONTROLLER',
    'PLANT',
    'SEQUENCER',
    'SCHEMAS',
    'ROBOT_ITEMS',
    'ROBOT_ITEMS_WHEN',
    'flatten',
    'UNSET',
]

TYPES = ('bool', 'int', 'double', 'string', 'double_array', 'string_array')
#: The documented sentinel of an optional parameter left unset (a spec whose default is None),
#: by type: ROS 2 parameters have no null and rcl cannot type an empty list, so a node declares
#: such a parameter with this value, ``ros2 param dump`` writes it, and a file holding it
#: (``''``, ``['']``, ``[.nan]``) is read as unset. None of them is a valid value otherwise.
UNSET = {'string': '', 'string_array': ('',), 'double_array': (math.nan,)}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter.

    Attributes:
        name: Dotted name, e.g. ``kinematic.position_gain_per_s``; ``{item}`` in a per-item spec.
        type: One of ``bool, int, double, string, double_array, string_array``.
        default: Default value (of that type); None: required (per-item parameters) or
            optional, None when not given (fixed parameters).
        description: What it is, with its unit.
        choices: Allowed strings (string parameters).
        min_value: Lower bound (numbers; every element of a double array).
        max_value: Upper bound.
        exclusive_min: The lower bound itself is not allowed.
        length: Required array length, or ``None``.
        allow_empty: An empty array is a valid value (arrays only).
    """

    name: str
    type: str
    default: Any
    description: str
    choices: tuple[str, ...] = ()
    min_value: float | None = None
    max_value: float | None = None
    exclusive_min: bool = False
    length: int | None = None
    allow_empty: bool = False

    def is_unset(self, value: Any) -> bool:
        """True if ``value`` is this optional parameter's :data:`UNSET` sentinel."""
        if self.default is not None or self.type not in UNSET:
            return False
        if self.type == 'double_array':
            return (
                isinstance(value, list | tuple)
                and len(value) == 1
                and isinstance(value[0], float)
                and math.isnan(value[0])
            )
        return value == UNSET[self.type] or (
            self.type == 'string_array' and isinstance(value, list | tuple) and list(value) == ['']
        )

    def allowed(self) -> str:
        """Human-readable statement of what is allowed."""
        parts = [self.type.replace('_', ' ')]
        if self.choices:
            parts = ['one of ' + ', '.join(repr(c) for c in self.choices)]
        if self.length is not None:
            parts.append(f'of length {self.length}')
        if self.min_value is not None:
            parts.append(('> ' if self.exclusive_min else '>= ') + f'{self.min_value:g}')
        if self.max_value is not None:
            parts.append(f'<= {self.max_value:g}')
        return ' '.join(parts)

    def validate(self, value: Any, name: str | None = None, source: str | None = None) -> Any:
        """The value, checked against type, choices, range and length; else ConfigError."""
        name = name or self.name

        def fail() -> ConfigError:
            allowed = self.allowed()
            if self.type in ('double', 'double_array') and _has_integer(value):
                # ROS 2 types 0 as an integer: a double parameter needs 0.0.
                allowed += (
                    ' (write whole numbers with a decimal point, 0.0 not 0, as ROS 2 types them)'
                )
            return ConfigError(name, value, allowed, source)

        if self.type == 'bool':
            if not isinstance(value, bool):
                raise fail()
            return value
        if self.type == 'int':
            if isinstance(value, bool) or not isinstance(value, int):
                raise fail()
            self._check_range(value, fail)
            return value
        if self.type == 'double':
            if isinstance(value, bool) or not isinstance(value, float):
                raise fail()
            self._check_range(value, fail)
            return value
        if self.type == 'string':
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise fail()
            return value
        if not isinstance(value, list | tuple) or (not value and not self.allow_empty):
            raise fail()
        if self.length is not None and len(value) != self.length:
            raise fail()
        if self.type == 'string_array':
            if not all(isinstance(v, str) and v for v in value):
                raise fail()
            return tuple(value)
        if not all(isinstance(v, float) for v in value):
            raise fail()
        for v in value:
            self._check_range(v, fail)
        return tuple(value)

    def _check_range(self, v: float, fail) -> None:
        if isinstance(v, float) and not math.isfinite(v):
            raise fail()
        if self.min_value is not None:
            if v < self.min_value or (self.exclusive_min and v == self.min_value):
                raise fail()
        if self.max_value is not None and v > self.max_value:
            raise fail()


@dataclass(frozen=True)
class NodeSchema:
    """The parameters of one node: fixed ones and per-item groups.

    Attributes:
        node: Node name (section name in parameter files).
        params: Fixed parameters.
        items: Per-item groups: ``(list parameter name, specs with {item} in their names)``.
        item_when: ``(list parameter name, parameter, value)``: that group's items are read
            (and required) only when the parameter has that value; otherwise given item
            values are accepted and ignored.
    """

    node: str
    params: tuple[ParamSpec, ...]
    items: tuple[tuple[str, tuple[ParamSpec, ...]], ...] = ()
    item_when: tuple[tuple[str, str, Any], ...] = ()

    def spec(self, name: str) -> ParamSpec:
        """The spec of a fixed parameter."""
        for spec in self.params:
            if spec.name == name:
                return spec
        raise KeyError(name)

    def item_specs(self, values: Mapping[str, Any]) -> list[tuple[str, ParamSpec]]:
        """(concrete name, spec) of every per-item parameter for the item names in ``values``."""
        out = []
        for list_name, specs in self.items:
            for item in values.get(list_name, ()):
                for spec in specs:
                    out.append((spec.name.replace('{item}', item), spec))
        return out

    def resolve(self, given: Mapping[str, Any], source: str | None = None) -> dict[str, Any]:
        """Defaults overridden by ``given``; unknown names and bad values raise ConfigError."""
        values: dict[str, Any] = {}
        for spec in self.params:
            raw = given.get(spec.name, spec.default)
            # A fixed parameter without default is optional: None when not given.
            unset = spec.default is None and (raw is None or spec.is_unset(raw))
            values[spec.name] = None if unset else spec.validate(raw, source=source)
        # rclpy's own parameters, which a `ros2 param dump` file holds: accepted, not used here.
        known = {spec.name for spec in self.params} | {
            'use_sim_time',
            'start_type_description_service',
        }
        inactive = {
            list_name for list_name, param, value in self.item_when if values.get(param) != value
        }
        for list_name, specs in self.items:
            if list_name in inactive:
                for item in values.get(list_name, ()):
                    known.update(spec.name.replace('{item}', item) for spec in specs)
        groups = tuple(group for group in self.items if group[0] not in inactive)
        active = NodeSchema(self.node, self.params, groups)
        for name, spec in active.item_specs(values):
            if name not in given and spec.default is None:
                raise ConfigError(name, None, f'required: {spec.description}', source)
            values[name] = spec.validate(given.get(name, spec.default), name, source)
            known.add(name)
        unknown = sorted(set(given) - known)
        if unknown:
            raise ConfigError(
                f'{self.node}.{unknown[0]}', given[unknown[0]], 'a known parameter name', source
            )
        return values


def flatten(mapping: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested dicts to dotted names, as rcl reads parameter files."""
    out: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def _has_integer(value: Any) -> bool:
    """``value`` is an integer, or a list holding one (bools excluded)."""
    items = value if isinstance(value, list | tuple) else [value]
    return any(isinstance(v, int) and not isinstance(v, bool) for v in items)


def _vec3(name: str, default, description: str) -> ParamSpec:
    return ParamSpec(name, 'double_array', default, description, length=3)


def _positive(name: str, default: float, description: str, **kw) -> ParamSpec:
    return ParamSpec(name, 'double', default, description, min_value=0.0, exclusive_min=True, **kw)


_ROBOT = (
    ParamSpec(
        'robot.urdf',
        'string',
        'paper_arm',
        "Robot description: a named robot ('paper_arm' shipped; 'panda', 'ur5', 'kinova' from "
        'example-robot-data, with their end-effector frame, SRDF and locked joints preset) or '
        'a URDF file path (relative to the parameter file).',
    ),
    ParamSpec(
        'robot.ee_frame',
        'string',
        None,
        "Frame whose origin is the end effector (unset: the named robot's; 'ee' for a file).",
    ),
    ParamSpec(
        'robot.srdf',
        'string',
        None,
        'SRDF file (self-collision pairs), relative to the parameter file (unset: the named '
        "robot's, else none).",
    ),
    ParamSpec(
        'robot.package_dirs',
        'string_array',
        None,
        'Directories holding the packages of package:// mesh URIs, relative to the parameter '
        'file; searched before ROS_PACKAGE_PATH, AMENT_PREFIX_PATH/share and '
        "example-robot-data's share directory.",
    ),
    ParamSpec(
        'robot.locked_joints.names',
        'string_array',
        None,
        'Joints welded at robot.locked_joints.positions_rad (reduced model), added to the '
        "named robot's preset; a <mimic> joint follows its locked leader.",
    ),
    ParamSpec(
        'robot.locked_joints.positions_rad',
        'double_array',
        None,
        'Positions of the locked joints [rad or m]: one per name, or one for all (default 0).',
    ),
    ParamSpec(
        'robot.joint_limits.lower_rad',
        'double_array',
        None,
        "Lower position limits [rad or m] (one, or one per joint; unset: the URDF's).",
    ),
    ParamSpec(
        'robot.joint_limits.upper_rad',
        'double_array',
        None,
        "Upper position limits [rad or m] (one, or one per joint; unset: the URDF's).",
    ),
    _vec3('robot.gravity_m_s2', [0.0, 0.0, 0.0], 'Gravity in the world frame [m/s^2].'),
    ParamSpec(
        'robot.ellipsoids.fit',
        'string',
        'explicit',
        "Link ellipsoids: 'explicit' (robot.ellipsoids.<name>.*), 'joints' (fitted between "
        "joint origins) or 'collision' (fitted to the URDF collision geometry).",
        choices=('explicit', 'joints', 'collision'),
    ),
    _positive('robot.ellipsoids.fit_radius_m', 0.05, "Link radius for fit 'joints' [m]."),
    ParamSpec(
        'robot.ellipsoids.names',
        'string_array',
        ['link1', 'link2', 'link3', 'link4'],
        "Names of the explicit link ellipsoids (fit 'explicit'; ignored by the other fits).",
        allow_empty=True,
    ),
    ParamSpec(
        'robot.ellipsoids.group',
        'string',
        'link',
        "Fit 'collision': one ellipsoid per 'link', per moving 'joint' (links rigidly attached "
        "to it merged) or per collision 'object'.",
        choices=('link', 'joint', 'object'),
    ),
    _positive(
        'robot.ellipsoids.margin',
        1.0,
        "Fit 'collision': scale factor on the fitted semi-axes (1: the tightest enclosing).",
    ),
)
# The explicit ellipsoid entries are read only with fit 'explicit'.
ROBOT_ITEMS_WHEN = (('robot.ellipsoids.names', 'robot.ellipsoids.fit', 'explicit'),)
ROBOT_ITEMS = (
    'robot.ellipsoids.names',
    (
        ParamSpec('robot.ellipsoids.{item}.frame', 'string', None, 'Link frame it moves with.'),
        _vec3('robot.ellipsoids.{item}.center_m', None, 'Centre in the link frame [m].'),
        _vec3('robot.ellipsoids.{item}.axis', [1.0, 0.0, 0.0], 'Long axis in the link frame.'),
        ParamSpec(
            'robot.ellipsoids.{item}.semi_axes_m',
            'double_array',
            None,
            'Semi-axes [a along, b across] [m].',
            min_value=0.0,
            exclusive_min=True,
            length=2,
        ),
    ),
)
_TIMING = ParamSpec(
    'timing.mode',
    'string',
    'realtime',
    "'realtime' (wall-clock timers) or 'lockstep' (simulated time, plant waits for commands).",
    choices=('realtime', 'lockstep'),
)
_BUSY_WAIT = ParamSpec(
    'timing.busy_wait',
    'bool',
    False,
    'Poll for messages and timers without sleeping: lower, steadier latency where a sleeping '
    'CPU wakes slowly (virtual machines), at the cost of one full core.',
)
_CPU = ParamSpec(
    'timing.cpu',
    'int',
    -1,
    "CPU to pin all of the node's threads to, as taskset would (-1: any CPU). Keeping the "
    'controller and the plant on different CPUs steadies their latency.',
    min_value=-1,
)

TRACKER = NodeSchema(
    'obstacle_tracker',
    (
        ParamSpec(
            'source',
            'string',
            'scripted',
            "'scripted' (uniform motion from parameters) or 'detections' (Kalman-filtered "
            'SPHERE markers on obstacle_detections).',
            choices=('scripted', 'detections'),
        ),
        _positive('publish_rate_hz', 100.0, 'Rate of the obstacles MarkerArray [Hz].'),
        ParamSpec('frame_id', 'string', 'world', 'Frame of the published obstacle states.'),
        ParamSpec('obstacles.names', 'string_array', ['obstacle'], 'Scripted obstacle names.'),
        ParamSpec(
            'noise.position_stddev_m',
            'double',
            0.0,
            'Gaussian noise added to scripted positions [m].',
            min_value=0.0,
        ),
        ParamSpec('noise.seed', 'int', 0, 'Seed of the measurement noise.', min_value=0),
        _positive(
            'kalman.process_accel_stddev_m_s2',
            1.0,
            'Constant-velocity filter: white-acceleration standard deviation [m/s^2].',
        ),
        _positive(
            'kalman.measurement_stddev_m', 0.01, 'Detection position standard deviation [m].'
        ),
        _positive(
            'kalman.initial_velocity_stddev_m_s', 1.0, 'Initial velocity uncertainty [m/s].'
        ),
        _positive('kalman.track_timeout_s', 1.0, 'Drop a track without detections for [s].'),
    ),
    (
        (
            'obstacles.names',
            (
                _vec3('obstacles.{item}.position_m', None, 'Centre at time 0 [m].'),
                _vec3('obstacles.{item}.velocity_m_s', [0.0, 0.0, 0.0], 'Velocity [m/s].'),
                _positive('obstacles.{item}.radius_m', None, 'Radius [m].'),
            ),
        ),
    ),
)

CONTROLLER = NodeSchema(
    'redundancy_controller',
    _ROBOT
    + (
        ParamSpec(
            'law',
            'string',
            'kinematic',
            "'kinematic' (velocity-bounded, commands joint velocity) or 'dynamic' "
            '(torque-bounded, commands joint effort).',
            choices=('kinematic', 'dynamic'),
        ),
        ParamSpec(
            'measure',
            'string',
            'collidability',
            "Obstacle measure in the null space: 'collidability', 'conventional' (inverse "
            "minimum distance) or 'none'.",
            choices=('collidability', 'conventional', 'none'),
        ),
        _positive('control_rate_hz', 1000.0, 'Control rate [Hz].'),
        ParamSpec('alpha_measure', 'double', -0.4, 'alpha_1: gain on grad C (< 0 descends C).'),
        ParamSpec('alpha_manipulability', 'double', 0.1, 'alpha_2: gain on grad H (> 0 ascends).'),
        ParamSpec(
            'alpha_joint_limits',
            'double',
            0.0,
            "Gain on the gradient of Liegeois' joint-range criterion in g [rad/s] (> 0 moves "
            'joints towards mid-range; 0: no term; continuous joints are skipped).',
        ),
        ParamSpec(
            'joint_limits.enabled',
            'bool',
            True,
            'Bound the command by the joint position limits (robot.joint_limits or the URDF): '
            'velocity bounds (kinematic law) or acceleration bounds (dynamic law, which then '
            'also keeps the velocity limit); false: velocity or torque bounds only, as the paper.',
        ),
        ParamSpec(
            'joint_limits.position_margin_rad',
            'double',
            0.05,
            'Distance from each position limit where a joint has stopped [rad or m], >= 0 (at '
            "most a quarter of the joint's range is used).",
            min_value=0.0,
        ),
        _positive(
            'joint_limits.braking_deceleration_rad_s2',
            5.0,
            'Deceleration of the braking profile towards a limit [rad/s^2] > 0; dynamic law: '
            'the torques must be able to produce 2-3 times this.',
        ),
        ParamSpec(
            'saturation',
            'string',
            'scale',
            "When the range-space part alone breaks a bound: 'scale' (scale the task, the "
            "paper's Sat) or 'sns' (saturation in the null space first, Flacco et al. 2015; "
            'dynamic law: on the acceleration bounds of the joint limits).',
            choices=('scale', 'sns'),
        ),
        ParamSpec(
            'collidability.phi_max_rad',
            'double',
            1.2,
            'Spline width beyond the collision cone [rad], in (0, pi/2).',
            min_value=0.0,
            exclusive_min=True,
            max_value=1.5707,
        ),
        _positive('collidability.distance_floor_m', 1e-3, 'Distance smoothing floor [m].'),
        _positive('collidability.still_speed_m_s', 1e-3, 'Fade-out speed of still pairs [m/s].'),
        ParamSpec(
            'collidability.gradient',
            'string',
            'exact',
            "'exact' (matches finite differences) or 'paper' (eq. 35-39).",
            choices=('exact', 'paper'),
        ),
        ParamSpec(
            'collidability.transition',
            'string',
            'paper',
            "'paper' (as published; the gradient jumps at the collision-cone boundary) or "
            "'smooth' (C1 there; needs gradient 'exact').",
            choices=('paper', 'smooth'),
        ),
        ParamSpec(
            'collidability.transition_band_rad',
            'double',
            0.1,
            'Band inside the cone over which the smooth transition blends [rad], in (0, pi/2).',
            min_value=0.0,
            exclusive_min=True,
            max_value=1.5707,
        ),
        _positive('conventional.distance_floor_m', 1e-3, 'Distance smoothing floor [m].'),
        ParamSpec(
            'plane.enabled',
            'bool',
            False,
            'Keep every link ellipsoid on the free side n.x >= offset of a plane (floor, table) '
            'with a null-space term alpha_plane grad P.',
        ),
        _vec3('plane.normal', [0.0, 0.0, 1.0], 'Plane normal n in world, towards the free side.'),
        ParamSpec('plane.offset_m', 'double', 0.0, 'Plane offset d in n.x >= d [m].'),
        _positive('plane.distance_floor_m', 1e-3, 'Plane barrier smoothing floor [m].'),
        _positive(
            'plane.influence_distance_m', 0.1, 'Links farther from the plane are ignored [m].'
        ),
        ParamSpec('alpha_plane', 'double', -0.05, 'Gain on grad P (< 0 pushes links away).'),
        ParamSpec(
            'self_collision.enabled',
            'bool',
            False,
            'Keep pairs of link ellipsoids apart with a null-space term alpha_self_collision '
            "grad S: the SRDF's enabled pairs (self_collision.srdf), else non-adjacent links.",
        ),
        ParamSpec(
            'self_collision.srdf',
            'string',
            '',
            "SRDF whose disable_collisions pairs are skipped ('': the robot's SRDF if it has "
            'one, else every pair of non-adjacent links).',
        ),
        _positive('self_collision.distance_floor_m', 1e-3, 'Self barrier smoothing floor [m].'),
        _positive(
            'self_collision.influence_distance_m',
            0.05,
            'Ellipsoid pairs farther apart are ignored [m].',
        ),
        ParamSpec(
            'alpha_self_collision', 'double', -0.01, 'Gain on grad S (< 0 pushes links apart).'
        ),
        ParamSpec(
            'safety.enabled',
            'bool',
            False,
            "Safety filter after the law: a hard barrier on the signed distance of the URDF's "
            'collision geometry to every sphere (core/laws/safety.py); false: the law as '
            'published.',
        ),
        _positive(
            'safety.influence_distance_m',
            0.3,
            'd_i: robot/sphere pairs farther apart are not constrained [m].',
            max_value=10.0,
        ),
        ParamSpec(
            'safety.margin_m',
            'double',
            0.02,
            'd_s: the distance the filter keeps between the collision geometry and a sphere '
            '[m], below safety.influence_distance_m.',
            min_value=0.0,
        ),
        _positive(
            'safety.gain_per_s',
            5.0,
            'gamma of the barrier ddot >= -gamma (d - d_s) [1/s].',
            max_value=1e4,
        ),
        ParamSpec(
            'safety.task_weight',
            'double',
            100.0,
            'Weight of the task motion against the null-space motion (1) in the change the '
            'filter makes: the null space gives way first.',
            min_value=1.0,
        ),
        ParamSpec(
            'safety.plane',
            'bool',
            True,
            'Also keep the collision geometry on the free side of the keep-out plane '
            '(when plane.enabled).',
        ),
        ParamSpec(
            'safety.self_collision',
            'bool',
            True,
            "Also keep the robot's self-collision pairs apart (collision objects of links "
            "that are not parent and child; the SRDF's enabled pairs when the robot has one).",
        ),
        _positive(
            'safety.self_influence_distance_m',
            0.05,
            'Self pairs farther apart are not constrained [m].',
            max_value=1.0,
        ),
        ParamSpec(
            'safety.self_margin_m',
            'double',
            0.02,
            'd_s of the self rows: the distance the filter keeps between two links [m], below '
            'safety.self_influence_distance_m.',
            min_value=0.0,
        ),
        ParamSpec(
            'safety.joint_limits',
            'bool',
            True,
            'Also keep every joint inside its URDF position limit: qdot_i <= gamma (q_max_i - '
            'm - q_i) and the mirror at q_min_i (joints without a finite limit: none).',
        ),
        ParamSpec(
            'safety.joint_limit_margin_rad',
            'double',
            0.02,
            'm of the joint-limit rows: the distance kept from each position limit [rad].',
            min_value=0.0,
            max_value=1.0,
        ),
        _positive('kinematic.position_gain_per_s', 20.0, 'K_p of the kinematic law [1/s].'),
        ParamSpec(
            'kinematic.velocity_limit_rad_s',
            'double_array',
            None,
            "Joint velocity bounds [rad/s] (one value, or one per joint; unset: the URDF's).",
            min_value=0.0,
            exclusive_min=True,
        ),
        _positive('dynamic.position_gain_per_s2', 400.0, 'K_p of the dynamic law [1/s^2].'),
        _positive('dynamic.velocity_gain_per_s', 40.0, 'K_v of the dynamic law [1/s].'),
        _positive('dynamic.nullspace_gain_per_s', 20.0, 'K_N of the dynamic law [1/s].'),
        ParamSpec(
            'dynamic.torque_limit_nm',
            'double_array',
            None,
            "Joint torque bounds [N m] (one value, or one per joint; unset: the URDF's).",
            min_value=0.0,
            exclusive_min=True,
        ),
        _positive(
            'pseudoinverse.singular_value_threshold',
            0.05,
            'Damping starts below this smallest singular value of J [m/rad].',
        ),
        ParamSpec(
            'pseudoinverse.max_damping',
            'double',
            0.05,
            'Damping at a singularity [m/rad] (0 disables).',
            min_value=0.0,
        ),
        ParamSpec(
            'trajectory.kind',
            'string',
            'constant_velocity',
            "'constant_velocity' or 'bang_bang' (rest to rest).",
            choices=('constant_velocity', 'bang_bang'),
        ),
        _vec3(
            'trajectory.vector',
            [-1.0, 1.0, 0.0],
            'End-effector velocity [m/s] (constant_velocity) or first-half acceleration '
            '[m/s^2] (bang_bang), world frame.',
        ),
        _positive('trajectory.duration_s', 2.0, 'Duration of the motion [s].'),
        ParamSpec('trajectory.start_time_s', 'double', 0.0, 'Start time of the motion [s].'),
        ParamSpec(
            'trajectory.start_at_current',
            'bool',
            True,
            'Start at the end-effector position of the first joint state (else start_m).',
        ),
        _vec3('trajectory.start_m', [0.0, 0.0, 0.0], 'Start point in world [m].'),
        ParamSpec(
            'safe_damping_nm_s_per_rad',
            'double',
            20.0,
            'Damping of the safe torque command [N m s/rad].',
            min_value=0.0,
        ),
        _positive('joint_state_timeout_s', 0.1, 'Joint states older than this are stale [s].'),
        _positive('obstacle_timeout_s', 0.5, 'Obstacle states older than this are stale [s].'),
        _positive('diagnostics_rate_hz', 1.0, 'Rate of diagnostics [Hz].'),
        # -- live commands (MoveIt Servo's names and types) and ros2_control outputs (issue 10)
        ParamSpec(
            'task.orientation',
            'bool',
            False,
            "false: the paper's 3-D position task; true: the full pose (orientation error "
            'through the log map; arms with 6 or more joints, 7 for a null space).',
        ),
        ParamSpec(
            'command_in.type',
            'string',
            'scripted',
            "'scripted' (the trajectory.* line), 'twist' (~/delta_twist_cmds) or 'pose' "
            '(~/pose_target_cmds); switched at run time by ~/switch_command_type (1 twist, '
            '2 pose).',
            choices=('scripted', 'twist', 'pose'),
        ),
        _positive(
            'command_in.max_speed_m_s', 0.25, 'Live commands: end-effector speed bound [m/s].'
        ),
        _positive(
            'command_in.max_angular_speed_rad_s',
            1.0,
            'Live commands: angular speed bound [rad/s].',
        ),
        _positive(
            'command_in.max_acceleration_m_s2',
            1.0,
            'Live commands: end-effector acceleration bound of the desired motion [m/s^2].',
        ),
        _positive(
            'command_in.timeout_s',
            0.1,
            'A twist older than this (by header.stamp) is stale: the desired velocity decelerates '
            "to zero [s] (Servo's incoming_command_timeout).",
        ),
        _positive(
            'command_in.goal_tolerance_m', 1e-3, 'Pose input: goal reached within this [m].'
        ),
        ParamSpec(
            'command_in.smoothing_time_s',
            'double',
            0.02,
            'Dynamic law: time constant of each of the two stages of the critically damped '
            'filter that gives the live desired motion a continuous acceleration (same line, '
            'speed and acceleration bounds) [s]; 0: off. The kinematic law never filters.',
            min_value=0.0,
        ),
        ParamSpec(
            'command_out.type',
            'string',
            'joint_state',
            "'joint_state' (sensor_msgs/JointState by name), 'float64_multi_array' (ros2_control "
            "forward controllers' ~/commands) or 'joint_trajectory' (one point, "
            'joint_trajectory_controller).',
            choices=('joint_state', 'float64_multi_array', 'joint_trajectory'),
        ),
        ParamSpec('command_out.topic', 'string', 'joint_command', 'Topic of the joint command.'),
        ParamSpec(
            'command_out.joints',
            'string_array',
            None,
            "Joint order of the command (the ros2_control controller's joints; unset: the "
            "model's order).",
        ),
        ParamSpec(
            'command_out.effort_includes_gravity',
            'bool',
            True,
            'Effort commands include gravity compensation (false: g(q) is subtracted, for '
            'drivers that compensate gravity themselves, e.g. Franka).',
        ),
        _TIMING,
        ParamSpec(
            'timing.trigger',
            'string',
            'timer',
            "Realtime mode: 'timer' (fixed-rate wall-clock timer, latest state wins) or "
            "'joint_states' (answer each state on arrival; the timer then only watches for "
            'stale states).',
            choices=('timer', 'joint_states'),
        ),
        _BUSY_WAIT,
        _CPU,
    ),
    (ROBOT_ITEMS,),
    ROBOT_ITEMS_WHEN,
)

PLANT = NodeSchema(
    'simulated_plant',
    _ROBOT
    + (
        ParamSpec(
            'mode',
            'string',
            'velocity',
            "'velocity' (joint_command.velocity) or 'torque' (joint_command.effort).",
            choices=('velocity', 'torque'),
        ),
        _positive('rate_hz', 1000.0, 'Integration rate [Hz].'),
        _positive(
            'joint_state_rate_hz',
            1000.0,
            'Rate of joint_states [Hz]; in lockstep the plant waits for a command after each.',
        ),
        ParamSpec(
            'initial_position_rad',
            'double_array',
            [0.0],
            'Initial joint positions [rad or m], one per joint in model order (an angle for a '
            'continuous joint), or one value for all.',
        ),
        ParamSpec(
            'initial_velocity_rad_s',
            'double_array',
            [0.0],
            'Initial joint velocities [rad/s] (one value, or one per joint).',
        ),
        ParamSpec(
            'joint_damping_nm_s_per_rad',
            'double',
            0.0,
            'Viscous joint damping [N m s/rad].',
            min_value=0.0,
        ),
        ParamSpec(
            'torque_limit_nm',
            'double_array',
            None,
            "Actuator torque bounds [N m] (one value, or one per joint; unset: the URDF's).",
            min_value=0.0,
            exclusive_min=True,
        ),
        ParamSpec(
            'velocity_limit_rad_s',
            'double_array',
            None,
            "Joint velocity bounds [rad/s] (one value, or one per joint; unset: the URDF's).",
            min_value=0.0,
            exclusive_min=True,
        ),
        _positive('command_timeout_s', 0.05, 'Commands older than this are replaced [s].'),
        ParamSpec(
            'safe_damping_nm_s_per_rad',
            'double',
            20.0,
            'Damping of the watchdog torque [N m s/rad].',
            min_value=0.0,
        ),
        _positive('markers_rate_hz', 30.0, 'Rate of robot_markers [Hz].'),
        _positive('lockstep_timeout_s', 2.0, 'Lockstep: longest wait for a command [s].'),
        ParamSpec(
            'command_in.type',
            'string',
            'joint_state',
            "Command message type: 'joint_state', 'float64_multi_array' or 'joint_trajectory' "
            "(as the controller's command_out.type).",
            choices=('joint_state', 'float64_multi_array', 'joint_trajectory'),
        ),
        ParamSpec('command_in.topic', 'string', 'joint_command', 'Topic of the joint command.'),
        ParamSpec(
            'command_in.joints',
            'string_array',
            None,
            "Joint order of a float64_multi_array command (unset: the model's order).",
        ),
        ParamSpec(
            'duration_s',
            'double',
            0.0,
            'Run length [s]: simulated time in lockstep, wall time from the first state in '
            'realtime; 0 runs until stopped.',
            min_value=0.0,
        ),
        _TIMING,
        _BUSY_WAIT,
        _CPU,
    ),
    (ROBOT_ITEMS,),
    ROBOT_ITEMS_WHEN,
)

SCHEMAS = {schema.node: schema for schema in (TRACKER, CONTROLLER, PLANT)}

#: ``target_sequencer`` (issue 10): goals for ``pose_target_cmds``; its own parameter file (not
#: one of the three nodes' :data:`SCHEMAS`). The robot parameters give the end effector.
SEQUENCER = NodeSchema(
    'target_sequencer',
    _ROBOT
    + (
        ParamSpec('targets.names', 'string_array', None, 'Goal names, in order.'),
        _positive('tolerance_m', 0.01, 'A goal is reached within this distance [m].'),
        ParamSpec(
            'topic',
            'string',
            'redundancy_controller/pose_target_cmds',
            "Topic of the goals (the controller's ~/pose_target_cmds).",
        ),
        ParamSpec('frame_id', 'string', 'world', 'header.frame_id of the goals.'),
        _positive('republish_rate_hz', 1.0, 'The current goal is re-sent at this rate [Hz].'),
        ParamSpec('exit_when_done', 'bool', False, 'Exit 0 once the last goal is reached.'),
    ),
    (
        ROBOT_ITEMS,
        (
            'targets.names',
            (
                ParamSpec(
                    'targets.{item}.position_m',
                    'double_array',
                    None,
                    'Goal position in world [m].',
                    length=3,
                ),
                ParamSpec(
                    'targets.{item}.time_s',
                    'double',
                    -1.0,
                    'Sent at this time since the first joint state [s]; < 0: on arrival at '
                    'the previous goal.',
                ),
                ParamSpec(
                    'targets.{item}.orientation_xyzw',
                    'double_array',
                    [0.0, 0.0, 0.0, 0.0],
                    'Goal orientation in world, unit quaternion [x, y, z, w] (normalised); '
                    "all zeros (default): the end effector's orientation at the first joint "
                    'state.',
                    length=4,
                ),
            ),
        ),
    ),
    ROBOT_ITEMS_WHEN,
)
