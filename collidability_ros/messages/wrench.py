"""The plant's ``external_wrench`` input: a WrenchStamped as a core end-effector wrench.

Force [N] and torque [N m] are taken as they are; ``header.frame_id`` says the frame they are
expressed in: ``world`` (or empty) for the world frame, the robot's end-effector frame name for
that frame. Any other frame is malformed input.
"""

from __future__ import annotations

from collidability_ros.core.exceptions import InputError
from collidability_ros.core.plant.plant import EndEffectorWrench
from collidability_ros.messages.conversions import WORLD_FRAME

__all__ = ['parse_wrench']


def parse_wrench(msg, ee_frame: str) -> EndEffectorWrench:
    """The wrench of a WrenchStamped ``msg`` on an arm whose end-effector frame is ``ee_frame``.

    Raises:
        InputError: The frame is neither the world nor ``ee_frame``, or a value is not finite.
    """
    frame = msg.header.frame_id
    if frame not in ('', WORLD_FRAME, ee_frame):
        raise InputError(
            'external_wrench.header.frame_id',
            frame,
            f"expected '{WORLD_FRAME}' or '{ee_frame}'",
        )
    f, m = msg.wrench.force, msg.wrench.torque
    return EndEffectorWrench(
        (f.x, f.y, f.z), (m.x, m.y, m.z), 'ee' if frame == ee_frame else 'world'
    )
