"""The realtime plant's timing: answers are integrated at once, late ones are missed and timed.

A command is used the moment it answers the newest state; a late one is counted as a missed
period and in the latency statistics, never left out.

The test process plays the controller over DDS: it answers ``joint_states`` with velocity
commands stamped with the stamp they answer, either at once or only after the next state.
"""

import signal

import numpy as np
from system_helpers import KINEMATIC, NodeProc, Observer, system_domain

from collidability_ros.messages import conversions as conv
from collidability_ros.runtime.msgs import DiagnosticArray, JointState

RATE_HZ = 200.0
PLANT_ARGS = (
    '--params-file',
    KINEMATIC,
    '-p',
    'timing.mode:=realtime',
    '-p',
    f'rate_hz:={RATE_HZ}',
    '-p',
    f'joint_state_rate_hz:={RATE_HZ}',
    '-p',
    'duration_s:=0.0',  # until stopped
    '-p',
    'command_timeout_s:=1.0',  # a hiccup of the test process must not look like a dead controller
)
VELOCITY = [0.2, -0.1, 0.05, 0.0]  # [rad/s], within the plant's bounds
JOINTS = ('joint1', 'joint2', 'joint3', 'joint4')


def _plant_values(msg: DiagnosticArray) -> dict[str, str] | None:
    for status in msg.status:
        if status.name.endswith(': plant'):
            return {kv.key: kv.value for kv in status.values}
    return None


def _run(answer_late: bool):
    """Run the plant against an answering test process; its states and diagnostics."""
    domain = system_domain()
    observer = Observer(domain)
    states = observer.record(JointState, 'joint_states')
    diagnostics = observer.record(DiagnosticArray, 'diagnostics')
    commands = observer.publisher(JointState, 'joint_command', 100)
    order = conv.JointOrder(JOINTS)
    unanswered: list[int] = []

    def answer(msg: JointState) -> None:
        unanswered.append(conv.stamp_ns(msg.header.stamp))
        keep = 1 if answer_late else 0  # late: answer a state only once the next one is in
        while len(unanswered) > keep:
            command = conv.command_msg(order, unanswered.pop(0), np.array(VELOCITY), 'kinematic')
            commands.publish(command)

    observer.node.create_subscription(JointState, 'joint_states', answer, 100)
    plant = NodeProc('simulated_plant', domain, *PLANT_ARGS)
    try:
        # Three diagnostics windows after the first state that moves: whole windows of answers.
        observer.spin_until(lambda: any(any(s.velocity) for s in states), 60.0, 'the arm moving')
        moving = next(i for i, s in enumerate(states) if any(s.velocity))
        first = len(diagnostics)
        observer.spin_until(lambda: len(diagnostics) >= first + 3, 10.0, 'three windows')
        assert plant.signal(signal.SIGINT) == 0, plant.text
    finally:
        plant.kill()
        observer.close()
    windows = [v for v in map(_plant_values, diagnostics[first + 1 :]) if v is not None]
    return states[moving:], windows


def test_answered_states_are_integrated_with_their_command():
    states, windows = _run(answer_late=False)
    v = np.array([s.velocity for s in states])
    np.testing.assert_allclose(v, np.broadcast_to(VELOCITY, v.shape), rtol=0.0, atol=1e-12)
    dq = np.diff([s.position for s in states], axis=0)  # one state period apart
    np.testing.assert_allclose(dq, np.broadcast_to(VELOCITY, dq.shape) / RATE_HZ, atol=1e-12)
    for w in windows:
        assert int(w['window_watchdog_ticks']) == 0, w
        assert w['window_latency_histogram_10us'], w


def test_late_answers_are_missed_periods_and_are_timed():
    states, windows = _run(answer_late=True)
    # Late but fresh (well within command_timeout_s): the tick integrates the newest command.
    v = np.array([s.velocity for s in states])
    np.testing.assert_allclose(v, np.broadcast_to(VELOCITY, v.shape), rtol=0.0, atol=1e-12)
    period_us = 1e6 / RATE_HZ
    for w in windows:
        assert int(w['window_watchdog_ticks']) == 0, w
        assert int(w['window_missed_periods']) == int(w['window_ticks']) > 0, w
        # Every answer comes after the next state: at least about one period late, and counted.
        assert float(w['window_latency_p50_us']) >= 0.9 * period_us, w
        assert w['window_latency_histogram_10us'], w
