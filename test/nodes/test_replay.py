"""``replay`` over real Cyclone DDS: a recording replayed into the recorder comes back whole.

The source is a ``collidability_sim`` recording (lockstep timing, log time = simulated time);
the replay publishes its topics and ``/clock`` from it; a recorder process records what arrives.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys

from node_helpers import CONFIG, REPO, counts, recorder, wait_for
import pytest

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.recording import deserialize, read_recording
from collidability_ros.recording.schemas import jazzy_typestore
from collidability_ros.recording.sim_bag import record_simulation

TS = jazzy_typestore()
DURATION_S = 0.4


@pytest.fixture(scope='module')
def sim_recording(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp('replay') / 'sim.mcap'
    record_simulation(load_scenario(CONFIG), path, duration_s=DURATION_S)
    return path


def _canonical(record) -> bytes:
    """CDR bytes after a decode/encode round trip (DDS may pad the payload to 4 bytes)."""
    return bytes(TS.serialize_cdr(deserialize(record), record.type_name))


def _replay(procs, domain, *args):
    cmd = [sys.executable, '-m', 'collidability_ros.nodes.replay', *args, '--wait-subscribers']
    return procs(cmd, domain)


def _recorded(path, topics):
    return {t: [r for r in read_recording(path, topics=[t])] for t in topics}


@pytest.mark.parametrize('rate', [1.0, 2.0])
def test_replay_publishes_the_recorded_messages_and_clock_with_their_timing(
    procs, domain, tmp_path, sim_recording, rate
):
    out = tmp_path / 'replayed.mcap'
    topics = "topics:=['joint_states', 'obstacles', '/clock']"
    rec = recorder(procs, domain, out, topics)
    rec.wait_line(lambda line: 'recording' in line)
    rep = _replay(procs, domain, str(sim_recording), '--topics', 'joint_states', 'obstacles')
    rep.wait_line(lambda line: 'published' in line, timeout=60)
    assert rep.proc.wait(timeout=30) == 0, ''.join(rep.output)
    original = _recorded(sim_recording, ['/joint_states', '/obstacles'])
    wait_for(
        lambda: all(counts(out).get(t, 0) == len(v) for t, v in original.items()),
        what='every replayed message',
    )
    assert rec.signal(signal.SIGINT) == 0
    replayed = _recorded(out, ['/joint_states', '/obstacles', '/clock'])
    for topic, records in original.items():
        assert [_canonical(r) for r in replayed[topic]] == [_canonical(r) for r in records]
    # /clock: the recording's log times, in order, each once.
    clock = [deserialize(r).clock for r in replayed['/clock']]
    clock_ns = [c.sec * 10**9 + c.nanosec for c in clock]
    expected = sorted({r.log_time_ns for rs in original.values() for r in rs})
    assert clock_ns == expected
    # Timing: the replayed joint states span the recorded span divided by the rate (wall).
    wall = [r.log_time_ns for r in replayed['/joint_states']]
    span_s = (wall[-1] - wall[0]) * 1e-9
    assert DURATION_S / rate * 0.9 <= span_s <= DURATION_S / rate + 0.25


def test_start_offset_and_topic_selection(procs, domain, tmp_path, sim_recording):
    out = tmp_path / 'offset.mcap'
    rec = recorder(procs, domain, out, "topics:=['joint_states', 'joint_command']")
    rec.wait_line(lambda line: 'recording' in line)
    args = [str(sim_recording), '--topics', 'joint_states', '--start-offset', '0.25']
    rep = _replay(procs, domain, *args, '--rate', '4')
    assert rep.proc.wait(timeout=60) == 0, ''.join(rep.output)
    original = [
        r for r in read_recording(sim_recording, topics=['/joint_states']) if r.log_time_ns >= 25e7
    ]
    wait_for(lambda: counts(out).get('/joint_states', 0) == len(original), what='joint states')
    assert rec.signal(signal.SIGINT) == 0
    got = list(read_recording(out, topics=['/joint_states']))
    assert [_canonical(r) for r in got] == [_canonical(r) for r in original]
    assert counts(out).get('/joint_command', 0) == 0


def test_bad_file_and_unknown_topic_exit_2_with_one_line(tmp_path, sim_recording):
    bad = tmp_path / 'bad.mcap'
    bad.write_text('nope')
    for args in ([str(bad)], [str(sim_recording), '--topics', 'no_such_topic']):
        proc = subprocess.run(
            [sys.executable, '-m', 'collidability_ros.nodes.replay', *args],
            capture_output=True,
            text=True,
            timeout=60,
            cwd=REPO,
        )
        assert proc.returncode == 2
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and lines[0].startswith('replay: error: '), proc.stderr
        assert 'Traceback' not in proc.stderr


def test_truncated_recording_replays_its_readable_part_with_a_warning(tmp_path, domain):
    full = tmp_path / 'full.mcap'
    record_simulation(load_scenario(CONFIG), full, duration_s=0.3, flush_interval_s=0.02)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    proc = subprocess.run(
        [sys.executable, '-m', 'collidability_ros.nodes.replay', str(cut), '--rate', '10'],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, 'ROS_DOMAIN_ID': str(domain)},
    )
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout + proc.stderr
    assert 'recording incomplete' in text and 'recovered' in text


def _commands(path) -> dict[int, list[float]]:
    """The answer to each joint state: the first command with its stamp.

    A controller stopped by SIGINT then publishes its zero command with the last stamp, which
    answers no state.
    """
    out = {}
    for record in read_recording(path, topics=['/joint_command']):
        msg = deserialize(record)
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        out.setdefault(stamp, list(msg.velocity))
    return out


def test_recorded_trajectory_replayed_into_a_fresh_controller_gives_the_same_commands(
    procs, domain, tmp_path, sim_recording
):
    from system_helpers import NodeProc

    out = tmp_path / 'controller.mcap'
    topics = "topics:=['joint_command', 'ee_target', 'redundancy_controller/telemetry']"
    rec = recorder(procs, domain, out, topics, 'use_sim_time:=true')
    rec.wait_line(lambda line: 'recording' in line)
    controller = NodeProc(
        'redundancy_controller', domain, '--params-file', CONFIG, '-p', 'use_sim_time:=true'
    )
    try:
        controller.wait_line('lockstep at')
        args = [str(sim_recording), '--topics', 'joint_states', 'obstacles', '--lockstep']
        rep = _replay(procs, domain, *args)
        line = rep.wait_line(lambda text: 'published' in text, timeout=120)
        assert '0 lockstep timeouts' in line
        assert rep.proc.wait(timeout=30) == 0
        original = _commands(sim_recording)
        wait_for(lambda: counts(out).get('/joint_command', 0) >= len(original), what='commands')
        assert controller.signal(signal.SIGINT) == 0
    finally:
        controller.kill()
    assert rec.signal(signal.SIGINT) == 0
    replayed = _commands(out)
    assert sorted(replayed) == sorted(original)
    for stamp, command in original.items():
        assert replayed[stamp] == pytest.approx(command, rel=0, abs=1e-9), stamp


def test_loop_replays_again_until_sigint(procs, domain, tmp_path, sim_recording):
    out = tmp_path / 'loop.mcap'
    rec = recorder(procs, domain, out, "topics:=['joint_states']")
    rec.wait_line(lambda line: 'recording' in line)
    n = len(list(read_recording(sim_recording, topics=['/joint_states'])))
    args = [str(sim_recording), '--topics', 'joint_states', '--rate', '4', '--loop']
    rep = _replay(procs, domain, *args)
    wait_for(lambda: counts(out).get('/joint_states', 0) >= 2 * n + 1, 60, 'a second pass')
    assert rep.signal(signal.SIGINT) == 0, ''.join(rep.output)
    assert rec.signal(signal.SIGINT) == 0
    stamps = [deserialize(r).header.stamp for r in read_recording(out, topics=['/joint_states'])]
    ns = [s.sec * 10**9 + s.nanosec for s in stamps]
    assert ns[:n] == ns[n : 2 * n]  # the second pass starts again at the beginning
