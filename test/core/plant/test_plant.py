"""Tests of collidability_ros.core.plant.plant: dynamics identities, energy, bounds, wrenches.

Measured on the paper arm, 10 random states, v0 ~ N(0, 1) rad/s, 2 s at dt = 1 ms (semi-implicit
Euler, whose energy error is first order in dt, not secular):
- no gravity, no damping: max |E - E0| / K_max = 1.7e-2 (median 2.0e-3); 8.6e-3 at dt = 0.5 ms;
- gravity, no damping: max |E - E0| / K_max = 2.9e-2 (median 1.8e-2); 1.4e-2 at dt = 0.5 ms.
K_max is the largest kinetic energy reached during the run (E0 / K_max for the free arm).
"""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.exceptions import ConfigError, InputError, ModelError
from collidability_ros.core.model.description import NAMED_ROBOTS
from collidability_ros.core.model.robot import RobotModel
from collidability_ros.core.plant.plant import EndEffectorWrench, Plant, PlantConfig

PAPER_ARM = Path(__file__).parents[3] / 'collidability_ros' / 'description' / 'paper_arm.urdf'


def paper_arm():
    """The paper arm when its URDF is present, else Pinocchio's sample manipulator."""
    if PAPER_ARM.exists():
        return pin.buildModelFromUrdf(str(PAPER_ARM)), 'ee'
    return pin.buildSampleModelManipulator(), 'effector_body'


MODEL, EE = paper_arm()


def random_state(rng, model=MODEL):
    """A random (q, v) with q inside the limits and v ~ N(0, 1) [rad/s]."""
    q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
    return q, rng.normal(size=model.nv)


def energy(model, data, q, v):
    """Kinetic plus potential energy [J] (the potential uses model.gravity)."""
    return pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q)


@pytest.mark.parametrize(
    'model', [MODEL, pin.buildSampleModelManipulator()], ids=['arm', 'sample']
)
def test_rnea_inverts_aba_with_and_without_external_forces(model):
    rng = np.random.default_rng(0)
    data = model.createData()
    for _ in range(50):
        q, v = random_state(rng, model)
        tau = 50.0 * rng.normal(size=model.nv)
        a = pin.aba(model, data, q, v, tau)
        np.testing.assert_allclose(pin.rnea(model, data, q, v, a), tau, atol=1e-8)
        fext = [pin.Force(rng.normal(size=6) * 10.0) for _ in range(model.njoints)]
        a = pin.aba(model, data, q, v, tau, fext)
        np.testing.assert_allclose(pin.rnea(model, data, q, v, a, fext), tau, atol=1e-8)


@pytest.mark.parametrize('expressed_in', ['world', 'ee'])
def test_end_effector_wrench_acts_as_jacobian_transpose_torque(expressed_in):
    rng = np.random.default_rng(1)
    cfg = PlantConfig(gravity_m_s2=(0.0, 0.0, -9.81))
    fid = MODEL.getFrameId(EE)
    data = MODEL.createData()
    frame = pin.LOCAL if expressed_in == 'ee' else pin.LOCAL_WORLD_ALIGNED
    for _ in range(20):
        q, v = random_state(rng)
        tau = 20.0 * rng.normal(size=MODEL.nv)
        w = EndEffectorWrench(
            tuple(rng.normal(size=3) * 30), tuple(rng.normal(size=3) * 5), expressed_in
        )
        with_wrench = Plant(MODEL, cfg, q, v, EE).step(tau, w)
        J = pin.computeFrameJacobian(MODEL, data, q, fid, frame)
        tau_ext = J.T @ np.concatenate([w.force_n, w.torque_nm])
        with_torque = Plant(MODEL, cfg, q, v, EE).step(tau + tau_ext)
        np.testing.assert_allclose(with_wrench.a, with_torque.a, atol=1e-8)
        np.testing.assert_allclose(
            Plant(MODEL, cfg, q, v, EE).external_torque(q, w), tau_ext, atol=1e-10
        )


