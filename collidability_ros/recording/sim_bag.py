"""MCAP recording of an in-process simulation, in the layout the recorder node writes.

:class:`SimulationRecorder` is an ``on_tick`` callback for
:func:`~collidability_ros.core.simulation.simulator.simulate`: at each control tick it serialises
the messages the three nodes would publish in lockstep mode, with the same stamps, and writes them
with log time = publish time = simulated time (as a recorder with ``use_sim_time`` logs them):

* ``obstacles`` at the tracker's own ticks (stamp = sample time, the same samples the simulator
  uses: same source, seed and schedule);
* ``/clock``, ``joint_states`` (effort = torque applied in the step before the state; the
  locked joints after the others, at rest, as ``simulated_plant`` publishes them),
  ``redundancy_controller/telemetry``, ``ee_target`` and ``joint_command`` at every tick;
* ``robot_markers`` at the plant's ``markers_rate_hz`` and ``diagnostics`` at the controller's
  ``diagnostics_rate_hz`` (optional).

The file's ``collidability_ros`` metadata holds the parameter file and the resolved parameter
values (file parameters made absolute: they are stored as overrides), so
:func:`~collidability_ros.recording.rebuild.run_result_from_recording` reproduces the run's
:class:`~collidability_ros.core.simulation.run_result.RunResult`.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from collidability_ros.core.config.scenario import Scenario, anchor_file_parameters
from collidability_ros.core.model.tracking import ScriptedSource
from collidability_ros.core.simulation.run_result import RunResult
from collidability_ros.core.simulation.simulator import period_ns, simulate
from collidability_ros.recording.system import SCENARIO_METADATA, SYSTEM_TOPICS, scenario_metadata
from collidability_ros.recording.wire import clock_msg
from collidability_ros.recording.writer import McapWriter

__all__ = ['SimulationRecorder', 'record_simulation', 'plain_values']


def plain_values(values):
    """Resolved parameter values as plain YAML-serialisable Python (tuples -> lists)."""
    if isinstance(values, dict):
        return {str(k): plain_values(v) for k, v in values.items()}
    if isinstance(values, list | tuple | np.ndarray):
        return [plain_values(v) for v in values]
    if isinstance(values, np.generic):
        return values.item()
    return values


def _absolute_files(values: dict, base_dir: Path) -> dict:
    """Resolved values with the file parameters made absolute against ``base_dir``.

    The metadata stores them as overrides, which load relative to the current directory; a
    file's own relative ``robot.srdf`` (the Kinova's) is relative to the file's directory.
    """
    return {node: anchor_file_parameters(section, base_dir) for node, section in values.items()}


def _next_due(due_ns: int, period: int, t_ns: int) -> int:
    """Next deadline of a timer that fired at ``t_ns`` (missed periods skipped, rcl-like)."""
    return due_ns + period * (1 + (t_ns - due_ns) // period)


class SimulationRecorder:
    """``on_tick`` callback of :func:`simulate` writing the nodes' topics to an MCAP file.

    Args:
        path: Output ``.mcap`` (must not exist).
        scenario: The scenario being simulated.
        duration_s: Simulated duration [s] (stored in the metadata; default the file's).
        robot_markers: Also write ``robot_markers`` (link ellipsoids) at ``markers_rate_hz``.
        diagnostics: Also write ``diagnostics`` at the controller's ``diagnostics_rate_hz``.
        namespace: Namespace of the relative topic names.
        **writer_options: Passed to :class:`McapWriter` (compression, chunk_size, ...).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        scenario: Scenario,
        *,
        duration_s: float | None = None,
        robot_markers: bool = True,
        diagnostics: bool = True,
        namespace: str = '/',
        **writer_options,
    ):
        from collidability_ros.messages import conversions as conv  # needs a runtime
        from collidability_ros.runtime import serialize_message

        self._conv, self._serialize = conv, serialize_message
        self.scenario = scenario
        ps, cs, ts = scenario.plant, scenario.controller, scenario.tracker
        self._ns = '/' + namespace.strip('/') + '/' if namespace.strip('/') else '/'
        self._law = cs.controller.law
        self._order = conv.JointOrder(cs.robot.joint_names, cs.robot.model)
        self._fixed = dict(ps.robot.locked_joints)  # published too, as simulated_plant does
        self._frame = ts.frame_id
        self._n_links = len(cs.robot.ellipsoids)
        self._links = tuple(e.name for e in ps.robot.ellipsoids)
        self._robot = ps.robot
        self._draw = ps.robot.create_data() if robot_markers else None
        self._tick_ns = period_ns(1.0 / ps.plant.time_step_s) * ps.steps_per_joint_state
        self._tracker_ns = period_ns(ts.publish_rate_hz)
        self._source = ScriptedSource(ts.scripted, ts.noise_stddev_m, ts.noise_seed)
        self._next_sample_ns = 0
        # Timers fire first one period after the start, as rcl timers do.
        self._markers_ns = period_ns(ps.markers_rate_hz) if robot_markers else None
        self._next_markers_ns = self._markers_ns or 0
        self._diag_ns = period_ns(cs.diagnostics_rate_hz) if diagnostics else None
        self._next_diag_ns = self._diag_ns or 0
        self._stats = {'steps': 0, 'safe': 0, 'scaled': 0, 'step_us_max': 0.0}
        self._k = 0
        self.writer = McapWriter(path, **writer_options)
        meta = scenario_metadata(
            scenario.path,
            source='collidability_sim',
            overrides=_absolute_files(
                plain_values(scenario.values), Path(scenario.path).resolve().parent
            ),
            duration_s=duration_s,
        )
        self.writer.add_metadata(SCENARIO_METADATA, meta)

    def _write(self, name: str, msg, t_ns: int) -> None:
        spec = SYSTEM_TOPICS[name]
        topic = name if name.startswith('/') else self._ns + name
        self.writer.write(topic, spec.type_name, self._serialize(msg), t_ns, t_ns, spec.qos)

    def __call__(self, out, state, obstacles, step_us: float | None = None) -> None:
        """Write the messages of one control tick (the ``on_tick`` signature).

        ``step_us``: wall time of the controller step [us] for the telemetry, as ``simulate()``
        passes it (None, from a caller that does not measure it: NaN).
        """
        conv = self._conv
        t_ns = self._k * self._tick_ns
        self._k += 1
        while self._next_sample_ns <= t_ns:  # the tracker's samples, as simulate() takes them
            sample = self._source.sample(self._next_sample_ns * 1e-9)
            msg = conv.spheres_to_markers(sample, self._next_sample_ns, self._frame)
            self._write('obstacles', msg, self._next_sample_ns)
            self._next_sample_ns += self._tracker_ns
        self._write('/clock', clock_msg(t_ns), t_ns)
        js = conv.joint_state_msg(
            self._order, t_ns, state.q, state.v, state.tau_applied, self._fixed
        )
        self._write('joint_states', js, t_ns)
        cmd = conv.command_msg(self._order, t_ns, out.command, self._law)
        self._write('joint_command', cmd, t_ns)
        self._write('ee_target', conv.ee_target_msg(out, t_ns), t_ns)
        step_us = float('nan') if step_us is None else float(step_us)
        telemetry = conv.telemetry_msg(out, step_us, self._n_links)
        self._write('redundancy_controller/telemetry', telemetry, t_ns)
        st = self._stats
        st['steps'] += 1
        st['scaled'] += int(out.task_scale < 1.0 or out.null_scale < 1.0)
        if self._markers_ns is not None and t_ns >= self._next_markers_ns:
            kin = self._robot.ellipsoid_kinematics(self._draw, state.q)
            self._write('robot_markers', conv.ellipsoid_markers(kin, t_ns, self._links), t_ns)
            self._next_markers_ns = _next_due(self._next_markers_ns, self._markers_ns, t_ns)
        if self._diag_ns is not None and t_ns >= self._next_diag_ns:
            self._write('diagnostics', self._diagnostics(t_ns), t_ns)
            self._next_diag_ns = _next_due(self._next_diag_ns, self._diag_ns, t_ns)

    def _diagnostics(self, t_ns: int):
        """The controller's diagnostics as its node reports them (counts since the last)."""
        conv, st = self._conv, self._stats
        if st['scaled']:
            level, message = 'WARN', 'saturating: task or null-space motion scaled'
        else:
            level, message = 'OK', 'tracking'
        values = dict(st, law=self._law, measure=self.scenario.controller.controller.measure)
        name = 'redundancy_controller'
        status = conv.diagnostic_status(f'{name}: control', level, message, values, name)
        st.update(steps=0, safe=0, scaled=0, step_us_max=0.0)
        return conv.diagnostic_array(t_ns, [status])

    def close(self) -> None:
        """Finish the file (summary, indexes)."""
        self.writer.close()

    def __enter__(self) -> SimulationRecorder:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def record_simulation(
    scenario: Scenario,
    path: str | os.PathLike[str],
    duration_s: float | None = None,
    **options,
) -> RunResult:
    """Simulate ``scenario`` in process, recording it to ``path``; return the run's result."""
    with SimulationRecorder(path, scenario, duration_s=duration_s, **options) as rec:
        return simulate(scenario, duration_s, on_tick=rec)
