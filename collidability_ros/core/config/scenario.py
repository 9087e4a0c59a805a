"""Typed, validated configuration built once from parameter values.

The nodes read their parameters through the ROS API, the simulator reads a ROS 2 parameter file;
both end here: :func:`tracker_settings`, :func:`controller_settings` and :func:`plant_settings`
turn a resolved parameter dict (see :mod:`.params`) into frozen dataclasses, and
:func:`load_scenario` does it for a whole file.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..commands.command_io import CommandIO, command_io
from ..commands.live_command import LiveLimits
from ..control.controller import ControllerConfig, TrajectorySpec
from ..exceptions import ConfigError, ModelError
from ..laws.dynamic_law import DynamicLawConfig
from ..laws.kinematic_law import KinematicLawConfig
from ..laws.safety import SafetyConfig
from ..measures.collidability import CollidabilityParams
from ..measures.conventional import ConventionalParams
from ..measures.plane import PlaneParams
from ..measures.self_collision import SelfCollisionParams, self_collision_pairs
from ..model.description import NAMED_ROBOTS, RobotDescription, named_robot
from ..model.limits import JointLimitConfig
from ..model.obstacles import SphereObstacles
from ..model.robot import (
    EllipsoidSource,
    LimitOverride,
    LinkEllipsoid,
    RobotModel,
    fit_ellipsoid_between_joints,
)
from ..plant.plant import PlantConfig
from .params import CONTROLLER, PLANT, SCHEMAS, TRACKER, NodeSchema, flatten

__all__ = [
    'TrackerSettings',
    'ControllerSettings',
    'PlantSettings',
    'Scenario',
    'robot_from_params',
    'robot_description',
    'tracker_settings',
    'controller_settings',
    'plant_settings',
    'load_scenario',
    'parse_overrides',
    'per_joint',
    'FILE_PARAMETERS',
    'anchor_file_parameters',
]


@dataclass(frozen=True)
class TrackerSettings:
    """Obstacle tracker settings.

    Attributes:
        source: ``'scripted'`` or ``'detections'``.
        publish_rate_hz: Rate of the obstacle states [Hz].
        frame_id: Frame of the published states.
        scripted: The scripted spheres at time 0 (stamp 0).
        noise_stddev_m: Gaussian position noise on scripted states [m].
        noise_seed: Seed of that noise.
        process_accel_stddev_m_s2: Kalman white-acceleration standard deviation [m/s^2].
        measurement_stddev_m: Kalman measurement standard deviation [m].
        initial_velocity_stddev_m_s: Kalman initial velocity standard deviation [m/s].
        track_timeout_s: Tracks without detections are dropped after this [s].
    """

    source: str
    publish_rate_hz: float
    frame_id: str
    scripted: SphereObstacles
    noise_stddev_m: float
    noise_seed: int
    process_accel_stddev_m_s2: float
    measurement_stddev_m: float
    initial_velocity_stddev_m_s: float
    track_timeout_s: float


@dataclass(frozen=True)
class ControllerSettings:
    """Redundancy controller node settings.

    Attributes:
        robot: The controller's robot model.
        controller: Law, measure and gains.
        joint_state_timeout_s: Staleness bound of joint states [s].
        obstacle_timeout_s: Staleness bound of obstacle states [s].
        diagnostics_rate_hz: Diagnostics rate [Hz].
        timing_mode: ``'realtime'`` or ``'lockstep'``.
        trigger: Realtime mode: ``'timer'`` or ``'joint_states'`` (answer on arrival).
        busy_wait: Spin without sleeping (one full core; lower latency on virtual machines).
        cpu: CPU the node's threads are pinned to (-1: any).
        command_in: ``'scripted'``, ``'twist'`` or ``'pose'`` (live commands, issue 10).
        live: Bounds of live commands.
        live_smoothing_time_s: Dynamic law: time constant of the live motion's filter [s]
            (0 for the kinematic law; see :class:`.live_command.LiveTrajectory`).
        command_out: The joint command's message type, topic and joint order.
    """

    robot: RobotModel
    controller: ControllerConfig
    joint_state_timeout_s: float
    obstacle_timeout_s: float
    diagnostics_rate_hz: float
    timing_mode: str
    trigger: str = 'timer'
    busy_wait: bool = False
    cpu: int = -1
    command_in: str = 'scripted'
    live: LiveLimits = LiveLimits()
    live_smoothing_time_s: float = 0.0
    command_out: CommandIO = CommandIO()


@dataclass(frozen=True)
class PlantSettings:
    """Simulated plant node settings.

    Attributes:
        robot: The plant's robot model (its gravity is the plant's gravity).
        plant: Integration parameters and actuator bounds.
        q0: Initial configuration [rad].
        v0: Initial velocity [rad/s].
        joint_state_rate_hz: Rate of joint states [Hz].
        command_timeout_s: Watchdog timeout [s].
        safe_damping_nm_s_per_rad: Watchdog damping [N m s/rad].
        markers_rate_hz: Rate of the link-ellipsoid markers [Hz].
        lockstep_timeout_s: Lockstep wait for a command [s].
        duration_s: Run length [s] (0: unbounded).
        timing_mode: ``'realtime'`` or ``'lockstep'``.
        busy_wait: Spin without sleeping (one full core; lower latency on virtual machines).
        cpu: CPU the node's threads are pinned to (-1: any).
        command_in: The joint command's message type, topic and joint order.
    """

    robot: RobotModel
    plant: PlantConfig
    q0: np.ndarray
    v0: np.ndarray
    joint_state_rate_hz: float
    command_timeout_s: float
    safe_damping_nm_s_per_rad: float
    markers_rate_hz: float
    lockstep_timeout_s: float
    duration_s: float
    timing_mode: str
    busy_wait: bool = False
    cpu: int = -1
    command_in: CommandIO = CommandIO()

    @property
    def steps_per_joint_state(self) -> int:
        """Plant steps between joint states."""
        return int(round(1.0 / (self.plant.time_step_s * self.joint_state_rate_hz)))


def per_joint(name: str, values: tuple[float, ...], nv: int) -> tuple[float, ...]:
    """One value broadcast to every joint, or exactly one per joint; else ConfigError."""
    if len(values) == 1:
        return tuple(values) * nv
    if len(values) != nv:
        raise ConfigError(name, list(values), f'one value or {nv} values (one per joint)')
    return tuple(values)


# The parameters each node gives as overrides of the URDF's velocity and effort limits.
_LIMIT_PARAMS = {
    CONTROLLER.node: {
        'velocity_rad_s': 'kinematic.velocity_limit_rad_s',
        'effort_nm': 'dynamic.torque_limit_nm',
    },
    PLANT.node: {'velocity_rad_s': 'velocity_limit_rad_s', 'effort_nm': 'torque_limit_nm'},
}


def _path(value: str, base_dir: Path | None) -> Path:
    """A file parameter as a path: ``~`` expanded, relative to ``base_dir`` (else the cwd)."""
    path = Path(value).expanduser()
    return path if path.is_absolute() or base_dir is None else base_dir / path


def _frames_hint(model, limit: int = 8) -> str:
    """Some frames of a model (its last body and operational frames), for error messages."""
    import pinocchio as pin

    kinds = (pin.FrameType.BODY, pin.FrameType.OP_FRAME)
    names = [f.name for f in model.frames if f.type in kinds and not f.name.endswith('_ellipsoid')]
    return ', '.join(names[-limit:])


def _locked_joints(p: dict[str, Any], node: str, preset: dict[str, float]) -> dict[str, float]:
    """The preset's locked joints, then the ``robot.locked_joints.*`` ones (which win)."""
    locked = dict(preset)
    names, values = p['robot.locked_joints.names'], p['robot.locked_joints.positions_rad']
    if names is None:
        if values is not None:
            raise ConfigError(
                f'{node}.robot.locked_joints.positions_rad',
                list(values),
                'unset unless robot.locked_joints.names is set',
            )
        return locked
    values = (0.0,) if values is None else values
    values = per_joint(f'{node}.robot.locked_joints.positions_rad', values, len(names))
    locked.update(zip(names, values, strict=True))
    return locked


