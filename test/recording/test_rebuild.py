"""Rebuilding a RunResult from a recording: a sim recording reproduces the in-process result."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from metrics_helpers import assert_same_metrics
import numpy as np
import pytest
from recording_helpers import recording_copy

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.simulation.metrics import compute_metrics
from collidability_ros.recording import McapWriter, RecordingError, RecoveryWarning
from collidability_ros.recording.rebuild import run_result_from_recording
from collidability_ros.recording.sim_bag import record_simulation

CONFIG = Path(__file__).resolve().parents[2] / 'config'


@pytest.fixture(scope='module', params=['paper_kinematic', 'paper_dynamic'])
def sim_run(request, tmp_path_factory):
    """(scenario, in-process result, its recording) for a short run of a paper scenario."""
    scenario = load_scenario(CONFIG / f'{request.param}.yaml')
    path = tmp_path_factory.mktemp('sim') / f'{request.param}.mcap'
    result = record_simulation(scenario, path, duration_s=0.3)
    return scenario, result, path


def test_rebuild_reproduces_every_series_of_the_simulation(sim_run):
    _, sim, path = sim_run
    rebuilt = run_result_from_recording(path)
    assert rebuilt.info == sim.info
    assert rebuilt.ticks == sim.ticks
    for field in dataclasses.fields(sim):
        if field.name in ('info', 'controller_step_us'):
            continue
        expected = np.asarray(getattr(sim, field.name))
        got = np.asarray(getattr(rebuilt, field.name))
        assert got.shape == expected.shape, field.name
        if expected.dtype.kind in 'biu':
            np.testing.assert_array_equal(got, expected, err_msg=field.name)
        else:
            # The obstacle velocity goes over the wire as an arrow end point (p + v 1 s).
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12, err_msg=field.name)


def test_metrics_of_the_recording_equal_those_of_the_simulation(sim_run):
    _, sim, path = sim_run
    rebuilt = compute_metrics(run_result_from_recording(path)).as_dict()
    assert_same_metrics(rebuilt, compute_metrics(sim).as_dict())


def test_progress_is_reported_up_to_one(sim_run):
    seen = []
    run_result_from_recording(sim_run[2], seen.append)
    assert seen and seen[-1] == 1.0
    assert all(0.0 <= a <= b <= 1.0 for a, b in zip(seen, seen[1:], strict=False))


def test_truncated_recording_rebuilds_a_prefix_with_a_warning(tmp_path):
    scenario = load_scenario(CONFIG / 'paper_kinematic.yaml')
    path = tmp_path / 'run.mcap'
    sim = record_simulation(scenario, path, duration_s=0.3, flush_interval_s=0.02)
    data = path.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[: len(data) // 2])
    recovered = []
    with pytest.warns(RecoveryWarning, match='recovered'):
        rebuilt = run_result_from_recording(cut, on_recovery=recovered.append)
    assert len(recovered) == 1 and recovered[0].messages > 0
    assert 0 < rebuilt.ticks < sim.ticks
    k = rebuilt.ticks
    np.testing.assert_array_equal(rebuilt.q, sim.q[:k])
    np.testing.assert_array_equal(rebuilt.command, sim.command[:k])
    np.testing.assert_array_equal(rebuilt.t_s, sim.t_s[:k])


def test_recording_without_scenario_metadata_is_a_clear_error(tmp_path):
    path = tmp_path / 'bare.mcap'
    with McapWriter(path):
        pass
    with pytest.raises(RecordingError, match='collidability_ros.*scenario_file') as err:
        run_result_from_recording(path)
    assert str(path) in str(err.value)


def test_not_an_mcap_file_is_a_recording_error(tmp_path):
    path = tmp_path / 'x.mcap'
    path.write_text('hello')
    with pytest.raises(RecordingError, match='not an MCAP file'):
        run_result_from_recording(path)


def _shifted_copy(src: Path, dst: Path, offset_ns: int) -> None:
    """``src`` as a realtime run records it: stamps and log times + ``offset_ns``.

    Telemetry time stays relative to the controller's first step, as the controller sends it.
    """
    from collidability_ros.recording import deserialize, read_recording
    from collidability_ros.recording.schemas import jazzy_typestore

    store = jazzy_typestore()
    Time = store.types['builtin_interfaces/msg/Time']

    def shift(stamp):
        t = stamp.sec * 10**9 + stamp.nanosec + offset_ns
        return Time(sec=t // 10**9, nanosec=t % 10**9)

    with recording_copy(src, dst) as out:
        for r in read_recording(src):
            msg = deserialize(r)
            if hasattr(msg, 'header'):
                msg.header.stamp = shift(msg.header.stamp)
            elif hasattr(msg, 'markers'):
                for m in msg.markers:
                    m.header.stamp = shift(m.header.stamp)
            elif hasattr(msg, 'clock'):
                msg.clock = shift(msg.clock)
            data = bytes(store.serialize_cdr(msg, r.type_name))
            out.write(r.topic, r.type_name, data, r.log_time_ns + offset_ns, None, r.qos)


def test_wall_clock_stamps_are_rebased_and_telemetry_matched_to_the_epoch(sim_run, tmp_path):
    _, sim, path = sim_run
    shifted = tmp_path / 'realtime.mcap'
    _shifted_copy(path, shifted, 1_700_000_000_123_456_789)
    rebuilt = run_result_from_recording(shifted)
    assert rebuilt.ticks == sim.ticks
    np.testing.assert_allclose(rebuilt.t_s, sim.t_s, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(rebuilt.q, sim.q)
    np.testing.assert_array_equal(rebuilt.task_scale, sim.task_scale)
    np.testing.assert_allclose(rebuilt.clearance_m, sim.clearance_m, rtol=0, atol=1e-9)
    assert_same_metrics(
        compute_metrics(rebuilt).as_dict(), compute_metrics(sim).as_dict(), rtol=1e-7
    )
