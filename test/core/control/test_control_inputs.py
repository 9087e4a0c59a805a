"""The controller node's input decisions: wait, safe command or law, problems, control time."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from collidability_ros.core.commands.live_command import STATUS
from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.control.control_inputs import (
    CONTROL,
    SAFE,
    WAIT,
    ControlInputs,
    ControlStep,
    PeriodCounts,
    warm_up,
)
from collidability_ros.core.control.controller import RedundancyController
from collidability_ros.core.exceptions import NumericalError
from collidability_ros.core.model.obstacles import SphereObstacles

CONFIG = Path(__file__).parents[3] / 'config'
DYNAMIC = load_scenario(CONFIG / 'paper_dynamic.yaml').controller
T0 = 1_797_000_000 * 10**9  # [ns]
MS = 1_000_000  # [ns]
SPHERES = SphereObstacles([[10.0, 10.0, 10.0]], [[0.1, 0.0, 0.0]], [0.1])
NV = DYNAMIC.robot.nv


def inputs(lockstep=False, state_timeout_s=0.1, obstacle_timeout_s=0.5):
    return ControlInputs(lockstep, state_timeout_s, obstacle_timeout_s)


def with_state(x: ControlInputs, t_ns: int) -> ControlInputs:
    x.set_state(t_ns, DYNAMIC.robot.neutral(), np.zeros(NV))
    return x


def test_without_obstacles_lockstep_waits_and_realtime_answers_safe_once_warned():
    assert with_state(inputs(lockstep=True), 0).decide(0).action == WAIT
    x = with_state(inputs(), T0)
    first, second = x.decide(T0), x.decide(T0 + MS)
    assert (first.action, first.problem) == (SAFE, 'obstacles')
    assert (second.action, second.problem) == (SAFE, None)  # the same problem, not raised again
    assert x.problems == {'obstacles': 'no obstacles yet'}
    x.set_obstacles((T0, SPHERES))
    assert x.problems == {} and x.decide(T0 + 2 * MS).action == CONTROL


def test_a_malformed_obstacle_state_keeps_the_lockstep_answer_safe():
    x = with_state(inputs(lockstep=True), 0)
    x.problems['obstacles'] = 'malformed obstacles: ...'
    x.set_obstacles(None)
    assert x.decide(0).action == SAFE


def test_obstacles_older_than_their_timeout_at_the_control_time_are_stale():
    x = with_state(inputs(obstacle_timeout_s=0.5), T0)
    x.set_obstacles((T0, SPHERES))
    assert x.decide(T0 + 500 * MS).action == CONTROL  # exactly the timeout: still fresh
    stale = x.decide(T0 + 600 * MS)
    assert (stale.action, stale.problem) == (SAFE, 'obstacles_stale')
    assert x.problems['obstacles_stale'] == (
        'stale obstacles: 0.600 s old at the control time (obstacle_timeout_s 0.5)'
    )
    x.set_obstacles((T0 + 600 * MS, SPHERES))
    assert x.decide(T0 + 600 * MS).action == CONTROL and x.problems == {}


def test_a_joint_state_problem_answers_safe_even_with_fresh_obstacles():
    x = with_state(inputs(state_timeout_s=0.1), T0)
    x.set_obstacles((T0, SPHERES))
    assert x.check_state_age(T0 + 100 * MS) is False  # exactly the timeout: fresh
    assert x.check_state_age(T0 + 101 * MS) is True
    assert x.problems['joint_states_stale'].startswith('stale joint_states: 0.101 s old')
    assert x.decide(T0).action == SAFE
    assert x.check_state_age(T0) is False and x.decide(T0).action == CONTROL


def test_realtime_control_time_starts_at_the_first_state_acted_on():
    x = with_state(inputs(), T0 + 7 * MS)
    x.set_obstacles((T0 + 5 * MS, SPHERES))
    first = x.decide(T0 + 7 * MS)
    assert x.epoch_ns == T0 + 7 * MS and first.t_s == 0.0
    assert first.obstacles.stamp_s == pytest.approx(-0.002)  # obstacles on the control clock
    later = x.decide(T0 + 27 * MS)
    assert later.t_s == pytest.approx(0.020) and later.obstacles is first.obstacles  # reused
    np.testing.assert_array_equal(first.obstacles.p_WO, SPHERES.p_WO)


def test_lockstep_control_time_is_the_stamp():
    x = with_state(inputs(lockstep=True), 30 * MS)
    x.set_obstacles((20 * MS, SPHERES))
    decision = x.decide(30 * MS)
    assert decision.t_s == pytest.approx(0.030)
    assert decision.obstacles.stamp_s == pytest.approx(0.020)


def test_safe_command_is_zero_velocity_or_the_controllers_gravity_compensation():
    kinematic = load_scenario(CONFIG / 'paper_kinematic.yaml').controller
    controller = RedundancyController(kinematic.robot, kinematic.controller)
    np.testing.assert_array_equal(inputs().safe_command(controller), np.zeros(NV))  # no state
    dynamic = RedundancyController(DYNAMIC.robot, DYNAMIC.controller)
    assert inputs().safe_command(dynamic) is None  # no state to compensate gravity at
    x = inputs()
    q, v = DYNAMIC.robot.neutral(), np.full(NV, 0.1)
    x.set_state(T0, q, v)
    np.testing.assert_array_equal(x.safe_command(dynamic), dynamic.safe_command(q, v))


def test_a_failed_law_step_is_a_problem_until_a_step_succeeds():
    controller = RedundancyController(DYNAMIC.robot, DYNAMIC.controller)
    x = inputs()
    x.set_state(T0, np.full(NV, np.nan), np.zeros(NV))
    x.set_obstacles((T0, SPHERES))
    decision = x.decide(T0)
    assert x.control(controller, decision) is None
    assert x.problems['control'].startswith('control step failed: ')
    with_state(x, T0 + MS)
    step = x.control(controller, x.decide(T0 + MS))
    assert isinstance(step, ControlStep) and step.step_us > 0.0 and 'control' not in x.problems
    assert step.out.command.shape == (NV,)


def test_status_names_the_problems_first_then_saturation_then_progress():
    x = inputs()
    assert x.status(0) == ('OK', 'waiting for joint_states')
    with_state(x, T0)
    assert x.status(0) == ('OK', 'tracking')
    assert x.status(3) == ('WARN', 'saturating: task or null-space motion scaled')
    x.problems.update(a='one', b='two')
    assert x.status(3) == ('ERROR', 'one; two')


NO_SAFETY = {'safety_slowed': 0, 'safety_halted': 0}


def output(task_scale=1.0, null_scale=1.0, saturated=(), safety=None):
    """The fields of a ControllerOutput that a step's counts and status read."""
    return SimpleNamespace(
        task_scale=task_scale, null_scale=null_scale, saturated_joints=saturated, safety=safety
    )