def _collision_fit(p: dict[str, Any]) -> EllipsoidSource:
    """Fit 'collision': tight ellipsoids around each link's collision geometry."""
    from ..model.ellipsoid_fit import fit_link_ellipsoids

    margin, group = p['robot.ellipsoids.margin'], p['robot.ellipsoids.group']

    def fit(model, geometry):
        return fit_link_ellipsoids(model, geometry, margin, group)[0]

    return fit


def _joints_fit(radius_m: float) -> EllipsoidSource:
    """Fit 'joints': ellipsoids between joint origins (the meshes are not used)."""

    def fit(model, geometry):
        del geometry
        return fit_ellipsoid_between_joints(model, radius_m)

    return fit


def robot_description(p: dict[str, Any], node: str, base_dir: Path | None = None):
    """``(description, named robot or None)`` of the ``robot.*`` parameters of a node.

    File parameters (``robot.urdf``, ``robot.srdf``, ``robot.package_dirs``) are relative to
    ``base_dir`` (the parameter file's directory), else to the current directory.
    """
    urdf = p['robot.urdf']
    named = named_robot(urdf)
    allowed = ', '.join(repr(n) for n in NAMED_ROBOTS) + ' or an existing URDF file'
    try:
        path = named.urdf_path() if named is not None else _path(urdf, base_dir)
        srdf = named.srdf_path() if named is not None else None
    except ModelError as err:
        raise ConfigError(f'{node}.robot.urdf', urdf, str(err)) from err
    if not path.is_file():
        where = f' (relative to {base_dir})' if base_dir is not None and named is None else ''
        raise ConfigError(f'{node}.robot.urdf', urdf, allowed + where)
    if p['robot.srdf'] is not None:
        srdf = _path(p['robot.srdf'], base_dir)
        if not srdf.is_file():
            raise ConfigError(f'{node}.robot.srdf', p['robot.srdf'], 'an existing SRDF file')
    dirs = [_path(d, base_dir) for d in p['robot.package_dirs'] or ()]
    try:
        description = RobotDescription.load(path, srdf, dirs, name=urdf if named else None)
    except ModelError as err:
        if 'mesh' not in str(err):
            raise ConfigError(f'{node}.robot.urdf', urdf, str(err)) from err
        given = list(p['robot.package_dirs'] or [])
        raise ConfigError(f'{node}.robot.package_dirs', given, str(err)) from err
    return description, named


