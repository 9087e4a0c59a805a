"""In-process simulation: tracker, controller and plant composed deterministically.

The runner reproduces the nodes' lockstep mode exactly: time is counted in integer
nanoseconds; at each joint-state tick the controller gets the plant state and the latest
tracker sample (predicted to the tick), and its command is held by the plant until the next
tick. The tracker samples at its own rate. The result is sampled at the joint-state ticks.
"""

from __future__ import annotations

from collections.abc import Callable
import time

import numpy as np
import pinocchio as pin

from ..config.scenario import Scenario
from ..control.controller import ControllerOutput, RedundancyController
from ..exceptions import ConfigError
from ..measures.conventional import clearance_series as ellipsoid_clearance_series
from ..model.geometry import clearance_series, geometry_of
from ..model.obstacles import SphereObstacles
from ..model.tracking import ScriptedSource
from ..plant.plant import Plant, PlantState
from .run_result import RunInfo, RunResult

__all__ = [
    'simulate',
    'chain_points',
    'period_ns',
    'TickRecorder',
    'build_run_result',
    'put_ellipsoid_clearances',
    'robot_safety_series',
]


def period_ns(rate_hz: float) -> int:
    """A rate [Hz] as a whole period in nanoseconds."""
    return int(round(1e9 / rate_hz))