def run_free(q0, v0, dt, gravity, seconds=2.0):
    """Max |E - E0| and max kinetic energy over an unactuated run."""
    plant = Plant(MODEL, PlantConfig(time_step_s=dt, gravity_m_s2=gravity), q0, v0, EE)
    data = plant.model.createData()
    e0 = energy(plant.model, data, q0, v0)
    deviation, k_max = 0.0, pin.computeKineticEnergy(plant.model, data, q0, v0)
    for _ in range(int(round(seconds / dt))):
        s = plant.step(np.zeros(MODEL.nv))
        deviation = max(deviation, abs(energy(plant.model, data, s.q, s.v) - e0))
        k_max = max(k_max, pin.computeKineticEnergy(plant.model, data, s.q, s.v))
    return deviation, k_max


@pytest.mark.parametrize(
    ('gravity', 'bound'),
    [((0.0, 0.0, 0.0), 0.03), ((0.0, 0.0, -9.81), 0.05)],
    ids=['no_gravity', 'gravity'],
)
def test_energy_is_conserved_within_the_first_order_bound(gravity, bound):
    rng = np.random.default_rng(2)
    for _ in range(3):
        q0, v0 = random_state(rng)
        deviation, k_max = run_free(q0, v0, 1e-3, gravity)
        assert deviation / k_max < bound
        # First order in dt: halving the step halves the energy error (within 30 %).
        half, _ = run_free(q0, v0, 5e-4, gravity)
        assert 0.35 < half / deviation < 0.65


def test_damping_dissipates_energy_monotonically():
    rng = np.random.default_rng(3)
    q0, v0 = random_state(rng)
    cfg = PlantConfig(joint_damping_nm_s_per_rad=5.0, gravity_m_s2=(0.0, 0.0, 0.0))
    plant = Plant(MODEL, cfg, q0, 3 * v0, EE)
    data = plant.model.createData()
    energies = [energy(plant.model, data, q0, 3 * v0)]
    for _ in range(2000):
        s = plant.step(np.zeros(MODEL.nv))
        energies.append(energy(plant.model, data, s.q, s.v))
    # dE/dt = -v^T D v <= 0 (per step, up to the O(dt) oscillation of the undamped integrator).
    assert energies[-1] < 0.5 * energies[0]
    assert np.all(np.diff(energies) < 1e-3 * energies[0])


def test_torque_and_velocity_bounds_are_enforced_and_reported():
    q0 = np.array([0.2, -0.5, 0.3, 0.8])[: MODEL.nq]
    cfg = PlantConfig(torque_limit_nm=100.0, velocity_limit_rad_s=0.5, gravity_m_s2=(0, 0, 0))
    plant = Plant(MODEL, cfg, q0, None, EE)
    s = plant.step(np.full(MODEL.nv, 250.0))
    assert s.torque_clipped and s.clipped
    np.testing.assert_array_equal(s.tau_applied, np.full(MODEL.nv, 100.0))
    for _ in range(2000):
        s = plant.step(np.full(MODEL.nv, 250.0))
        assert np.all(np.abs(s.v) <= 0.5) and np.all(np.abs(s.tau_applied) <= 100.0)
    assert s.velocity_clipped
    small = plant.step(np.zeros(MODEL.nv))
    assert not small.torque_clipped


def test_velocity_mode_tracks_the_clipped_command_exactly():
    rng = np.random.default_rng(4)
    q0, _ = random_state(rng)
    cfg = PlantConfig(mode='velocity', velocity_limit_rad_s=3.0, time_step_s=2e-3)
    plant = Plant(MODEL, cfg, q0, None, EE)
    command = np.array([1.0, -4.0, 0.5, 2.0])[: MODEL.nv]
    s = plant.step(command)
    np.testing.assert_array_equal(s.v, np.clip(command, -3.0, 3.0))
    np.testing.assert_allclose(s.q, pin.integrate(MODEL, q0, s.v * 2e-3))
    assert s.velocity_clipped and s.t == pytest.approx(2e-3)
    # The reported torque realises the step: aba(q0, 0, tau) = a.
    a = pin.aba(plant.model, plant.model.createData(), q0, np.zeros(MODEL.nv), s.tau_applied)
    np.testing.assert_allclose(a, s.a, rtol=1e-9, atol=1e-6)