def robot_from_params(p: dict[str, Any], node: str, base_dir: Path | None = None) -> RobotModel:
    """The robot model described by the ``robot.*`` parameters of a node.

    Args:
        p: Resolved parameters of the node.
        node: Node name (prefix of the parameter names in errors).
        base_dir: Directory file parameters are relative to (the parameter file's).
    """
    description, named = robot_description(p, node, base_dir)
    fit = p['robot.ellipsoids.fit']
    ellipsoids: tuple[LinkEllipsoid, ...] | EllipsoidSource
    if fit == 'collision':
        ellipsoids = _collision_fit(p)
    elif fit == 'joints':
        ellipsoids = _joints_fit(p['robot.ellipsoids.fit_radius_m'])
    else:
        ellipsoids = tuple(
            LinkEllipsoid(
                name=name,
                frame=p[f'robot.ellipsoids.{name}.frame'],
                p_LC=p[f'robot.ellipsoids.{name}.center_m'],
                axis_L=p[f'robot.ellipsoids.{name}.axis'],
                a=p[f'robot.ellipsoids.{name}.semi_axes_m'][0],
                b=p[f'robot.ellipsoids.{name}.semi_axes_m'][1],
            )
            for name in p['robot.ellipsoids.names']
        )
    ee_frame = p['robot.ee_frame'] or (named.ee_frame if named is not None else 'ee')
    locked = _locked_joints(p, node, dict(named.locked_joints) if named is not None else {})
    overrides = {
        key: LimitOverride(f'{node}.{name}', p[name])
        for key, name in (
            ('lower_rad', 'robot.joint_limits.lower_rad'),
            ('upper_rad', 'robot.joint_limits.upper_rad'),
            *_LIMIT_PARAMS.get(node, {}).items(),
        )
        if name in p
    }
    try:
        return RobotModel.from_description(
            description, ee_frame, ellipsoids, p['robot.gravity_m_s2'], locked, overrides
        )
    except ModelError as err:
        if err.name == ee_frame and 'end-effector' in str(err):
            model = description.build_model()
            hint = f'a frame of the model, e.g. {_frames_hint(model)}'
            raise ConfigError(f'{node}.robot.ee_frame', ee_frame, hint) from err
        if 'locked' in str(err):
            raise ConfigError(
                f'{node}.robot.locked_joints.names',
                list(p['robot.locked_joints.names'] or locked),
                str(err),
            ) from err
        raise ConfigError(f'{node}.robot', p['robot.urdf'], str(err)) from err


