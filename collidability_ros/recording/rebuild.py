"""Rebuild a run's :class:`~.core.simulation.run_result.RunResult` from its recording.

One plotting and metrics code path for both sources: figures and ``metrics.json`` come from a
RunResult, built in process by :func:`~collidability_ros.core.simulation.simulator.simulate` or
here from an MCAP file written by the recorder node or by ``collidability_sim``.

Ticks are the joint-state stamps that the controller answered: a ``joint_states`` message, the
``joint_command`` with the same header stamp and the telemetry sample of that time. Fields come
from recorded quantities only:

* ``q``, ``qdot``: the joint state; ``command``: the joint command (velocity or effort by law);
* ``tau``: the torque applied over the hold after the tick = ``effort`` of the next joint state
  (for the last tick, or a plant that reports no effort, the plant model of the parameter file
  re-steps the recorded state under the recorded command);
* ``x_d``: ``ee_target``; ``qdot_N``, measure, manipulability, scales, damping, pair regions
  and predicted distances, controller step time: telemetry;
* obstacles: the latest ``obstacles`` state stamped at or before the tick, predicted to the tick
  (centre, ARROW velocity, radius = scale / 2);
* ``x_e``, chain, ellipsoid poses: forward kinematics of ``q`` on the parameter file's model;
  ``clearance_m``: :func:`~collidability_ros.core.measures.conventional.clearances` (coal, exact);
* run info (law, measure, names, limits, period): the parameter file stored in the
  ``collidability_ros`` metadata record.

Ticks after the run's duration (when it is set) are dropped, so a node run and
``collidability_sim`` on the same file cover the same ticks.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable
import dataclasses
import math
import os
from pathlib import Path
import warnings

import numpy as np
import pinocchio as pin

from collidability_ros.core.config.scenario import Scenario
from collidability_ros.core.exceptions import CollidabilityError
from collidability_ros.core.measures.conventional import clearances
from collidability_ros.core.model.obstacles import SphereObstacles
from collidability_ros.core.plant.plant import Plant
from collidability_ros.core.simulation.run_result import RunResult
from collidability_ros.core.simulation.simulator import (
    TickRecorder,
    build_run_result,
    chain_points,
    period_ns,
)
from collidability_ros.recording.errors import RecordingError, RecoveryWarning
from collidability_ros.recording.reader import (
    RecordingInfo,
    RecoveryInfo,
    deserialize,
    inspect_recording,
    read_recording,
    recording_typestore,
)
from collidability_ros.recording.system import (
    SCENARIO_METADATA,
    SYSTEM_TOPICS,
    scenario_from_metadata,
)
from collidability_ros.recording.wire import telemetry_from_msg

__all__ = ['run_result_from_recording', 'scenario_of_recording', 'WALL_CLOCK_NS']

WALL_CLOCK_NS = 10**15
"""Stamps above this [ns] (about 11.6 days) are wall-clock time: ticks are then re-based to 0."""

# Expected type of each role, that of its system topic (in this order _channels checks them).
_ROLES = {
    role: SYSTEM_TOPICS[name].type_name
    for role, name in (
        ('joint_states', 'joint_states'),
        ('joint_command', 'joint_command'),
        ('telemetry', 'redundancy_controller/telemetry'),
        ('ee_target', 'ee_target'),
        ('obstacles', 'obstacles'),
    )
}


def scenario_of_recording(info: RecordingInfo) -> Scenario:
    """The scenario stored in a recording's ``collidability_ros`` metadata.

    Raises:
        RecordingError: No such metadata (record with ``scenario_file``), or it does not load.
    """
    meta = info.metadata.get(SCENARIO_METADATA)
    if meta is None:
        raise RecordingError(
            f'no {SCENARIO_METADATA!r} metadata record: the run cannot be rebuilt without its '
            'parameter file (recorder parameter scenario_file)',
            info.path,
        )
    return scenario_from_metadata(meta, info.path)


def _channels(info: RecordingInfo) -> dict[str, str]:
    """Topic of each role (a name ending in ``/<role>``, of the expected type)."""
    topics = {}
    for role, type_name in _ROLES.items():
        found = [
            c.topic
            for c in info.channels
            if c.type_name == type_name and (c.topic == '/' + role or c.topic.endswith('/' + role))
        ]
        if role == 'telemetry':
            found = [t for t in found if t.endswith('redundancy_controller/telemetry')] or found
        if len(found) > 1:
            raise RecordingError(
                f'several {role} topics ({", ".join(found)}); cannot tell which is the run',
                info.path,
            )
        if not found:
            raise RecordingError(f'no {role} topic ({type_name}) in the recording', info.path)
        topics[role] = found[0]
    return topics


class _Series:
    """Decoded messages of each role, keyed by stamp [ns]."""

    def __init__(self) -> None:
        self.states: dict[int, object] = {}
        self.commands: dict[int, object] = {}
        self.targets: dict[int, np.ndarray] = {}
        self.telemetry: dict[int, object] = {}
        self.obstacles: list[tuple[int, SphereObstacles]] = []


def _read(path, info, topics, frame_id, progress) -> _Series:
    from collidability_ros.messages import conversions as conv  # the nodes' own parsers

    store = recording_typestore(info)
    role_of = {topic: role for role, topic in topics.items()}
    series = _Series()
    for record in read_recording(path, topics=list(role_of), progress=progress):
        role = role_of[record.topic]
        msg = deserialize(record, store, path)
        if role == 'telemetry':
            try:
                sample = telemetry_from_msg(msg)
            except CollidabilityError as exc:
                raise RecordingError(f'telemetry on {record.topic}: {exc}', path) from None
            series.telemetry[round(sample.scalars['t_s'] * 1e9)] = sample
        elif role == 'obstacles':
            try:
                stamp, state = conv.markers_to_spheres(msg, None, 0.0, frame_id=frame_id)
            except CollidabilityError as exc:
                raise RecordingError(f'obstacles on {record.topic}: {exc}', path) from None
            if state.count:
                state = dataclasses.replace(state, stamp_s=stamp * 1e-9)
                series.obstacles.append((stamp, state))
        else:
            stamp = conv.stamp_ns(msg.header.stamp)
            if role == 'joint_states':
                series.states[stamp] = msg
            elif role == 'joint_command':
                # The first command of a stamp answers that state; a controller that is stopped
                # publishes a zero (safe) command with its last stamp after it.
                series.commands.setdefault(stamp, msg)
            else:
                series.targets[stamp] = np.array([msg.point.x, msg.point.y, msg.point.z])
    series.obstacles.sort(key=lambda item: item[0])
    return series


def _nearest(table: dict[int, object], keys: list[int], t_ns: int, tolerance_ns: int):
    """Entry at ``t_ns``, else the nearest within ``tolerance_ns`` (float-rounded stamps)."""
    if t_ns in table:
        return table[t_ns]
    i = bisect.bisect_left(keys, t_ns)
    best = min(keys[max(i - 1, 0) : i + 1], key=lambda k: abs(k - t_ns), default=None)
    if best is not None and abs(best - t_ns) <= tolerance_ns:
        return table[best]
    return None


def _predict(stamp_ns: int, state: SphereObstacles, t_ns: int, t0_ns: int) -> SphereObstacles:
    """``state`` predicted to ``t_ns`` as the simulator does (wall-clock stamps: re-based)."""
    if not t0_ns:
        return state.at(t_ns * 1e-9)
    rebased = dataclasses.replace(state, stamp_s=(stamp_ns - t0_ns) * 1e-9)
    return rebased.at((t_ns - t0_ns) * 1e-9)


def _telemetry_shift(series: _Series, tolerance_ns: int, probe: int = 50) -> int:
    """Offset [ns] from telemetry time to stamps: 0, or the controller's epoch.

    The controller's telemetry time is ``stamp - epoch`` with epoch its first answered stamp
    (0 with simulated time, the first wall-clock stamp otherwise). The shift that matches most
    of the first telemetry samples to ee_target stamps (else command stamps) wins.
    """
    # ee_target is published by the control steps only, as the telemetry: its stamps are the
    # stepped ones (commands are also sent by safe ticks, dense enough to match any shift)
    reference = series.targets or series.commands
    stamps = sorted(reference)
    samples = sorted(series.telemetry)[:probe]
    if not stamps or not samples:
        return 0

    def matches(shift: int) -> int:
        near = (_nearest(reference, stamps, t + shift, tolerance_ns) for t in samples)
        return sum(n is not None for n in near)

    candidates = [0] + [c - samples[0] for c in stamps[:probe]]
    return max(candidates, key=lambda c: (matches(c), c == 0))


def _applied_torque(plant: Plant, q, v, command, steps: int) -> np.ndarray:
    plant.reset(q, v)
    after = None
    for _ in range(steps):
        after = plant.step(command)
    return after.tau_applied


def run_result_from_recording(
    path: str | os.PathLike[str],
    progress: Callable[[float], None] | None = None,
    *,
    on_recovery: Callable[[RecoveryInfo], None] | None = None,
) -> RunResult:
    """The :class:`RunResult` of a recorded run (see the module docstring for each field).

    Args:
        path: The ``.mcap`` file (complete, or unfinished: read up to its last complete chunk,
            with a :class:`~collidability_ros.recording.errors.RecoveryWarning`).
        progress: Called with the fraction [0, 1] of the file read.
        on_recovery: Called with what was recovered when the file is unfinished.

    Raises:
        RecordingError: Not an MCAP file, unknown schema, no parameter metadata, missing topics,
            undecodable messages, or no tick with a joint state, command and telemetry.
    """
    path = Path(path)
    info = inspect_recording(path)
    if info.file_bytes == 0:
        raise RecordingError('empty file (0 bytes), not a recording', path)
    if info.recovery is not None and info.recovery.messages == 0:
        raise RecordingError(f'no message recoverable ({info.recovery.problem})', path)
    if info.recovery is not None:
        warnings.warn(RecoveryWarning(str(info.recovery)), stacklevel=2)
        if on_recovery is not None:
            on_recovery(info.recovery)
    scenario = scenario_of_recording(info)
    topics = _channels(info)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')  # reported through ``info.recovery`` above
        series = _read(path, info, topics, scenario.tracker.frame_id, progress)
    ps, cs = scenario.plant, scenario.controller
    tick_ns = period_ns(1.0 / ps.plant.time_step_s) * ps.steps_per_joint_state
    shift = _telemetry_shift(series, tick_ns // 4)
    telemetry = {t + shift: sample for t, sample in series.telemetry.items()}
    telemetry_keys = sorted(telemetry)
    ticks = []
    for stamp in sorted(set(series.states) & set(series.commands) & set(series.targets)):
        sample = _nearest(telemetry, telemetry_keys, stamp, tick_ns // 4)
        if sample is not None:
            ticks.append((stamp, sample))
    if not ticks:
        raise RecordingError(
            'no control tick: no joint_states stamp with a matching joint_command, ee_target '
            'and telemetry sample',
            path,
        )
    if not series.obstacles:
        raise RecordingError(f'no obstacle state on {topics["obstacles"]}', path)
    t0_ns = ticks[0][0] if ticks[0][0] >= WALL_CLOCK_NS else 0
    duration_s = info.metadata[SCENARIO_METADATA].get('duration_s') or ''
    duration_ns = round(float(duration_s) * 1e9) if duration_s else round(ps.duration_s * 1e9)
    if duration_ns > 0:
        ticks = [(s, tel) for s, tel in ticks if s - t0_ns <= duration_ns]

    field = 'velocity' if cs.controller.law == 'kinematic' else 'effort'
    state_stamps = sorted(series.states)
    obstacle_stamps = [s for s, _ in series.obstacles]
    plant = Plant(ps.robot.model, ps.plant, ps.q0, ps.v0, ps.robot.ee_frame)
    draw, control = ps.robot.create_data(), cs.robot.create_data()
    ee_frame = cs.robot.ee_frame_id
    n_links = len(cs.robot.ellipsoids)
    rec = TickRecorder()
    radius = None
    from collidability_ros.messages import conversions as conv

    order = conv.JointOrder(ps.robot.joint_names, ps.robot.model)
    for stamp, tel in ticks:
        js, cmd = series.states[stamp], series.commands[stamp]
        # By name: the plant also publishes the joints the model welds (locked fingers).
        fields = {'position': js.position, 'velocity': js.velocity}
        arrays = order.reorder('joint_states', list(js.name), fields, ignore_extra=True)
        positions = np.asarray(arrays['position'], dtype=float)  # one angle per joint
        q = ps.robot.configuration(positions)  # Pinocchio's (cos, sin) for continuous joints
        v = np.asarray(arrays['velocity'], dtype=float)
        command = np.array(getattr(cmd, field), dtype=float)
        i = bisect.bisect_right(state_stamps, stamp)
        after = series.states[state_stamps[i]] if i < len(state_stamps) else None
        if after is not None and len(after.effort) == len(after.name):
            arrays = {'effort': after.effort}
            tau = order.reorder('joint_states', list(after.name), arrays, ignore_extra=True)
            tau = np.asarray(tau['effort'], dtype=float)
        else:
            tau = _applied_torque(plant, q, v, command, ps.steps_per_joint_state)
        j = max(bisect.bisect_right(obstacle_stamps, stamp) - 1, 0)
        obstacles = _predict(*series.obstacles[j], stamp, t0_ns)
        radius = obstacles.radius
        kin = ps.robot.ellipsoid_kinematics(draw, q)
        pin.framesForwardKinematics(cs.robot.model, control, q)
        region, distance = tel.pair_region, tel.pair_distance_m
        if region.shape != (n_links, obstacles.count):
            region = np.zeros((n_links, obstacles.count), dtype=np.int8)
            distance = np.zeros((n_links, obstacles.count))
        s = tel.scalars
        rec.add(
            t_s=(stamp - t0_ns) * 1e-9,
            q=positions,
            qdot=v,
            tau=tau,
            command=command,
            qdot_N=tel.qdot_N,
            x_d=series.targets[stamp],
            x_e=control.oMf[ee_frame].translation.copy(),
            obstacle_p_W=obstacles.p_WO,
            obstacle_v_W=obstacles.v_WO,
            measure_value=s['measure_value'],
            manipulability=s['manipulability'],
            pair_region=region,
            pair_distance_m=distance,
            clearance_m=clearances(kin, obstacles).distance_m,
            task_scale=s['task_scale'],
            null_scale=s['null_scale'],
            damping=s['damping'],
            infeasible=bool(s['infeasible']),
            chain_W=chain_points(ps.robot, draw, q),
            p_WC=kin.p_WC,
            R_WE=kin.R_WE,
            controller_step_us=s['controller_step_us'],
        )
        safety = tel.safety
        if safety and not math.isnan(safety['status']):  # the filter was on
            rec.add(
                safety_status=int(safety['status']),
                safety_min_distance_m=safety['min_distance_m'],
                safety_task_change=safety['task_change'],
            )
    result = build_run_result(scenario, rec)
    return dataclasses.replace(result, obstacle_radius_m=np.asarray(radius, dtype=float))
