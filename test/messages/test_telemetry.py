"""Telemetry layout: pack/unpack round trip and layout errors."""

from pathlib import Path

import numpy as np
import pytest

from collidability_ros.core.config import load_scenario
from collidability_ros.core.controller import RedundancyController
from collidability_ros.core.exceptions import InputError
from collidability_ros.messages import telemetry

CONFIG = Path(__file__).resolve().parents[2] / 'config'


def test_round_trip_of_a_real_controller_output():
    scenario = load_scenario(CONFIG / 'paper_dynamic.yaml')
    controller = RedundancyController(scenario.controller.robot, scenario.controller.controller)
    out = controller.step(0.0, scenario.plant.q0, np.zeros(4), scenario.tracker.scripted)
    dims, data = telemetry.pack(out, 12.5, 4)
    decoded = telemetry.unpack(dims, data)
    assert decoded.scalars['measure_value'] == out.measure.value
    assert decoded.scalars['controller_step_us'] == 12.5
    assert np.array_equal(decoded.qdot_N, out.qdot_N)
    assert np.array_equal(decoded.pair_region, out.measure.pairs.region)
    assert np.array_equal(decoded.pair_distance_m, out.measure.pairs.predicted_distance_m)


def test_wrong_layout_is_named():
    with pytest.raises(InputError, match='layout'):
        telemetry.unpack([('nope', 1, 1)], [0.0])
    with pytest.raises(InputError, match='telemetry.data'):
        telemetry.unpack([(b, 9, 4) for b in telemetry.BLOCKS], [0.0] * 3)


def test_joint_saturation_block_and_legacy_layout():
    scenario = load_scenario(
        CONFIG / 'paper_kinematic.yaml', {'redundancy_controller': {'saturation': 'sns'}}
    )
    controller = RedundancyController(scenario.controller.robot, scenario.controller.controller)
    out = controller.step(0.0, scenario.plant.q0, np.zeros(4), scenario.tracker.scripted)
    dims, data = telemetry.pack(out, 1.0, 4)
    codes = telemetry.unpack(dims, data).joint_saturation
    expected = np.zeros(4, dtype=np.int8)
    expected[list(out.saturated_joints)] = telemetry.JOINT_ON_BOUND
    expected[list(out.sns_joints)] = telemetry.JOINT_SNS
    np.testing.assert_array_equal(codes, expected)
    # A recording from before the block existed: four blocks, no joint_saturation.
    legacy = telemetry.unpack(dims[:4], data[: sum(d[1] for d in dims[:4])])
    assert legacy.joint_saturation.size == 0
    assert np.array_equal(legacy.qdot_N, out.qdot_N)