def tracker_settings(p: dict[str, Any]) -> TrackerSettings:
    """Tracker settings from resolved :data:`~.params.TRACKER` values."""
    names = p['obstacles.names']
    scripted = SphereObstacles(
        [p[f'obstacles.{n}.position_m'] for n in names],
        [p[f'obstacles.{n}.velocity_m_s'] for n in names],
        [p[f'obstacles.{n}.radius_m'] for n in names],
        0.0,
        tuple(names),
    )
    return TrackerSettings(
        source=p['source'],
        publish_rate_hz=p['publish_rate_hz'],
        frame_id=p['frame_id'],
        scripted=scripted,
        noise_stddev_m=p['noise.position_stddev_m'],
        noise_seed=p['noise.seed'],
        process_accel_stddev_m_s2=p['kalman.process_accel_stddev_m_s2'],
        measurement_stddev_m=p['kalman.measurement_stddev_m'],
        initial_velocity_stddev_m_s=p['kalman.initial_velocity_stddev_m_s'],
        track_timeout_s=p['kalman.track_timeout_s'],
    )


def _plane_and_self_collision(
    p: dict[str, Any], robot: RobotModel, base_dir: Path | None
) -> dict[str, Any]:
    """The keep-out plane and self-collision terms of the controller (absent when off)."""
    out: dict[str, Any] = {}
    if p['plane.enabled']:
        out['plane'] = PlaneParams(
            p['plane.normal'],
            p['plane.offset_m'],
            p['plane.distance_floor_m'],
            p['plane.influence_distance_m'],
        )
        out['alpha_plane'] = p['alpha_plane']
    if p['self_collision.enabled']:
        srdf = p['self_collision.srdf']
        path = _path(srdf, base_dir) if srdf else None
        description = getattr(robot, 'description', None)
        if path is None and description is not None:
            path = getattr(description, 'srdf_path', None)
        if path is not None and not path.is_file():
            name = f'{CONTROLLER.node}.self_collision.srdf'
            raise ConfigError(name, str(srdf), "'' or an existing SRDF file")
        pairs = self_collision_pairs(robot.model, robot.ellipsoids, path)
        out['self_collision'] = SelfCollisionParams(
            pairs, p['self_collision.distance_floor_m'], p['self_collision.influence_distance_m']
        )
        out['alpha_self_collision'] = p['alpha_self_collision']
    if p['safety.enabled']:
        out['safety'] = SafetyConfig(
            influence_distance_m=p['safety.influence_distance_m'],
            margin_m=p['safety.margin_m'],
            gain_per_s=p['safety.gain_per_s'],
            task_weight=p['safety.task_weight'],
            plane=p['safety.plane'],
            self_collision=p['safety.self_collision'],
            self_influence_distance_m=p['safety.self_influence_distance_m'],
            self_margin_m=p['safety.self_margin_m'],
            joint_limits=p['safety.joint_limits'],
            joint_limit_margin_rad=p['safety.joint_limit_margin_rad'],
        )
    return out


def _orientation(p: dict[str, Any], node: str, robot: RobotModel) -> bool:
    """``task.orientation``: a pose task needs at least 6 joints."""
    on = bool(p.get('task.orientation', False))
    if on and robot.nv < 6:
        raise ConfigError(f'{node}.task.orientation', True, f'false for {robot.nv} joints (< 6)')
    return on