def test_plant_gravity_is_a_parameter_and_the_callers_model_is_untouched():
    before = MODEL.gravity.linear.copy()
    q0 = np.array([0.2, -0.5, 0.3, 0.8])[: MODEL.nq]
    weightless = Plant(MODEL, PlantConfig(gravity_m_s2=(0.0, 0.0, 0.0)), q0, None, EE)
    for _ in range(100):
        s = weightless.step(np.zeros(MODEL.nv))
    np.testing.assert_allclose(s.v, 0.0, atol=1e-14)
    heavy = Plant(MODEL, PlantConfig(gravity_m_s2=(0.0, 0.0, -20.0)), q0, None, EE)
    np.testing.assert_allclose(heavy.model.gravity.linear, [0.0, 0.0, -20.0])
    np.testing.assert_array_equal(MODEL.gravity.linear, before)


def test_stepping_is_deterministic_and_time_does_not_drift():
    rng = np.random.default_rng(5)
    q0, v0 = random_state(rng)
    torques = 30.0 * rng.normal(size=(1000, MODEL.nv))
    runs = []
    for _ in range(2):
        plant = Plant(MODEL, PlantConfig(joint_damping_nm_s_per_rad=1.0), q0, v0, EE)
        runs.append([plant.step(tau) for tau in torques][-1])
    np.testing.assert_array_equal(runs[0].q, runs[1].q)
    np.testing.assert_array_equal(runs[0].v, runs[1].v)
    assert runs[0].t == 1.0


def test_invalid_configuration_and_inputs():
    with pytest.raises(ConfigError):
        PlantConfig(time_step_s=0.0)
    with pytest.raises(ConfigError):
        PlantConfig(mode='position')
    with pytest.raises(ConfigError):
        PlantConfig(torque_limit_nm=(1.0, -1.0))
    with pytest.raises(ConfigError):
        PlantConfig(joint_damping_nm_s_per_rad=-1.0)
    with pytest.raises(ConfigError):
        Plant(MODEL, PlantConfig(torque_limit_nm=(1.0, 2.0)), np.zeros(MODEL.nq), None, EE)
    with pytest.raises(ModelError):
        Plant(MODEL, PlantConfig(), np.zeros(MODEL.nq), None, 'no_such_frame')
    plant = Plant(MODEL, PlantConfig(), np.zeros(MODEL.nq), None, EE)
    with pytest.raises(InputError):
        plant.step(np.zeros(MODEL.nv + 1))
    with pytest.raises(InputError):
        plant.step(np.full(MODEL.nv, np.nan))
    with pytest.raises(InputError):
        EndEffectorWrench(expressed_in='base')


def test_plant_of_a_robot_with_continuous_joints_and_its_urdf_limits():
    robot = RobotModel.from_urdf(NAMED_ROBOTS['kinova'].urdf_path(), 'j2s6s200_end_effector', None)
    effort = tuple(robot.limits.effort_nm.tolist())
    assert effort == (40.0, 80.0, 40.0, 20.0, 20.0, 20.0)  # kinova.urdf <limit effort=...>
    x0 = np.array([0.0, 3.0, 3.0, 0.0, 3.0, 0.0])
    q0, ee = robot.configuration(x0), robot.ee_frame
    torque = Plant(robot.model, PlantConfig(torque_limit_nm=effort), q0, None, ee)
    state = torque.step(np.full(6, 1000.0))
    assert state.torque_clipped and state.tau_applied.tolist() == list(effort)
    # Velocity mode: joint 1 (continuous) turns 4 rad at 0.5 rad/s; its angle wraps.
    config = PlantConfig(mode='velocity', velocity_limit_rad_s=tuple(robot.limits.velocity_rad_s))
    plant = Plant(robot.model, config, q0, None, ee)
    for _ in range(8000):
        state = plant.step(np.array([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]))
    x = robot.positions(state.q)
    assert x[0] == pytest.approx(4.0 - 2.0 * np.pi, abs=1e-9)
    assert np.allclose(x[1:], x0[1:])
    assert np.linalg.norm(state.q[0:2]) == pytest.approx(1.0, abs=1e-12)
