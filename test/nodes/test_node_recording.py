"""A lockstep run of the three nodes, recorded by the ``recorder`` node, reported.

Per paper file: the recorder (``use_sim_time``, the file as ``scenario_file``) is started
first, then tracker, plant and controller in lockstep for 0.5 s simulated; the recorder is
stopped last with SIGINT. The kinematic run uses its file as it is; the dynamic one overrides
the controller's measure with ``-p`` and tells the recorder (``scenario_overrides``), so that
the report rebuilds that run. The recording opens
with ``rosbags`` (every message of every channel deserialised, every schema parses), and
``collidability_report`` on it gives the metrics of ``collidability_sim`` (``simulate()``) on
the same file.
"""

from __future__ import annotations

import json
import signal

from metrics_helpers import assert_same_metrics
from node_helpers import counts, wait_for
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_types_from_msg
from system_helpers import DYNAMIC, KINEMATIC, NodeProc, lockstep_stamps, system_domain

from collidability_ros.cli.report import main as report_main
from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.simulation.metrics import compute_metrics
from collidability_ros.core.simulation.simulator import simulate
from collidability_ros.recording import inspect_recording
from collidability_ros.recording.rebuild import run_result_from_recording

DURATION_S = 0.5
CONFIGS = {'kinematic': KINEMATIC, 'dynamic_conventional': DYNAMIC}
MEASURE = {'dynamic_conventional': 'conventional'}


def record_lockstep_run(config, path, duration_s: float, measure=None) -> dict[str, int]:
    """Run the nodes in lockstep with the recorder; return the exit codes.

    ``measure``: run the controller with ``-p measure:=...`` (and tell the recorder).
    """
    domain = system_domain()
    sim = ('--params-file', config, '-p', 'use_sim_time:=true')
    extra = ('-p', f'measure:={measure}') if measure else ()
    told = f"scenario_overrides:=['redundancy_controller.measure:={measure}']" if measure else ''
    recorder = NodeProc(
        'recorder',
        domain,
        *sim,
        '-p',
        f'output_path:={path}',
        '-p',
        f'scenario_file:={config}',
        *(('-p', told) if told else ()),
    )
    procs = [recorder]
    try:
        recorder.wait_line('recording')
        procs.append(NodeProc('obstacle_tracker', domain, *sim))
        plant = NodeProc('simulated_plant', domain, '--params-file', config, '-p',
                         f'duration_s:={duration_s}')  # fmt: skip
        procs.append(plant)
        # The waiting plant re-publishes its first state: once it is in the file, the recorder
        # has matched the plant; then the controller starts the run.
        wait_for(lambda: counts(path).get('/joint_states', 0) > 0, 60, 'the first state')
        controller = NodeProc('redundancy_controller', domain, *sim, *extra)
        procs.append(controller)
        codes = {'simulated_plant': plant.wait(120)}
        ticks = len(lockstep_stamps(duration_s))
        wait_for(lambda: counts(path).get('/joint_command', 0) >= ticks, 30, 'every command')
        codes['redundancy_controller'] = controller.signal(signal.SIGINT)
        codes['obstacle_tracker'] = procs[1].signal(signal.SIGINT)
        codes['recorder'] = recorder.signal(signal.SIGINT)
        return codes
    finally:
        for proc in procs:
            proc.kill()


@pytest.fixture(scope='module')
def recordings(tmp_path_factory):
    out = {}
    for name, config in CONFIGS.items():
        path = tmp_path_factory.mktemp('nodes') / f'{name}.mcap'
        measure = MEASURE.get(name)
        codes = record_lockstep_run(config, path, DURATION_S, measure)
        overrides = {'redundancy_controller': {'measure': measure}} if measure else None
        out[name] = (path, codes, simulate(load_scenario(config, overrides), DURATION_S))
    return out


@pytest.mark.parametrize('name', CONFIGS)
def test_recording_of_the_nodes_is_complete_and_rosbags_reads_every_message(recordings, name):
    path, codes, _ = recordings[name]
    assert codes == dict.fromkeys(codes, 0)
    info = inspect_recording(path)
    assert info.complete
    for channel in info.channels:
        assert channel.type_name in get_types_from_msg(channel.schema_text, channel.type_name)
    decoded: dict[str, int] = {}
    with AnyReader([path]) as reader:
        for connection, _, raw in reader.messages():
            assert reader.deserialize(raw, connection.msgtype) is not None
            decoded[connection.topic] = decoded.get(connection.topic, 0) + 1
    assert decoded == {c.topic: c.message_count for c in info.channels if c.message_count}
    for topic in ('/joint_states', '/joint_command', '/obstacles', '/ee_target', '/clock'):
        assert decoded[topic] > 0, topic
    assert decoded['/redundancy_controller/telemetry'] > 0


@pytest.mark.parametrize('name', CONFIGS)
def test_report_of_the_node_run_has_the_metrics_of_the_simulator(recordings, name, tmp_path):
    path, _, sim = recordings[name]
    rebuilt = run_result_from_recording(path)
    assert rebuilt.info == sim.info and rebuilt.ticks == sim.ticks
    assert report_main([str(path), '--out', str(tmp_path), '--quiet', '--no-animation']) == 0
    written = json.loads((tmp_path / 'metrics.json').read_text())
    expected = compute_metrics(sim).as_dict()
    assert_same_metrics(written, expected)