def controller_settings(p: dict[str, Any], base_dir: Path | None = None) -> ControllerSettings:
    """Controller settings from resolved :data:`~.params.CONTROLLER` values.

    ``base_dir``: directory the file parameters are relative to (see :func:`robot_from_params`).
    """
    node = CONTROLLER.node
    robot = robot_from_params(p, node, base_dir)
    pinv = {
        'singular_value_threshold': p['pseudoinverse.singular_value_threshold'],
        'max_damping': p['pseudoinverse.max_damping'],
    }
    kinematic = dynamic = None
    if p['law'] == 'kinematic':
        limits = tuple(robot.limits.velocity_rad_s.tolist())
        kinematic = KinematicLawConfig(
            p['kinematic.position_gain_per_s'], limits, **pinv, saturation=p['saturation']
        )
    else:
        limits = tuple(robot.limits.effort_nm.tolist())
        dynamic = DynamicLawConfig(
            p['dynamic.position_gain_per_s2'],
            p['dynamic.velocity_gain_per_s'],
            p['dynamic.nullspace_gain_per_s'],
            limits,
            **pinv,
            saturation=p['saturation'],
        )
    trajectory = TrajectorySpec(
        kind=p['trajectory.kind'],
        vector=p['trajectory.vector'],
        duration_s=p['trajectory.duration_s'],
        start_time_s=p['trajectory.start_time_s'],
        start_p_WE=None if p['trajectory.start_at_current'] else p['trajectory.start_m'],
    )
    config = ControllerConfig(
        law=p['law'],
        measure=p['measure'],
        alpha_measure=p['alpha_measure'],
        alpha_manipulability=p['alpha_manipulability'],
        control_period_s=1.0 / p['control_rate_hz'],
        trajectory=trajectory,
        kinematic=kinematic,
        dynamic=dynamic,
        collidability=CollidabilityParams(
            phi_max_rad=p['collidability.phi_max_rad'],
            distance_floor_m=p['collidability.distance_floor_m'],
            still_speed_m_s=p['collidability.still_speed_m_s'],
            gradient=p['collidability.gradient'],
            transition=p['collidability.transition'],
            transition_band_rad=p['collidability.transition_band_rad'],
        ),
        conventional=ConventionalParams(p['conventional.distance_floor_m']),
        safe_damping_nm_s_per_rad=p['safe_damping_nm_s_per_rad'],
        joint_limits=JointLimitConfig(
            enabled=p['joint_limits.enabled'],
            position_margin_rad=p['joint_limits.position_margin_rad'],
            braking_deceleration_rad_s2=p['joint_limits.braking_deceleration_rad_s2'],
        ),
        alpha_joint_limits=p['alpha_joint_limits'],
        orientation=_orientation(p, node, robot),
        **_plane_and_self_collision(p, robot, base_dir),
    )
    return ControllerSettings(
        robot=robot,
        controller=config,
        joint_state_timeout_s=p['joint_state_timeout_s'],
        obstacle_timeout_s=p['obstacle_timeout_s'],
        diagnostics_rate_hz=p['diagnostics_rate_hz'],
        timing_mode=p['timing.mode'],
        trigger=p['timing.trigger'],
        busy_wait=p['timing.busy_wait'],
        cpu=p['timing.cpu'],
        command_in=p.get('command_in.type', 'scripted'),
        live=LiveLimits(
            max_speed_m_s=p.get('command_in.max_speed_m_s', 0.25),
            max_angular_speed_rad_s=p.get('command_in.max_angular_speed_rad_s', 1.0),
            max_acceleration_m_s2=p.get('command_in.max_acceleration_m_s2', 1.0),
            timeout_s=p.get('command_in.timeout_s', 0.1),
            goal_tolerance_m=p.get('command_in.goal_tolerance_m', 1e-3),
        ),
        live_smoothing_time_s=(
            p.get('command_in.smoothing_time_s', 0.0) if p['law'] == 'dynamic' else 0.0
        ),
        command_out=command_io(
            f'{node}.command_out',
            p.get('command_out.type', 'joint_state'),
            p.get('command_out.topic', 'joint_command'),
            p.get('command_out.joints'),
            robot.joint_names,
            p.get('command_out.effort_includes_gravity', True),
        ),
    )


