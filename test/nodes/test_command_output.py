"""The controller's command publisher (no DDS: a stand-in node that keeps what is published)."""

import numpy as np
import pinocchio as pin
from system_helpers import CONFIG_DIR

from collidability_ros.core.commands.command_io import command_io
from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.nodes.command_output import CommandOutput
from collidability_ros.nodes.common import RELIABLE


class _Publisher:
    def __init__(self):
        self.sent = []

    def publish(self, msg):
        self.sent.append(msg)


class _Node:
    def __init__(self):
        self.publishers = {}

    def create_publisher(self, msg_type, topic, qos):
        self.publishers[topic] = (msg_type, _Publisher())
        return self.publishers[topic][1]


def _robot():
    return load_scenario(CONFIG_DIR / 'panda_dynamic.yaml').controller.robot


def test_effort_without_gravity_subtracts_g_of_q_and_velocity_exits_with_zeros():
    robot = _robot()
    io = command_io('c', 'float64_multi_array', 'effort/commands', None, robot.joint_names, False)
    node = _Node()
    out = CommandOutput(node, io, 'dynamic', robot, 1e-3, RELIABLE)
    q = pin.randomConfiguration(robot.model)
    tau = np.linspace(-3.0, 3.0, robot.nv)
    msg = out.send(123, tau, q)
    g = pin.rnea(robot.model, robot.model.createData(), q, np.zeros(robot.nv), np.zeros(robot.nv))
    assert np.linalg.norm(g) > 1.0  # the Panda under gravity
    np.testing.assert_allclose(msg.data, tau - g, atol=1e-9)
    out.before_exit(q)  # effort interface: nothing more is sent
    assert len(node.publishers['effort/commands'][1].sent) == 1

    io_v = command_io('c', 'joint_trajectory', 'jtc/joint_trajectory', None, robot.joint_names)
    node_v = _Node()
    out_v = CommandOutput(node_v, io_v, 'kinematic', robot, 4e-3, RELIABLE)
    out_v.send(5, np.ones(robot.nv), q)
    out_v.before_exit(q)
    sent = node_v.publishers['jtc/joint_trajectory'][1].sent
    assert len(sent) == 2 and list(sent[-1].points[0].velocities) == [0.0] * robot.nv
    np.testing.assert_allclose(sent[-1].points[0].positions, robot.positions(q), atol=1e-12)
