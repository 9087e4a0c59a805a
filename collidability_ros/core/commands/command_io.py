"""Joint command interfaces for ros2_control: which message, which topic, which joint order.

A redundancy controller's ``command_out`` and a simulated plant's ``command_in`` name one of
three message types:

- ``joint_state`` (``sensor_msgs/JointState``, velocity or effort by name; our own format);
- ``float64_multi_array`` (``std_msgs/Float64MultiArray``: the ``/<controller>/commands`` topic
  of ros2_control's forward_command_controller, JointGroupVelocityController and
  JointGroupEffortController): the values in ``joints`` order, no names, no stamp;
- ``joint_trajectory`` (``trajectory_msgs/JointTrajectory`` with one point, the topic interface
  of joint_trajectory_controller).

``joints`` is the order the ros2_control controller was configured with (its ``joints``
parameter); empty means the model's order. It must hold every model joint exactly once.

Forward controllers re-apply the last command forever (they have no timeout), so a velocity
interface must be sent zeros whenever the controller stops controlling: this module only holds
the settings and the index maps; the node publishes the zeros.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from collidability_ros.core.exceptions import ConfigError

__all__ = ['COMMAND_TYPES', 'CommandIO', 'command_io', 'gravity_torque']

#: The message types a command may travel as (see the module docstring).
COMMAND_TYPES = ('joint_state', 'float64_multi_array', 'joint_trajectory')


@dataclass(frozen=True)
class CommandIO:
    """One joint command interface.

    Attributes:
        type: One of :data:`COMMAND_TYPES`.
        topic: Topic name (relative names resolve in the node's namespace).
        joints: Joint names in wire order (every model joint once).
        index: ``wire = model[index]``: the model index of each wire joint.
        effort_includes_gravity: Effort commands carry gravity compensation (true: our plant,
            most effort interfaces); false: the arm's driver adds it (Franka's torque
            interface), so g(q) is subtracted before publishing.
    """

    type: str = 'joint_state'
    topic: str = 'joint_command'
    joints: tuple[str, ...] = ()
    index: tuple[int, ...] = ()
    effort_includes_gravity: bool = True

    def to_wire(self, x_model: np.ndarray) -> np.ndarray:
        """Per-joint values in model order -> wire order."""
        return np.asarray(x_model, dtype=float)[list(self.index)]

    def to_model(self, x_wire: np.ndarray) -> np.ndarray:
        """Per-joint values in wire order -> model order."""
        out = np.empty(len(self.index))
        out[list(self.index)] = x_wire
        return out


def command_io(
    prefix: str,
    kind: str,
    topic: str,
    joints: Sequence[str] | None,
    model_joints: Sequence[str],
    effort_includes_gravity: bool = True,
) -> CommandIO:
    """Validated :class:`CommandIO`; ``prefix`` names the parameters in errors.

    Raises:
        ConfigError: unknown type, empty topic, or ``joints`` not a permutation of the model's.
    """
    if kind not in COMMAND_TYPES:
        raise ConfigError(f'{prefix}.type', kind, 'one of ' + ', '.join(COMMAND_TYPES))
    if not topic:
        raise ConfigError(f'{prefix}.topic', topic, 'a non-empty topic name')
    model_joints = tuple(model_joints)
    wire = tuple(joints) if joints else model_joints
    if sorted(wire) != sorted(model_joints) or len(set(wire)) != len(wire):
        raise ConfigError(
            f'{prefix}.joints', list(wire), f'every joint of the model once: {list(model_joints)}'
        )
    index = tuple(model_joints.index(name) for name in wire)
    return CommandIO(kind, topic, wire, index, bool(effort_includes_gravity))


def gravity_torque(model, data, q: np.ndarray) -> np.ndarray:
    """Generalized gravity g(q) [N m] of a Pinocchio model (as ``computeGeneralizedGravity``)."""
    return np.array(pin.computeGeneralizedGravity(model, data, q))
