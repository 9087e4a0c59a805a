"""Joint commands on the wire in the three types of :mod:`~.core.commands.command_io`.

- ``joint_state``: as :func:`~collidability_ros.messages.conversions.command_msg` (velocity or
  effort by name, stamped with the ``joint_states`` stamp it answers).
- ``float64_multi_array``: ``data`` in ``CommandIO.joints`` order (what ros2_control's forward
  controllers read; they ignore the layout). ``layout.dim[0]`` is ``label='joints'``,
  ``size = stride = n`` and ``layout.data_offset`` stays 0; the stamp of the state the command
  answers rides in ``dim[0].label`` as ``'joints@<stamp_ns>'`` so that our plant can pair it in
  lockstep (ros2_control ignores labels). A message without it is taken as answering the
  newest state (realtime) at its arrival time.
- ``joint_trajectory``: one point, ``joint_names`` in ``joints`` order, ``header.stamp`` the
  answered state's stamp (joint_trajectory_controller starts the trajectory there),
  ``time_from_start`` one control period; velocity commands carry ``positions = q + qdot dt``
  and ``velocities = qdot`` (joint_trajectory_controller needs positions), effort commands
  carry ``effort``.
"""

from __future__ import annotations

import numpy as np

from collidability_ros.core.commands.command_io import CommandIO
from collidability_ros.core.exceptions import InputError
from collidability_ros.messages.conversions import JointOrder, stamp_ns, time_msg
from collidability_ros.runtime.msgs import (
    DurationMsg,
    Float64MultiArray,
    JointState,
    JointTrajectory,
    JointTrajectoryPoint,
    MultiArrayDimension,
    MultiArrayLayout,
)

__all__ = ['message_class', 'command_message', 'parse_command_message', 'LABEL']

#: ``layout.dim[0].label`` of a Float64MultiArray command (``'joints@<stamp_ns>'``).
LABEL = 'joints'


def message_class(io: CommandIO) -> type:
    """The ROS message class of ``io.type``."""
    return {
        'joint_state': JointState,
        'float64_multi_array': Float64MultiArray,
        'joint_trajectory': JointTrajectory,
    }[io.type]


def command_message(
    io: CommandIO,
    t_ns: int,
    command: np.ndarray,
    field: str,
    positions: np.ndarray | None = None,
    period_s: float = 0.0,
):
    """The command (model order) as ``io.type``; ``field`` is ``'velocity'`` or ``'effort'``.

    ``positions``: the joint positions (angles, model order) the command starts from, for a
    velocity trajectory point; ``period_s``: the control period [s].
    """
    wire = io.to_wire(command).tolist()
    if io.type == 'joint_state':
        msg = JointState(name=list(io.joints))
        setattr(msg, field, wire)
        msg.header.stamp = time_msg(t_ns)
        return msg
    if io.type == 'float64_multi_array':
        dim = MultiArrayDimension(label=f'{LABEL}@{t_ns}', size=len(wire), stride=len(wire))
        return Float64MultiArray(layout=MultiArrayLayout(dim=[dim], data_offset=0), data=wire)
    point = JointTrajectoryPoint()
    if field == 'velocity':
        start = np.zeros(len(wire)) if positions is None else io.to_wire(positions)
        point.positions = (start + np.asarray(wire) * period_s).tolist()
        point.velocities = wire
    else:
        point.effort = wire
    ns = int(round(period_s * 1e9))
    point.time_from_start = DurationMsg(sec=ns // 10**9, nanosec=ns % 10**9)
    msg = JointTrajectory(joint_names=list(io.joints), points=[point])
    msg.header.stamp = time_msg(t_ns)
    return msg


def parse_command_message(
    io: CommandIO, order: JointOrder, msg, field: str, arrival_ns: int
) -> tuple[int, np.ndarray]:
    """``(stamp_ns, command in model order)`` of a command of ``io.type``.

    Raises:
        InputError: wrong lengths or names, NaN/Inf, a trajectory without exactly one point
            carrying ``field`` (``velocities`` or ``effort``).
    """
    topic = io.topic
    if io.type == 'joint_state':
        arrays = order.reorder(topic, msg.name, {field: getattr(msg, field)})
        return stamp_ns(msg.header.stamp), arrays[field]
    if io.type == 'float64_multi_array':
        values = np.array(msg.data, dtype=float)
        if values.shape != (len(io.joints),) or not np.all(np.isfinite(values)):
            raise InputError(
                f'{topic}.data',
                list(msg.data),
                f'{len(io.joints)} finite values {list(io.joints)}',
            )
        t_ns = arrival_ns
        dims = msg.layout.dim
        if dims and dims[0].label.startswith(f'{LABEL}@'):
            try:
                t_ns = int(dims[0].label.split('@', 1)[1])
            except ValueError:
                raise InputError(
                    f'{topic}.layout.dim[0].label', dims[0].label, f"'{LABEL}@<stamp_ns>'"
                ) from None
        return t_ns, io.to_model(values)
    if len(msg.points) != 1:
        raise InputError(f'{topic}.points', len(msg.points), 'exactly one point')
    point = msg.points[0]
    values = point.velocities if field == 'velocity' else point.effort
    name = 'velocities' if field == 'velocity' else 'effort'
    arrays = order.reorder(topic, msg.joint_names, {name: values})
    return stamp_ns(msg.header.stamp), arrays[name]
