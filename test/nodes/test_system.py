"""``collidability_system``: the nodes composed in one process, on one executor, over DDS.

A lockstep run per paper file (tracker, controller, plant; the kinematic one with the recorder
too and a remap aimed at the controller alone) is recorded by an observer in the test process
and compared with the in-process simulator (``simulate()``, 1e-9 at every tick), as
test_lockstep.py does for separate processes. A realtime run (no timing assertion) must answer
the plant's states. The command-line rules of a process holding several nodes
(docs.ros.org/en/jazzy/How-To-Guides/Node-arguments.html, "Passing remapping arguments to
specific nodes"): an unprefixed rule reaches every node, a ``node:`` prefixed one that node only.
"""

from __future__ import annotations

from dataclasses import dataclass
import re
import signal

import numpy as np
import pytest
from system_helpers import (
    DYNAMIC,
    KINEMATIC,
    NodeProc,
    Observer,
    lockstep_stamps,
    stamp_ns,
    system_domain,
)

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.simulation.simulator import simulate
from collidability_ros.recording import inspect_recording, read_recording
from collidability_ros.runtime.msgs import JointState, MarkerArray, PointStamped

DURATION_S = 1.0
#: Lockstep: the plant is the clock; the other nodes follow /clock (node-prefixed rules).
SIM_TIME = (
    '-p',
    'obstacle_tracker:use_sim_time:=true',
    '-p',
    'redundancy_controller:use_sim_time:=true',
    '-p',
    'recorder:use_sim_time:=true',
)
#: A topic remap aimed at the controller only: its ee_target moves, nobody else's topics do.
REMAPPED_TARGET = '/composed/ee_target'


@dataclass
class ComposedRun:
    """What one composed run produced."""

    states: dict  # stamp [ns] -> JointState
    commands: dict  # stamp [ns] -> JointState
    targets: dict  # stamp [ns] -> PointStamped, on REMAPPED_TARGET
    plain_targets: list  # on /ee_target (nobody publishes there after the remap)
    last_command: object  # the last joint_command received (the controller's last words)
    exit_code: int
    output: str


def run_composed(nodes: tuple[str, ...], *ros_args: str, ticks: int = 0) -> ComposedRun:
    """``collidability_system --ros-args ROS_ARGS -- NODES``; record until it has exited.

    Then wait for a first command, or with ``ticks`` (a lockstep run) for that many stamps of
    states, commands and remapped targets.

    ``--`` ends the ROS arguments (rcl): the node names after it are user arguments.
    """
    domain = system_domain()
    observer = Observer(domain)
    states = observer.record(JointState, 'joint_states')
    commands = observer.record(JointState, 'joint_command')
    targets = observer.record(PointStamped, REMAPPED_TARGET)
    plain = observer.record(PointStamped, 'ee_target')
    system = NodeProc('collidability_system', domain, *ros_args, '--', *nodes)
    try:
        observer.spin_until(lambda: system.proc.poll() is not None, 180.0, 'the run to end')
        if ticks:
            observer.spin_until_stamps(['joint_states', 'joint_command', REMAPPED_TARGET], ticks)
        else:
            observer.spin_until_stamps(['joint_command'], 1)
        code = system.wait()
    finally:
        system.kill()
        observer.close()
    first: dict[int, JointState] = {}  # the answer; a zero velocity may follow at the end
    for msg in commands:
        first.setdefault(stamp_ns(msg.header.stamp), msg)
    return ComposedRun(
        {stamp_ns(m.header.stamp): m for m in states},
        first,
        {stamp_ns(m.header.stamp): m for m in targets},
        list(plain),
        commands[-1] if commands else None,
        code,
        system.text,
    )


@pytest.fixture(scope='module')
def lockstep_runs(tmp_path_factory):
    """A composed lockstep run per paper file (the kinematic one recorded), the simulator's."""
    out = {}
    files = {'kinematic': KINEMATIC, 'dynamic': DYNAMIC, 'kinematic_intra': KINEMATIC}
    for name, path in files.items():
        nodes = ('obstacle_tracker', 'redundancy_controller', 'simulated_plant')
        bag, extra = None, ()
        if name.startswith('kinematic'):
            bag = tmp_path_factory.mktemp('composed') / 'run.mcap'
            nodes = ('simulated_plant', 'recorder', *nodes[:2])  # any order: built in one
            extra = ('-p', f'recorder:output_path:={bag}')
        if name.endswith('intra'):
            nodes = (*nodes, '--intra-process')
        run = run_composed(
            nodes,
            '--params-file',
            str(path),
            *SIM_TIME,
            '-p',
            f'simulated_plant:duration_s:={DURATION_S}',
            '-r',
            f'redundancy_controller:ee_target:={REMAPPED_TARGET}',
            *extra,
            ticks=len(lockstep_stamps(DURATION_S)),
        )
        scenario = load_scenario(path)
        out[name] = (run, scenario, simulate(scenario, DURATION_S), bag)
    return out


