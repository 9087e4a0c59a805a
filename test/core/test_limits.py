"""Tests of collidability_ros.core.limits: the JointLimits contract and joint coordinates."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.limits import (
    JointLimits,
    continuous_joint_mask,
    joint_positions,
    limits_from_model,
)

ROBOTS = Path(pin.__file__).parents[4] / 'share/example-robot-data/robots'


def _model(relative: str) -> pin.Model:
    """A Pinocchio model of an example-robot-data URDF (as parsed, fingers included)."""
    return pin.buildModelFromUrdf(str(ROBOTS / relative))


def test_kinova_continuous_joints_are_angles_and_unbounded():
    model = _model('kinova_description/robots/kinova.urdf')
    mask = continuous_joint_mask(model)
    # kinova.urdf: joints 1, 4 and 6 are type="continuous" (issue 8, item 9).
    np.testing.assert_array_equal(mask, [True, False, False, True, False, True])
    angles = np.array([1.57, 3.0, 4.7, -2.0, 2.4, 3.1])
    q = pin.neutral(model)
    for joint, angle in zip(model.joints[1:], angles, strict=True):
        if joint.nq == 2:
            q[joint.idx_q : joint.idx_q + 2] = np.cos(angle), np.sin(angle)
        else:
            q[joint.idx_q] = angle
    np.testing.assert_allclose(joint_positions(model, q), angles, atol=1e-12)
    limits = limits_from_model(model)
    assert np.all(np.isinf(limits.lower_rad[mask])) and np.all(np.isinf(limits.upper_rad[mask]))
    assert np.all(np.isfinite(limits.lower_rad[~mask]))
    np.testing.assert_array_equal(limits.position_bounded, ~mask)


def test_panda_limits_match_the_urdf_text():
    model = _model('panda_description/urdf/panda.urdf')
    limits = limits_from_model(model)
    # panda.urdf, panda_joint2: <limit lower="-1.7628" upper="1.7628" velocity="2.1750"/>
    assert limits.lower_rad[1] == -1.7628 and limits.upper_rad[1] == 1.7628
    assert limits.effort_nm[4] == 12.0 and limits.velocity_rad_s[0] == 2.175
    q = pin.randomConfiguration(model)
    np.testing.assert_array_equal(joint_positions(model, q), q)


@pytest.mark.parametrize(
    'field, value',
    [
        ('lower_rad', [0.0, 2.0]),
        ('upper_rad', [1.0, -np.inf]),
        ('lower_rad', [np.nan, 0.0]),
        ('velocity_rad_s', [1.0, 0.0]),
        ('effort_nm', [1.0, np.inf]),
        ('upper_rad', [1.0]),
    ],
)
def test_invalid_limits_name_the_field(field, value):
    args = dict(
        lower_rad=[-1.0, -1.0], upper_rad=[1.0, 1.0], velocity_rad_s=[1.0, 1.0], effort_nm=[1, 1]
    )
    args[field] = value
    with pytest.raises(ConfigError, match=field):
        JointLimits(**args)


def test_arrays_are_read_only():
    limits = JointLimits([-1.0], [1.0], [2.0], [3.0])
    with pytest.raises(ValueError):
        limits.lower_rad[0] = 0.0
