"""Joint positions <-> Pinocchio configuration: round trips through pin.integrate/difference."""

from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.exceptions import InputError
from collidability_ros.core.model.description import NAMED_ROBOTS, RobotDescription
from collidability_ros.core.model.joint_space import (
    configuration,
    has_continuous_joints,
    positions,
)

KINOVA = RobotDescription.load(NAMED_ROBOTS['kinova'].urdf_path()).build_model()
PAPER = RobotDescription.load(NAMED_ROBOTS['paper_arm'].urdf_path()).build_model()
REVOLUTE = pin.buildModelFromXML(
    NAMED_ROBOTS['kinova'].urdf_path().read_text().replace('"continuous"', '"revolute"')
)
# Kinova Jaco 2 (example-robot-data): joints 1, 4 and 6 are continuous.
CONTINUOUS = [0, 3, 5]

angles = arrays(float, 6, elements=st.floats(-np.pi + 1e-6, np.pi, allow_nan=False))
steps = arrays(float, 6, elements=st.floats(-3.0, 3.0, allow_nan=False))


def test_kinova_has_continuous_joints_the_paper_arm_none():
    assert has_continuous_joints(KINOVA) and (KINOVA.nq, KINOVA.nv) == (9, 6)
    assert not has_continuous_joints(PAPER)


@settings(max_examples=60, deadline=None)
@given(x=angles)
def test_positions_of_configuration_is_the_identity(x):
    q = configuration(KINOVA, x)
    assert q.shape == (KINOVA.nq,)
    assert np.allclose(positions(KINOVA, q), x, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(x=angles, dx=steps)
def test_a_step_in_angles_is_a_step_on_the_manifold(x, dx):
    # pin.integrate moves every joint by dx [rad]; the angles move by the same dx (continuous
    # ones wrapped to (-pi, pi]), and pin.difference gives dx back.
    q = configuration(KINOVA, x)
    q_next = pin.integrate(KINOVA, q, dx)
    x_next = positions(KINOVA, q_next)
    wrapped = np.angle(np.exp(1j * (x + dx)))
    expected = np.where(np.isin(np.arange(6), CONTINUOUS), wrapped, x + dx)
    assert np.allclose(np.exp(1j * x_next), np.exp(1j * expected), atol=1e-9)
    assert np.allclose(x_next[[1, 2, 4]], (x + dx)[[1, 2, 4]], atol=1e-9)
    assert np.allclose(pin.difference(KINOVA, q, configuration(KINOVA, x_next)), dx, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(x=angles)
def test_angles_place_the_arm_as_the_same_arm_with_revolute_joints(x):
    # The same URDF with its continuous joints made revolute has one coordinate per joint:
    # the angle itself. Both models must place every frame alike.
    q = configuration(KINOVA, x)
    assert np.allclose(q[0:2], [np.cos(x[0]), np.sin(x[0])])
    data, data_r = KINOVA.createData(), REVOLUTE.createData()
    pin.framesForwardKinematics(KINOVA, data, q)
    pin.framesForwardKinematics(REVOLUTE, data_r, x)
    for f in range(KINOVA.nframes):
        assert np.allclose(data.oMf[f].homogeneous, data_r.oMf[f].homogeneous, atol=1e-12)


def test_wrong_length_or_nan_is_an_input_error():
    with pytest.raises(InputError, match='expected 6 finite values'):
        configuration(KINOVA, np.zeros(9))
    with pytest.raises(InputError, match='expected 6 finite values'):
        configuration(KINOVA, [np.nan] * 6)