@pytest.mark.parametrize('name', ['kinematic', 'dynamic', 'kinematic_intra'])
def test_composed_lockstep_exits_zero_and_answers_every_tick(lockstep_runs, name):
    run, _, result, _ = lockstep_runs[name]
    assert run.exit_code == 0, run.output
    ticks = [round(t * 1e9) for t in result.t_s]
    assert ticks == lockstep_stamps(DURATION_S)
    assert sorted(run.states) == ticks
    assert sorted(run.commands) == ticks
    assert f'finished: {len(ticks)} ticks' in run.output


@pytest.mark.parametrize('name', ['kinematic', 'dynamic', 'kinematic_intra'])
def test_composed_lockstep_equals_the_in_process_simulator(lockstep_runs, name):
    run, _, result, _ = lockstep_runs[name]
    stamps = sorted(run.states)
    q = np.array([run.states[t].position for t in stamps])
    v = np.array([run.states[t].velocity for t in stamps])
    command = np.array([run.commands[t].velocity or run.commands[t].effort for t in stamps])
    np.testing.assert_allclose(q, result.q, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(v, result.qdot, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(command, result.command, rtol=0.0, atol=1e-9)


def test_the_finished_composed_run_leaves_a_velocity_interface_at_zero(lockstep_runs):
    """As run_nodes.sh's SIGINT to the controller does: its last words, zero velocity."""
    run, _, _, _ = lockstep_runs['kinematic']
    assert stamp_ns(run.last_command.header.stamp) == lockstep_stamps(DURATION_S)[-1]
    assert list(run.last_command.velocity) == [0.0] * len(run.last_command.name)


@pytest.mark.parametrize('name', ['kinematic', 'dynamic', 'kinematic_intra'])
def test_a_node_prefixed_remap_moves_that_nodes_topic_only(lockstep_runs, name):
    run, _, _, _ = lockstep_runs[name]
    assert sorted(run.targets) == lockstep_stamps(DURATION_S)
    assert run.plain_targets == []
    # the plant's and the controller's other topics kept their names: the run closed its loop
    assert run.commands


@pytest.mark.parametrize('name', ['kinematic', 'kinematic_intra'])
def test_the_composed_recorder_sees_every_state_and_command(lockstep_runs, name):
    run, _, _, bag = lockstep_runs[name]
    stamps: dict[str, set[int]] = {'/joint_states': set(), '/joint_command': set()}
    counts = dict.fromkeys(stamps, 0)
    for record in read_recording(bag, topics=stamps):
        stamps[record.topic].add(record.publish_time_ns)
        counts[record.topic] += 1
    # publish_time is the header stamp (the receive time for the stamp 0 of the first tick)
    for topic in stamps:
        assert stamps[topic] >= set(lockstep_stamps(DURATION_S)[1:]), topic
    # every message the observer saw over DDS is in the file (re-publications included)
    assert counts['/joint_states'] >= len(run.states)
    assert counts['/joint_command'] >= len(run.commands)
    assert re.search(r'wrote \d+ messages', run.output)


def test_composed_realtime_run_answers_the_plants_states():
    run = run_composed(
        ('obstacle_tracker', 'redundancy_controller', 'simulated_plant'),
        '--params-file',
        str(KINEMATIC),
        '-p',
        'simulated_plant:timing.mode:=realtime',
        '-p',
        'redundancy_controller:timing.mode:=realtime',
        '-p',
        'redundancy_controller:timing.trigger:=joint_states',
        '-p',
        'simulated_plant:duration_s:=1.0',
    )
    assert run.exit_code == 0, run.output
    assert 'realtime' in run.output and 'finished:' in run.output
    answered = set(run.commands) & set(run.states)
    assert answered, run.output
    # a command carries the stamp of the state it answers (the observer may have joined after
    # the first few states were sent)
    assert len(answered) >= 0.9 * len(run.commands), (len(answered), len(run.commands))


def test_an_unprefixed_rule_reaches_every_node():
    """``-p use_sim_time:=true`` reaches the lockstep plant too, which refuses it (exit 2)."""
    domain = system_domain()
    system = NodeProc(
        'collidability_system',
        domain,
        '--params-file',
        str(KINEMATIC),
        '-p',
        'use_sim_time:=true',
        '--',
        'obstacle_tracker',
        'simulated_plant',
    )
    try:
        assert system.wait(120.0) == 2, system.text
    finally:
        system.kill()
    assert 'simulated_plant.use_sim_time' in system.text


def test_a_namespace_rule_moves_every_node_and_a_prefixed_one_only_its_node(tmp_path):
    """Namespaces as rcl applies them to the nodes of one process.

    ``-r __ns:=/arm`` puts the three nodes in /arm (their sections written ``/**/node``, as
    rcl matches parameters by the fully qualified name); ``obstacle_tracker:__ns:=/world``
    before it moves the tracker alone (the first matching rule wins, rcl_remap.c).
    """
    text = KINEMATIC.read_text()
    for node in ('obstacle_tracker', 'redundancy_controller', 'simulated_plant'):
        text = re.sub(rf'^{node}:', f'/**/{node}:', text, flags=re.MULTILINE)
    params = tmp_path / 'any_namespace.yaml'
    params.write_text(text)
    nodes = ('obstacle_tracker', 'redundancy_controller', 'simulated_plant')
    ticks = lockstep_stamps(0.1)
    domain = system_domain()
    observer = Observer(domain)
    states = observer.record(JointState, '/arm/joint_states')
    commands = observer.record(JointState, '/arm/joint_command')
    root_states = observer.record(JointState, '/joint_states')
    args = ('--params-file', str(params), *SIM_TIME, '-p', 'simulated_plant:duration_s:=0.1')
    system = NodeProc('collidability_system', domain, *args, '-r', '__ns:=/arm', '--', *nodes)
    try:
        observer.spin_until(lambda: system.proc.poll() is not None, 180.0, 'the run to end')
        observer.spin_until_stamps(['/arm/joint_states', '/arm/joint_command'], len(ticks))
        assert system.wait() == 0, system.text
    finally:
        system.kill()
        observer.close()
    assert {stamp_ns(m.header.stamp) for m in states} >= set(ticks) and not root_states
    assert {stamp_ns(m.header.stamp) for m in commands} >= set(ticks)
    # A prefixed rule moves the tracker alone: its obstacles go to /world, none to /arm.
    domain = system_domain()
    observer = Observer(domain)
    moved = observer.record(MarkerArray, '/world/obstacles')
    stayed = observer.record(MarkerArray, '/arm/obstacles')
    # rcl applies the first matching rule: the prefixed one goes first.
    rules = ('-r', 'obstacle_tracker:__ns:=/world', '-r', '__ns:=/arm')
    system = NodeProc(
        'collidability_system', domain, '--params-file', str(params), *rules, '--', nodes[0]
    )
    try:
        observer.spin_until(lambda: len(moved) >= 3, 60.0, 'obstacles on /world/obstacles')
        assert system.signal(signal.SIGINT) == 0, system.text
    finally:
        system.kill()
        observer.close()
    assert not stayed


def test_an_unknown_node_name_exits_2_naming_it():
    system = NodeProc('collidability_system', system_domain(), '--', 'obstacle_trackerr')
    try:
        assert system.wait(60.0) == 2, system.text
    finally:
        system.kill()
    assert "'obstacle_trackerr'" in system.text and 'redundancy_controller' in system.text
    assert 'Traceback' not in system.text


def test_intra_process_delivery_gives_the_same_run_bit_for_bit(lockstep_runs):
    """Handing the message objects over changes no number: states and commands are equal."""
    over_dds, intra = lockstep_runs['kinematic'][0], lockstep_runs['kinematic_intra'][0]
    assert sorted(intra.states) == sorted(over_dds.states)
    for t_ns, msg in over_dds.states.items():
        assert list(intra.states[t_ns].position) == list(msg.position)
        assert list(intra.states[t_ns].velocity) == list(msg.velocity)
    for t_ns, msg in over_dds.commands.items():
        assert list(intra.commands[t_ns].velocity) == list(msg.velocity)


def test_intra_process_is_refused_on_rclpy_by_name():
    """The option is the DDS runtime's: under COLLIDABILITY_RUNTIME=rclpy it is an error."""
    pytest.importorskip('rclpy', reason='needs rclpy, from a ROS 2 Jazzy install (not on PyPI)')
    system = NodeProc(
        'collidability_system',
        system_domain(),
        '--',
        '--intra-process',
        env={'COLLIDABILITY_RUNTIME': 'rclpy'},
    )
    try:
        assert system.wait(60.0) == 2, system.text
    finally:
        system.kill()
    assert '--intra-process' in system.text


def test_sigint_ends_a_composed_recording_with_a_finished_file_holding_every_message(tmp_path):
    """SIGINT ends the loop only: the recorder takes what is queued, then finishes the file."""
    bag = tmp_path / 'realtime.mcap'
    domain = system_domain()
    observer = Observer(domain)
    states = observer.record(JointState, 'joint_states')
    system = NodeProc(
        'collidability_system',
        domain,
        '--params-file',
        str(KINEMATIC),
        '-p',
        'simulated_plant:timing.mode:=realtime',
        '-p',
        'redundancy_controller:timing.mode:=realtime',
        '-p',
        'redundancy_controller:timing.trigger:=joint_states',
        '-p',
        f'recorder:output_path:={bag}',
        '--',
        'recorder',
        'obstacle_tracker',
        'redundancy_controller',
        'simulated_plant',
    )
    try:
        observer.spin_until(lambda: len(states) >= 200, 120.0, '200 states')
        system.proc.send_signal(signal.SIGINT)
        observer.spin_until(lambda: system.proc.poll() is not None, 60.0, 'the exit')
        code = system.wait()
    finally:
        system.kill()
        observer.close()
    assert code == 0, system.text
    assert re.search(r'wrote \d+ messages', system.text), system.text
    info = inspect_recording(bag)
    assert info.recovery is None  # summary and indexes written: a finished file
    counts = {c.topic: c.message_count for c in info.channels}
    assert counts['/joint_states'] >= len(states), (counts, len(states))
