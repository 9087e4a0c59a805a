"""The plant's command watchdog, a controller killed and restarted mid-run, and signals.

Realtime mode, wall clock: the plant holds the arm (zero velocity; gravity compensation with
damping in torque mode) as soon as the newest command is older than ``command_timeout_s``,
says so in its log and diagnostics, and hands control back to a restarted controller.
"""

import signal

import numpy as np
import pinocchio as pin
import pytest
from system_helpers import DYNAMIC, KINEMATIC, NodeProc, Observer, system_domain

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.runtime.msgs import DiagnosticArray, DiagnosticStatus, JointState

REALTIME = ('-p', 'timing.mode:=realtime')


def _moving(msg) -> bool:
    return any(abs(v) > 1e-6 for v in msg.velocity)


def _plant_error(diagnostics, start: int) -> bool:
    return any(
        s.level == DiagnosticStatus.ERROR and 'watchdog' in s.message
        for d in diagnostics[start:]
        for s in d.status
        if 'plant' in s.name
    )


def test_plant_holds_when_the_controller_dies_and_a_restarted_one_takes_over():
    domain = system_domain()
    observer = Observer(domain)
    states = observer.record(JointState, 'joint_states')
    diagnostics = observer.record(DiagnosticArray, 'diagnostics')
    args = ('--params-file', KINEMATIC, *REALTIME)
    plant = NodeProc('simulated_plant', domain, *args, '-p', 'duration_s:=0.0')
    tracker = NodeProc('obstacle_tracker', domain, '--params-file', KINEMATIC)
    controller = NodeProc('redundancy_controller', domain, *args)
    procs = [plant, tracker, controller]
    try:
        observer.spin_until(lambda: any(map(_moving, states)), 60.0, 'the arm moving')
        controller.proc.kill()  # SIGKILL: no goodbye, the commands just stop
        controller.wait(10.0)
        start, diag_start = len(states), len(diagnostics)

        def held_for(count: int):
            held = [i for i in range(start, len(states)) if not _moving(states[i])]
            return held and len(states) - held[0] >= count and held[0]

        first_held = observer.spin_until(lambda: held_for(300), 10.0, '0.3 s held')
        hold = states[first_held:]
        assert not any(map(_moving, hold)), 'the plant moved without commands'
        q = np.array([s.position for s in hold])
        assert np.ptp(q, axis=0).max() == 0.0  # zero velocity: the arm stands still
        expected = 'watchdog: joint_command older than command_timeout_s'
        observer.spin_until(lambda: expected in plant.text, 10.0, 'the watchdog warning')
        observer.spin_until(lambda: _plant_error(diagnostics, diag_start), 5.0, 'ERROR diag')

        restarted = NodeProc('redundancy_controller', domain, *args)
        procs.append(restarted)
        resume = len(states)
        observer.spin_until(
            lambda: any(map(_moving, states[resume:])), 60.0, 'the restarted controller'
        )
        observer.spin_until(lambda: 'control resumed' in plant.text.split('older than')[-1])
        for proc in (plant, tracker, restarted):
            assert proc.signal(signal.SIGINT) == 0, proc.text
    finally:
        for proc in procs:
            proc.kill()
        observer.close()


def test_torque_watchdog_compensates_gravity_with_damping():
    # Gravity in the plane of motion of the arm, so that holding it takes torque.
    gravity = [0.0, -3.0, 0.0]
    scenario = load_scenario(DYNAMIC)
    model = scenario.plant.robot.model.copy()
    model.gravity.linear = np.array(gravity)
    q0 = np.array(scenario.plant.q0)
    G = pin.computeGeneralizedGravity(model, model.createData(), q0)
    assert np.linalg.norm(G) > 50.0  # [N m]: without compensation the arm would fall
    domain = system_domain()
    observer = Observer(domain)
    states = observer.record(JointState, 'joint_states')
    plant = NodeProc(
        'simulated_plant',
        domain,
        '--params-file',
        DYNAMIC,
        *REALTIME,
        '-p',
        f'robot.gravity_m_s2:={gravity}',
        '-p',
        'duration_s:=0.0',  # unbounded: the test stops it
    )
    try:
        observer.spin_until(
            lambda: len(states) >= 300,
            60.0,
            '0.3 s of states',
            lambda: f'{len(states)} states; plant:\n{plant.text}',
        )
        observer.spin_until(lambda: 'no command yet' in plant.text, 10.0, 'the watchdog warning')
        q = np.array([s.position for s in states])
        effort = np.array([s.effort for s in states[1:]])
        np.testing.assert_allclose(q, np.broadcast_to(q0, q.shape), rtol=0.0, atol=1e-9)
        np.testing.assert_allclose(effort, np.broadcast_to(G, effort.shape), rtol=1e-9)
        assert plant.signal(signal.SIGTERM) == 0, plant.text
    finally:
        plant.kill()
        observer.close()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_every_node_exits_zero_on_signal(sig):
    domain = system_domain()
    args = ('--params-file', KINEMATIC, *REALTIME)
    procs = [
        NodeProc('obstacle_tracker', domain, '--params-file', KINEMATIC),
        NodeProc('redundancy_controller', domain, *args),
        NodeProc('simulated_plant', domain, *args, '-p', 'duration_s:=0.0'),
    ]
    try:
        for proc in procs:
            proc.wait_line(r'\[INFO\].*(source|law|mode)', 60.0)
        for proc in procs:
            assert proc.signal(sig) == 0, proc.text
            assert 'Traceback' not in proc.text, proc.text
    finally:
        for proc in procs:
            proc.kill()
