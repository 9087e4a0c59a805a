"""The controller's joint command publisher for ros2_control (``command_out.*``, issue 10).

One publisher of ``command_out.type`` on ``command_out.topic`` in ``command_out.joints`` order
(:mod:`collidability_ros.messages.commands`). Effort commands lose g(q) when
``command_out.effort_includes_gravity`` is false. Velocity interfaces of forward controllers
re-apply the last command forever, so :meth:`CommandOutput.zeros` is published whenever the
node stops controlling (safe command, stale inputs) and by :meth:`CommandOutput.before_exit`
on SIGINT/SIGTERM.
"""

from __future__ import annotations

import numpy as np

from collidability_ros.core.commands.command_io import CommandIO, gravity_torque
from collidability_ros.messages import commands
from collidability_ros.runtime import Node

__all__ = ['CommandOutput']


class CommandOutput:
    """Publishes joint commands of one law on one ros2_control interface.

    Args:
        node: The node that owns the publisher.
        io: Type, topic and joint order.
        law: ``'kinematic'`` (velocity) or ``'dynamic'`` (effort).
        robot: The controller's robot model (for g(q) and joint angles).
        period_s: Control period [s] (a trajectory point's time_from_start).
        qos: QoS of the publisher.
    """

    def __init__(self, node: Node, io: CommandIO, law: str, robot, period_s: float, qos):
        self.io = io
        self.field = 'velocity' if law == 'kinematic' else 'effort'
        self._robot = robot
        self._data = robot.model.createData()
        self._period_s = period_s
        self._pub = node.create_publisher(commands.message_class(io), io.topic, qos)
        self._last_t_ns = 0

    def message(self, t_ns: int, command: np.ndarray, q: np.ndarray | None):
        """The message of ``command`` (model order) answering the state stamped ``t_ns``."""
        if self.field == 'effort' and not self.io.effort_includes_gravity and q is not None:
            command = command - gravity_torque(self._robot.model, self._data, q)
        angles = None if q is None else self._robot.positions(q)
        return commands.command_message(self.io, t_ns, command, self.field, angles, self._period_s)

    def publish(self, msg) -> None:
        """Publish a message made by :meth:`message`."""
        self._pub.publish(msg)

    def send(self, t_ns: int, command: np.ndarray, q: np.ndarray | None):
        """Build, publish and return the message."""
        msg = self.message(t_ns, command, q)
        self._pub.publish(msg)
        self._last_t_ns = t_ns
        return msg

    def before_exit(self, q: np.ndarray | None) -> None:
        """SIGINT/SIGTERM: a velocity interface gets zeros (forward controllers hold the last)."""
        if self.field == 'velocity':
            self.send(self._last_t_ns, np.zeros(self._robot.nv), q)
