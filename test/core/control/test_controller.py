"""The controller's pose task on the Panda (task.orientation, issue 10): closed-loop convergence.

A live goal (:class:`~collidability_ros.core.commands.live_command.LiveTrajectory`) with a position
5-7 cm away and an orientation 0.35 rad away; the kinematic law's command integrated on the
Panda model (``pin.integrate``). With ``task.orientation`` the hand reaches both; without it
the position is reached and the orientation is left where the null space takes it.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.commands.live_command import LiveLimits, LiveTrajectory
from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.control.controller import RedundancyController
from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.model.obstacles import SphereObstacles
from collidability_ros.core.plant.plant import Plant

CONFIG = Path(__file__).resolve().parents[3] / 'config'
DT = 2e-3
STEPS = 1500  # 3 s


def _run(orientation: bool):
    scenario = load_scenario(CONFIG / 'panda_kinematic.yaml')
    robot, config = scenario.controller.robot, scenario.controller.controller
    live = LiveTrajectory(LiveLimits(max_speed_m_s=0.2, max_acceleration_m_s2=1.0), DT)
    config = replace(config, trajectory=live, orientation=orientation, control_period_s=DT)
    controller = RedundancyController(robot, config)
    far = SphereObstacles([[5.0, 5.0, 5.0]], [[0.0, 0.0, 0.0]], [0.1])
    q, v = scenario.plant.q0.copy(), np.zeros(robot.nv)
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, q)
    p0, R0 = (
        data.oMf[robot.ee_frame_id].translation.copy(),
        data.oMf[robot.ee_frame_id].rotation.copy(),
    )
    goal = p0 + [0.05, 0.05, -0.05]
    R_goal = pin.exp3(np.array([0.1, -0.15, 0.3])) @ R0
    for k in range(STEPS):
        out = controller.step(k * DT, q, v, far)
        if k == 0:
            live.motion.set_goal(goal)
            live.R_WE_d = R_goal
        v = out.command
        q = pin.integrate(robot.model, q, v * DT)
    pin.framesForwardKinematics(robot.model, data, q)
    M = data.oMf[robot.ee_frame_id]
    rot_err = np.linalg.norm(pin.log3(R_goal @ M.rotation.T))
    return np.linalg.norm(M.translation - goal), rot_err, np.linalg.norm(pin.log3(R_goal @ R0.T))


def test_the_pose_task_reaches_position_and_orientation_on_the_panda():
    pos_err, rot_err, rot_start = _run(orientation=True)
    assert pos_err < 1e-3, pos_err
    assert rot_err < 1e-3, rot_err
    assert rot_start > 0.3


def test_without_the_orientation_task_only_the_position_is_tracked():
    pos_err, rot_err, _ = _run(orientation=False)
    assert pos_err < 1e-3
    assert rot_err > 0.1


def test_orientation_needs_six_joints():
    with pytest.raises(ConfigError, match='task.orientation'):
        load_scenario(
            CONFIG / 'paper_kinematic.yaml', {'redundancy_controller': {'task.orientation': True}}
        )


def test_the_dynamic_law_pose_task_converges_on_the_panda_plant():
    scenario = load_scenario(CONFIG / 'panda_dynamic.yaml')
    robot, config = scenario.controller.robot, scenario.controller.controller
    dt = config.control_period_s
    live = LiveTrajectory(LiveLimits(max_speed_m_s=0.2, max_acceleration_m_s2=1.0), dt)
    controller = RedundancyController(robot, replace(config, trajectory=live, orientation=True))
    ps = scenario.plant
    plant = Plant(ps.robot.model, ps.plant, ps.q0, ps.v0, ps.robot.ee_frame)
    far = SphereObstacles([[5.0, 5.0, 5.0]], [[0.0, 0.0, 0.0]], [0.1])
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, ps.q0)
    M0 = data.oMf[robot.ee_frame_id].copy()
    goal = M0.translation + [0.05, 0.05, -0.05]
    R_goal = pin.exp3(np.array([0.1, -0.15, 0.3])) @ M0.rotation
    state = plant.state
    for k in range(int(round(3.0 / dt))):
        out = controller.step(k * dt, state.q, state.v, far)
        if k == 0:
            live.motion.set_goal(goal)
            live.R_WE_d = R_goal
        for _ in range(ps.steps_per_joint_state):
            state = plant.step(out.command)
    pin.framesForwardKinematics(robot.model, data, state.q)
    M = data.oMf[robot.ee_frame_id]
    assert np.linalg.norm(M.translation - goal) < 1e-3
    assert np.linalg.norm(pin.log3(R_goal @ M.rotation.T)) < 1e-3
