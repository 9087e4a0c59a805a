"""The plant as its node drives it: tick arithmetic, the safe command, clip warnings."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.simulation.plant_ticks import PlantTicks

CONFIG = Path(__file__).parents[3] / 'config'
TORQUE = load_scenario(CONFIG / 'paper_dynamic.yaml').plant  # 1 kHz plant and states
VELOCITY = load_scenario(CONFIG / 'paper_kinematic.yaml').plant  # limit 3 rad/s per joint


@pytest.mark.parametrize(('state_rate_hz', 'steps'), [(1000.0, 1), (250.0, 4), (100.0, 10)])
def test_a_tick_is_a_whole_number_of_plant_periods(state_rate_hz, steps):
    ticks = PlantTicks(replace(TORQUE, joint_state_rate_hz=state_rate_hz, duration_s=0.0))
    assert ticks.tick_ns == steps * 1_000_000  # 1 ms plant period
    assert ticks.ticks is None and not ticks.finished
    for k in range(3):
        assert ticks.t_ns == k * ticks.tick_ns
        ticks.advance(ticks.safe_command())
    assert ticks.plant.state.t == pytest.approx(3 * steps * 1e-3)


def test_a_bounded_run_has_the_tick_at_zero_and_the_one_at_its_duration():
    ticks = PlantTicks(replace(TORQUE, joint_state_rate_hz=250.0, duration_s=0.02))
    assert ticks.ticks == 6  # 0, 4, ..., 20 ms
    for _ in range(5):
        ticks.advance(ticks.safe_command())
        assert not ticks.finished
    ticks.advance(ticks.safe_command())
    assert ticks.finished and ticks.t_ns == 24_000_000


def test_velocity_safe_command_is_zero_and_holds_the_arm():
    ticks = PlantTicks(VELOCITY)
    q0 = ticks.plant.state.q.copy()
    np.testing.assert_array_equal(ticks.safe_command(), np.zeros(VELOCITY.robot.nv))
    assert ticks.advance(ticks.safe_command()) == []
    np.testing.assert_array_equal(ticks.plant.state.q, q0)


def test_torque_safe_command_is_gravity_minus_damping_within_the_bound():
    v0 = np.array([0.3, -0.2, 0.1, 0.0])  # [rad/s]
    ticks = PlantTicks(replace(TORQUE, v0=v0))
    model = ticks.plant.model
    g = pin.computeGeneralizedGravity(model, model.createData(), TORQUE.q0)
    expected = g - TORQUE.safe_damping_nm_s_per_rad * v0
    assert np.all(np.abs(expected) < 300.0)  # within the paper arm's torque bound
    np.testing.assert_allclose(ticks.safe_command(), expected, rtol=1e-12, atol=1e-12)


def test_a_command_over_the_bound_warns_once_per_step_with_its_excess():
    ticks = PlantTicks(replace(VELOCITY, joint_state_rate_hz=250.0))  # 4 steps a tick
    command = np.array([6.0, 0.0, 0.0, 0.0])  # twice the 3 rad/s bound: 100 % over it
    warnings = ticks.advance(command)
    assert len(warnings) == 4 and len(set(warnings)) == 1
    assert 'velocity to its bound (velocity_limit_rad_s), 100 % over it' in warnings[0]
    assert ticks.advance(np.array([3.0, 0.0, 0.0, 0.0])) == []  # at the bound: not a clip