def _initial_positions(p: dict[str, Any], node: str, robot: RobotModel) -> np.ndarray:
    """``initial_position_rad`` (one angle per joint, or one for all) as Pinocchio's q."""
    given = p['initial_position_rad']
    names = list(robot.joint_names)
    if len(given) not in (1, robot.nv):
        hint = ''
        if robot.locked_joints and len(given) == robot.nv + len(robot.locked_joints):
            hint = f'; the locked joints {list(robot.locked_joints)} take robot.locked_joints'
        elif robot.nq != robot.nv and len(given) == robot.nq:
            hint = '; a continuous joint takes one angle, not (cos, sin)'
        raise ConfigError(
            f'{node}.initial_position_rad',
            list(given),
            f'one value or {robot.nv} values [rad or m], one per joint {names}{hint}',
        )
    x = np.array(per_joint(f'{node}.initial_position_rad', given, robot.nv))
    return robot.configuration(x)


def plant_settings(p: dict[str, Any], base_dir: Path | None = None) -> PlantSettings:
    """Plant settings from resolved :data:`~.params.PLANT` values.

    ``base_dir``: directory the file parameters are relative to (see :func:`robot_from_params`).
    """
    node = PLANT.node
    robot = robot_from_params(p, node, base_dir)
    nv = robot.nv
    q0 = _initial_positions(p, node, robot)
    v0 = np.array(per_joint(f'{node}.initial_velocity_rad_s', p['initial_velocity_rad_s'], nv))
    plant = PlantConfig(
        time_step_s=1.0 / p['rate_hz'],
        mode=p['mode'],
        gravity_m_s2=p['robot.gravity_m_s2'],
        joint_damping_nm_s_per_rad=p['joint_damping_nm_s_per_rad'],
        torque_limit_nm=tuple(robot.limits.effort_nm.tolist()),
        velocity_limit_rad_s=tuple(robot.limits.velocity_rad_s.tolist()),
    )
    ratio = p['rate_hz'] / p['joint_state_rate_hz']
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ConfigError(
            f'{node}.joint_state_rate_hz',
            p['joint_state_rate_hz'],
            f'rate_hz ({p["rate_hz"]}) divided by a whole number',
        )
    return PlantSettings(
        robot=robot,
        plant=plant,
        q0=q0,
        v0=v0,
        joint_state_rate_hz=p['joint_state_rate_hz'],
        command_timeout_s=p['command_timeout_s'],
        safe_damping_nm_s_per_rad=p['safe_damping_nm_s_per_rad'],
        markers_rate_hz=p['markers_rate_hz'],
        lockstep_timeout_s=p['lockstep_timeout_s'],
        duration_s=p['duration_s'],
        timing_mode=p['timing.mode'],
        busy_wait=p['timing.busy_wait'],
        cpu=p['timing.cpu'],
        command_in=command_io(
            f'{node}.command_in',
            p.get('command_in.type', 'joint_state'),
            p.get('command_in.topic', 'joint_command'),
            p.get('command_in.joints'),
            robot.joint_names,
        ),
    )


@dataclass(frozen=True)
class Scenario:
    """A whole parameter file: the three nodes' settings and the raw values.

    Attributes:
        name: File stem.
        path: The file.
        tracker: Obstacle tracker settings.
        controller: Redundancy controller settings.
        plant: Simulated plant settings.
        values: Resolved parameter values per node name.
    """

    name: str
    path: Path
    tracker: TrackerSettings
    controller: ControllerSettings
    plant: PlantSettings
    values: dict[str, dict[str, Any]]


def _section(document: dict, schema: NodeSchema, source: str) -> dict[str, Any]:
    for key in (schema.node, '/' + schema.node):
        if key in document:
            body = document[key]
            if not isinstance(body, dict) or 'ros__parameters' not in body:
                raise ConfigError(schema.node, body, 'a mapping with ros__parameters', source)
            return flatten(body['ros__parameters'] or {})
    raise ConfigError(schema.node, None, f'a section {schema.node}: ros__parameters:', source)


