"""Typed, validated configuration built once from parameter values.

The nodes read their parameters through the ROS API, the simulator reads a ROS 2 parameter file;
both end here: :func:`tracker_settings`, :func:`controller_settings` and :func:`plant_settings`
turn a resolved parameter dict (see :mod:`.params`) into frozen dataclasses, and
:func:`load_scenario` does it for a whole file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .collidability import CollidabilityParams
from .controller import ControllerConfig, TrajectorySpec
from .conventional import ConventionalParams
from .dynamic_law import DynamicLawConfig
from .exceptions import ConfigError, ModelError
from .kinematic_law import KinematicLawConfig
from .obstacles import SphereObstacles
from .params import CONTROLLER, PLANT, SCHEMAS, TRACKER, NodeSchema, flatten
from .plant import PlantConfig
from .robot import (
    LinkEllipsoid,
    RobotModel,
    fit_ellipsoid_between_joints,
    fit_ellipsoids_from_collision,
    paper_arm_urdf_path,
)

__all__ = [
    'TrackerSettings',
    'ControllerSettings',
    'PlantSettings',
    'Scenario',
    'robot_from_params',
    'tracker_settings',
    'controller_settings',
    'plant_settings',
    'load_scenario',
    'parse_overrides',
    'per_joint',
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


def robot_from_params(p: dict[str, Any], node: str) -> RobotModel:
    """The robot model described by the ``robot.*`` parameters of a node."""
    urdf = p['robot.urdf']
    path = paper_arm_urdf_path() if urdf == 'paper_arm' else Path(urdf).expanduser()
    if not path.is_file():
        raise ConfigError(f'{node}.robot.urdf', urdf, "'paper_arm' or an existing URDF file")
    fit = p['robot.ellipsoids.fit']
    ellipsoids: tuple[LinkEllipsoid, ...] | None
    if fit == 'collision':
        ellipsoids = fit_ellipsoids_from_collision(path)
    elif fit == 'joints':
        import pinocchio as pin

        model = pin.buildModelFromUrdf(str(path))
        ellipsoids = fit_ellipsoid_between_joints(model, p['robot.ellipsoids.fit_radius_m'])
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
    try:
        return RobotModel.from_urdf(path, p['robot.ee_frame'], ellipsoids, p['robot.gravity_m_s2'])
    except ModelError as err:
        raise ConfigError(f'{node}.robot', urdf, str(err)) from err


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


def controller_settings(p: dict[str, Any]) -> ControllerSettings:
    """Controller settings from resolved :data:`~.params.CONTROLLER` values."""
    node = CONTROLLER.node
    robot = robot_from_params(p, node)
    nv = robot.nv
    pinv = {
        'singular_value_threshold': p['pseudoinverse.singular_value_threshold'],
        'max_damping': p['pseudoinverse.max_damping'],
    }
    kinematic = dynamic = None
    if p['law'] == 'kinematic':
        limits = per_joint(
            f'{node}.kinematic.velocity_limit_rad_s', p['kinematic.velocity_limit_rad_s'], nv
        )
        kinematic = KinematicLawConfig(p['kinematic.position_gain_per_s'], limits, **pinv)
    else:
        limits = per_joint(f'{node}.dynamic.torque_limit_nm', p['dynamic.torque_limit_nm'], nv)
        dynamic = DynamicLawConfig(
            p['dynamic.position_gain_per_s2'],
            p['dynamic.velocity_gain_per_s'],
            p['dynamic.nullspace_gain_per_s'],
            limits,
            **pinv,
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
        ),
        conventional=ConventionalParams(p['conventional.distance_floor_m']),
        safe_damping_nm_s_per_rad=p['safe_damping_nm_s_per_rad'],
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
    )


def plant_settings(p: dict[str, Any]) -> PlantSettings:
    """Plant settings from resolved :data:`~.params.PLANT` values."""
    node = PLANT.node
    robot = robot_from_params(p, node)
    nq, nv = robot.nq, robot.nv
    q0 = np.array(p['initial_position_rad'])
    if q0.shape != (nq,):
        raise ConfigError(f'{node}.initial_position_rad', list(q0), f'{nq} values')
    v0 = np.array(per_joint(f'{node}.initial_velocity_rad_s', p['initial_velocity_rad_s'], nv))
    plant = PlantConfig(
        time_step_s=1.0 / p['rate_hz'],
        mode=p['mode'],
        gravity_m_s2=p['robot.gravity_m_s2'],
        joint_damping_nm_s_per_rad=p['joint_damping_nm_s_per_rad'],
        torque_limit_nm=per_joint(f'{node}.torque_limit_nm', p['torque_limit_nm'], nv),
        velocity_limit_rad_s=per_joint(
            f'{node}.velocity_limit_rad_s', p['velocity_limit_rad_s'], nv
        ),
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
    values = {}
    for schema in (TRACKER, CONTROLLER, PLANT):
        given = sections[schema.node]
        given.update((overrides or {}).get(schema.node, {}))
        values[schema.node] = schema.resolve(given, source)
    controller = controller_settings(values[CONTROLLER.node])
    plant = plant_settings(values[PLANT.node])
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