def chain_points(robot, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Joint origins and the end effector in world [m], shape (n + 2, 3), base first."""
    pin.framesForwardKinematics(robot.model, data, q)
    return _chain(robot, data)


def _chain(robot, data: pin.Data) -> np.ndarray:
    """:func:`chain_points` of ``data`` after forward kinematics (and frame placements)."""
    points = [np.zeros(3)] + [
        data.oMi[j].translation.copy() for j in range(1, robot.model.njoints)
    ]
    points.append(data.oMf[robot.ee_frame_id].translation.copy())
    return np.array(points)


def _ellipsoid_poses(robot, data: pin.Data) -> tuple[np.ndarray, np.ndarray]:
    """Centres (L, 3) [m] and axes (L, 3, 3) of the link ellipsoids after frame placements.

    The poses of :meth:`.robot.RobotModel.ellipsoid_kinematics`, without its Jacobians.
    """
    H_WE = np.array([data.oMf[frame_id].np for frame_id in robot.ellipsoid_frame_ids])
    H_WE = H_WE.reshape(-1, 4, 4)
    return H_WE[:, :3, 3].copy(), H_WE[:, :3, :3].copy()


class TickRecorder:
    """Accumulates the per-tick arrays of a :class:`RunResult` (simulator and rebuild share it)."""

    def __init__(self) -> None:
        self.rows: dict[str, list] = {}

    def add(self, **values) -> None:
        for key, value in values.items():
            self.rows.setdefault(key, []).append(value)

    def put(self, key: str, values: np.ndarray) -> None:
        """A whole column at once, one row a tick (e.g. computed after the run)."""
        self.rows[key] = values

    def array(self, key: str) -> np.ndarray:
        return np.array(self.rows[key])


def simulate(
    scenario: Scenario,
    duration_s: float | None = None,
    on_tick: Callable[[ControllerOutput, PlantState, SphereObstacles, float], None] | None = None,
    minimum_only: bool = False,
) -> RunResult:
    """Run a scenario in process and return its time series.

    Args:
        scenario: Loaded parameter file.
        duration_s: Simulated time [s]; defaults to the plant's ``duration_s``.
        on_tick: Called after every controller step with the output, the plant state it saw,
            the obstacles predicted to the tick and the step's wall time [us] (e.g. by the
            MCAP recorder).
        minimum_only: Resolve the robot geometry's exact clearances (``robot_clearance_m``)
            only where the run's minima need them, NaN elsewhere
            (:func:`.geometry.clearance_series`): for sweeps, whose rows keep the minima
            alone. The metrics are the same. (The ellipsoids' ``clearance_m`` are cheap and
            always complete.)
    """
    ps, cs, ts = scenario.plant, scenario.controller, scenario.tracker
    duration_s = ps.duration_s if duration_s is None else duration_s
    if not duration_s > 0.0:
        raise ConfigError('simulated_plant.duration_s', duration_s, 'a duration > 0 [s]')
    if ts.source != 'scripted':
        raise ConfigError('obstacle_tracker.source', ts.source, "'scripted' in simulation")
    plant_ns = period_ns(1.0 / ps.plant.time_step_s)
    tick_ns = plant_ns * ps.steps_per_joint_state
    tracker_ns = period_ns(ts.publish_rate_hz)
    ticks = int(round(duration_s * 1e9)) // tick_ns + 1

    plant = Plant(ps.robot.model, ps.plant, ps.q0, ps.v0, ps.robot.ee_frame)
    controller = RedundancyController(cs.robot, cs.controller)
    source = ScriptedSource(ts.scripted, ts.noise_stddev_m, ts.noise_seed)
    robot, draw = ps.robot, ps.robot.create_data()
    n_links = len(robot.ellipsoid_frame_ids)
    rec = TickRecorder()
    radii = []
    next_sample_ns, latest = 0, None
    for k in range(ticks):
        t_ns = k * tick_ns
        while next_sample_ns <= t_ns:
            latest = source.sample(next_sample_ns * 1e-9)
            next_sample_ns += tracker_ns
        state = plant.state
        start = time.perf_counter_ns()
        out = controller.step(t_ns * 1e-9, state.q, state.v, latest)
        step_us = (time.perf_counter_ns() - start) * 1e-3
        for _ in range(ps.steps_per_joint_state):
            after = plant.step(out.command)
        obstacles = latest.at(t_ns * 1e-9)
        # One forward kinematics for the drawing chain and the ellipsoid poses of the tick.
        pin.framesForwardKinematics(robot.model, draw, state.q)
        p_WC, R_WE = _ellipsoid_poses(robot, draw)
        radii.append(obstacles.radius)
        rec.add(
            t_s=t_ns * 1e-9,
            q=ps.robot.positions(state.q),  # one angle per joint, continuous ones included
            qdot=state.v,
            tau=after.tau_applied,
            command=out.command,
            qdot_N=out.qdot_N,
            x_d=out.x_d,
            x_e=out.x_e,
            obstacle_p_W=obstacles.p_WO,
            obstacle_v_W=obstacles.v_WO,
            measure_value=out.measure.value,
            manipulability=out.manipulability.value,
            pair_region=_pairs(out, 'region', n_links, obstacles),
            pair_distance_m=_pairs(out, 'predicted_distance_m', n_links, obstacles),
            task_scale=out.task_scale,
            null_scale=out.null_scale,
            damping=out.damping,
            infeasible=out.infeasible,
            chain_W=_chain(robot, draw),
            p_WC=p_WC,
            R_WE=R_WE,
            controller_step_us=step_us,
        )
        if out.safety is not None:
            rec.add(
                safety_status=out.safety.status,
                safety_min_distance_m=out.safety.min_distance_m,
                safety_task_change=out.safety.task_change,
            )
        if on_tick is not None:
            on_tick(out, state, obstacles, step_us)
    put_ellipsoid_clearances(rec, robot, radii)
    return build_run_result(scenario, rec, minimum_only)


def put_ellipsoid_clearances(rec: TickRecorder, robot, radii) -> None:
    """``clearance_m`` of every recorded tick, in one pass over the recorded poses."""
    rec.put(
        'clearance_m',
        ellipsoid_clearance_series(
            rec.array('p_WC'),
            rec.array('R_WE'),
            robot.a,
            robot.b,
            rec.array('obstacle_p_W'),
            np.array(radii),
        ),
    )


def _pairs(out: ControllerOutput, name: str, n_links: int, obstacles) -> np.ndarray:
    if out.measure.pairs is None:
        return np.zeros((n_links, obstacles.count))
    return getattr(out.measure.pairs, name)


def build_run_result(
    scenario: Scenario, rec: TickRecorder, minimum_only: bool = False
) -> RunResult:
    """The :class:`RunResult` of the ticks in ``rec``, with the scenario's names and bounds.

    ``minimum_only``: the robot's clearances resolved only where their minima need them
    (:func:`robot_safety_series`).
    """
    cs, ps, ts = scenario.controller, scenario.plant, scenario.tracker
    law = cs.controller.law
    limits = cs.controller.kinematic if law == 'kinematic' else cs.controller.dynamic
    # The run's velocity bound: the kinematic law's own, else the plant's (empty if it has none).
    if law == 'kinematic':
        velocity_limit = limits.velocity_limit_rad_s
    else:
        velocity_limit = tuple(ps.plant.velocity_limit_rad_s or ())
    info = RunInfo(
        name=scenario.name,
        law=law,
        measure=cs.controller.measure,
        joint_names=cs.robot.joint_names,
        link_names=tuple(e.name for e in cs.robot.ellipsoids),
        obstacle_names=ts.scripted.names,
        velocity_limit_rad_s=velocity_limit,
        torque_limit_nm=tuple(limits.torque_limit_nm) if law == 'dynamic' else (),
        control_period_s=ps.plant.time_step_s * ps.steps_per_joint_state,
        plant_velocity_limit_rad_s=tuple(ps.plant.velocity_limit_rad_s or ()),
        plant_torque_limit_nm=(
            tuple(ps.plant.torque_limit_nm or ()) if ps.plant.mode == 'torque' else ()
        ),
    )
    semi = np.column_stack([cs.robot.a, cs.robot.b])
    arrays = {key: rec.array(key) for key in rec.rows}
    arrays.update(robot_safety_series(scenario, arrays, minimum_only))
    return RunResult(
        info=info,
        obstacle_radius_m=ts.scripted.radius,
        semi_axes_m=semi,
        **arrays,
    )


# Self-clearances of the robot's geometry are evaluated every GEOMETRY_STRIDE_TICKS ticks, at the
# ellipsoid-clearance minimum and around their coarse minimum; obstacle clearances give their
# exact minimum over every tick (see geometry.clearance_series).
GEOMETRY_STRIDE_TICKS = 10


def robot_safety_series(
    scenario: Scenario, arrays: dict[str, np.ndarray], minimum_only: bool = False
) -> dict:
    """Clearances of the plant robot's own geometry and joint-limit excess along a run.

    From the recorded joint positions (one per DoF) and obstacle centres alone, so that a run
    rebuilt from a recording gets the same values as the simulated one. ``minimum_only``: the
    obstacle clearances resolved only where their minima need them (``clearance_series``).
    """
    robot, out = scenario.plant.robot, {}
    if 'q' not in arrays or len(arrays['q']) == 0:
        return out
    x = np.asarray(arrays['q'], dtype=float)
    limits = getattr(robot, 'limits', None)
    if limits is not None:
        lower, upper = np.asarray(limits.lower_rad), np.asarray(limits.upper_rad)
        excess = np.maximum(np.maximum(lower - x, x - upper), 0.0)
        out['joint_limit_excess_rad'] = np.max(excess, axis=1) if x.shape[1] else np.zeros(len(x))
    geometry = geometry_of(robot)
    if geometry is None:
        return out
    q = np.array([robot.configuration(row) for row in x]) if hasattr(robot, 'configuration') else x
    also = ()
    clearance = arrays.get('clearance_m')
    if clearance is not None and clearance.size:
        # The first tick of the smallest ellipsoid clearance (NaN: a pair left unresolved).
        per_tick = np.fmin.reduce(clearance.reshape(len(clearance), -1), axis=1)
        also = (int(np.nanargmin(per_tick)),)
    plane = scenario.controller.controller.plane
    series = clearance_series(
        geometry,
        q,
        arrays['obstacle_p_W'],
        scenario.tracker.scripted.radius,
        GEOMETRY_STRIDE_TICKS,
        also,
        None if plane is None else (np.asarray(plane.normal), plane.offset_m),
        arrays['t_s'],
        minimum_only,
    )
    out['robot_clearance_m'] = series.obstacle_m
    if geometry.self_pairs:
        out['self_clearance_m'] = series.self_m
    if plane is not None:
        out['plane_clearance_m'] = series.plane_m
    return out