def parse_overrides(items: list[str]) -> dict[str, dict]:
    """``node.name:=value`` strings to ``{node: {name: value}}``.

    The ``-p`` syntax of collidability_sim and of the recorder's ``overrides``; each value is
    parsed as YAML, as ``ros2 -p`` does.
    """
    overrides: dict[str, dict] = {}
    for item in items:
        key, sep, text = item.partition(':=')
        node, dot, name = key.partition('.')
        if not sep or not dot or node not in SCHEMAS:
            raise ConfigError(
                '-p', item, f'NODE.NAME:=VALUE with NODE one of {", ".join(SCHEMAS)}'
            )
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise ConfigError(key, text, f'a YAML value ({err})') from err
        overrides.setdefault(node, {})[name] = value
    return overrides


COMMAND_LINE = 'the command line (-p)'
"""The source named in errors of ``-p`` override values."""


#: Parameters naming files: a relative path is relative to where it was given (the parameter
#: file's directory; the current directory on the command line).
FILE_PARAMETERS = ('robot.urdf', 'robot.srdf', 'self_collision.srdf', 'robot.package_dirs')


def _anchored(name: str, value: str, base_dir: Path) -> str:
    if (name == 'robot.urdf' and named_robot(value) is not None) or '://' in value:
        return value
    path = Path(value).expanduser()
    return str(path if path.is_absolute() else base_dir / path)


def anchor_file_parameters(
    values: dict[str, Any], base_dir: Path, names: tuple[str, ...] = FILE_PARAMETERS
) -> dict[str, Any]:
    """``values`` with the relative paths of its file parameters ``names`` joined to ``base_dir``.

    Named robots (``robot.urdf: panda``), URIs and absolute paths are kept; a string array
    (``robot.package_dirs``) is anchored element by element.
    """
    out = dict(values)
    for name in names:
        value = out.get(name)
        if isinstance(value, str) and value:
            out[name] = _anchored(name, value, base_dir)
        elif isinstance(value, list | tuple) and all(isinstance(v, str) for v in value):
            out[name] = [_anchored(name, v, base_dir) for v in value]
    return out


@contextmanager
def _blame_overrides(node: str, overrides: dict[str, dict[str, Any]]):
    """Re-raise a ConfigError about an overridden parameter as coming from the command line."""
    try:
        yield
    except ConfigError as err:
        name = err.name.removeprefix(node + '.')
        if name not in overrides.get(node, {}):
            raise
        raise ConfigError(f'{node}.{name}', err.value, err.allowed, COMMAND_LINE) from err


def load_scenario(path: str | Path, overrides: dict[str, dict[str, Any]] | None = None):
    """Read and validate a ROS 2 parameter file with the three node sections.

    Args:
        path: The file.
        overrides: Extra values per node name (e.g. from the command line), applied last.
    """
    path = Path(path)
    source = str(path)
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError('params file', source, f'a readable YAML file ({err})') from err
    if not isinstance(document, dict):
        raise ConfigError('params file', source, 'a mapping of node sections')
    unknown = sorted(set(k.lstrip('/') for k in document) - set(SCHEMAS))
    if unknown:
        raise ConfigError(unknown[0], '...', 'one of ' + ', '.join(SCHEMAS), source)
    sections = {schema.node: _section(document, schema, source) for schema in SCHEMAS.values()}
    cwd = Path.cwd()  # a relative path on the command line is relative to where it runs
    overrides = {node: anchor_file_parameters(g, cwd) for node, g in (overrides or {}).items()}
    base_dir = path.resolve().parent
    values = {}
    for schema in (TRACKER, CONTROLLER, PLANT):
        given = sections[schema.node]
        given.update(overrides.get(schema.node, {}))
        with _blame_overrides(schema.node, overrides):
            values[schema.node] = schema.resolve(given, source)
    with _blame_overrides(CONTROLLER.node, overrides):
        controller = controller_settings(values[CONTROLLER.node], base_dir)
    with _blame_overrides(PLANT.node, overrides):
        plant = plant_settings(values[PLANT.node], base_dir)
    expected_mode = 'velocity' if controller.controller.law == 'kinematic' else 'torque'
    if plant.plant.mode != expected_mode:
        raise ConfigError(
            f'{PLANT.node}.mode',
            plant.plant.mode,
            f'{expected_mode!r} for the {controller.controller.law} law',
            source,
        )
    return Scenario(
        name=path.stem,
        path=path,
        tracker=tracker_settings(values[TRACKER.node]),
        controller=controller,
        plant=plant,
        values=values,
    )