def test_the_safety_filters_codes_rank_by_severity_and_are_counted():
    slowed = SimpleNamespace(
        status=STATUS['DECELERATE_FOR_COLLISION'], changed=True, infeasible=False
    )
    halted = SimpleNamespace(status=STATUS['HALT_FOR_COLLISION'], changed=True, infeasible=True)
    scaled_and_slowed = ControlStep(output(task_scale=0.5, safety=slowed), 1.0)
    assert scaled_and_slowed.status_code(False) == STATUS['DECELERATE_FOR_COLLISION']
    assert scaled_and_slowed.status_code(True) == STATUS['STALE_COMMAND']
    assert (
        ControlStep(output(safety=halted), 1.0).status_code(True) == STATUS['HALT_FOR_COLLISION']
    )
    counts = PeriodCounts()
    for safety in (slowed, halted, None):
        counts.stepped(ControlStep(output(safety=safety), 1.0))
    taken = counts.take()
    assert (taken['steps'], taken['safety_slowed'], taken['safety_halted']) == (3, 2, 1)


def test_a_steps_status_is_the_most_severe_of_its_conditions():
    assert ControlStep(output(), 1.0).status_code(False) == STATUS['NO_WARNING']
    assert ControlStep(output(saturated=(2,)), 1.0).status_code(False) == STATUS['JOINT_BOUND']
    scaled = ControlStep(output(task_scale=0.5, saturated=(2,)), 1.0)
    assert scaled.scaled and scaled.status_code(False) == STATUS['TASK_SCALED']
    assert scaled.status_code(True) == STATUS['STALE_COMMAND']
    null_only = ControlStep(output(null_scale=0.5), 1.0)
    assert null_only.scaled and null_only.status_code(False) == STATUS['NO_WARNING']


def test_period_counts_restart_at_each_take():
    counts = PeriodCounts()
    counts.stepped(ControlStep(output(), 40.0))
    counts.stepped(ControlStep(output(null_scale=0.9), 25.0))
    counts.safe()
    assert counts.take() == {'steps': 2, 'safe': 1, 'scaled': 1, 'step_us_max': 40.0, **NO_SAFETY}
    assert counts.take() == {'steps': 0, 'safe': 0, 'scaled': 0, 'step_us_max': 0.0, **NO_SAFETY}


def test_warm_up_leaves_the_controller_as_new():
    warmed = RedundancyController(DYNAMIC.robot, DYNAMIC.controller)
    assert warm_up(warmed) is None
    fresh = RedundancyController(DYNAMIC.robot, DYNAMIC.controller)
    q, v = DYNAMIC.robot.neutral() + 0.1, np.full(NV, 0.2)
    for t_s in (0.0, 0.001):  # the first steps: no memory of the probe (gdot, trajectory)
        a, b = warmed.step(t_s, q, v, SPHERES), fresh.step(t_s, q, v, SPHERES)
        np.testing.assert_array_equal(a.command, b.command)


def test_a_failed_warm_up_is_returned_and_the_controller_still_reset():
    calls = []

    def step(*args):
        raise NumericalError('singular probe')

    stub = SimpleNamespace(robot=DYNAMIC.robot, step=step, reset=lambda: calls.append('reset'))
    assert isinstance(warm_up(stub), NumericalError) and calls == ['reset']


def test_the_counts_belong_to_the_inputs_and_start_at_zero():
    assert inputs().counts.take() == {
        'steps': 0,
        'safe': 0,
        'scaled': 0,
        'step_us_max': 0.0,
        **NO_SAFETY,
    }
