"""``twist_keyboard``: terminal teleop of the end effector on ``delta_twist_cmds``.

Like teleop_twist_keyboard, for MoveIt Servo's (and our controller's) TwistStamped input::

    twist_keyboard [--topic /redundancy_controller/delta_twist_cmds] [--speed 0.05]
                   [--frame world] [--rate 50] [--hold 0.3]

Keys: ``w``/``s`` +x/-x, ``a``/``d`` +y/-y, ``r``/``f`` +z/-z (``--speed`` m/s in ``--frame``),
space or ``k`` stop, ``x`` or Ctrl-C quit. The current twist is published at ``--rate`` Hz
stamped with the clock's time; a key not repeated within ``--hold`` s falls back to zero (keep
the key pressed: the terminal repeats it), so the controller never sees a stale command while
a key is held, and decelerates smoothly when it is released (its ``command_in.timeout_s``).
"""

from __future__ import annotations

import argparse
import os
import select
import sys
import termios
import time
import tty

from collidability_ros.runtime import Node, rclpy
from collidability_ros.runtime.msgs import TwistStamped

__all__ = ['KEYS', 'main', 'twist_for']

#: Key -> unit direction (x, y, z) in the command frame; None: stop.
KEYS = {
    'w': (1.0, 0.0, 0.0),
    's': (-1.0, 0.0, 0.0),
    'a': (0.0, 1.0, 0.0),
    'd': (0.0, -1.0, 0.0),
    'r': (0.0, 0.0, 1.0),
    'f': (0.0, 0.0, -1.0),
    ' ': (0.0, 0.0, 0.0),
    'k': (0.0, 0.0, 0.0),
}
QUIT = ('x', '\x03')


def twist_for(key: str, speed_m_s: float) -> tuple[float, float, float] | None:
    """The linear velocity [m/s] a key commands, or None for a key without meaning."""
    unit = KEYS.get(key)
    return None if unit is None else tuple(speed_m_s * u for u in unit)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='twist_keyboard', description=__doc__.split('\n')[0])
    p.add_argument('--topic', default='/redundancy_controller/delta_twist_cmds')
    p.add_argument('--speed', type=float, default=0.05, help='speed per key [m/s]')
    p.add_argument('--frame', default='world', help='header.frame_id (world or the ee frame)')
    p.add_argument('--rate', type=float, default=50.0, help='publish rate [Hz]')
    p.add_argument('--hold', type=float, default=0.3, help='a key lasts this long [s]')
    return p


def main(argv: list[str] | None = None) -> int:
    """Run until ``x``, Ctrl-C or end of input."""
    args = _parser().parse_args(argv)
    if not (args.speed > 0.0 and args.rate > 0.0 and args.hold > 0.0):
        print('twist_keyboard: --speed, --rate and --hold must be > 0', file=sys.stderr)
        return 2
    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd) if os.isatty(fd) else None
    rclpy.init(args=['twist_keyboard'])
    node = Node('twist_keyboard')
    pub = node.create_publisher(TwistStamped, args.topic, 10)
    velocity, pressed_at = (0.0, 0.0, 0.0), 0.0
    print('w/s +-x, a/d +-y, r/f +-z, space stop, x quit', flush=True)
    try:
        if saved is not None:
            tty.setcbreak(fd)
        while rclpy.ok():
            ready, _, _ = select.select([fd], [], [], 1.0 / args.rate)
            if ready:
                data = os.read(fd, 32).decode(errors='ignore')
                if not data or any(c in QUIT for c in data):
                    break
                for key in data:
                    v = twist_for(key, args.speed)
                    if v is not None:
                        velocity, pressed_at = v, time.monotonic()
            if time.monotonic() - pressed_at > args.hold:
                velocity = (0.0, 0.0, 0.0)
            msg = TwistStamped()
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.header.frame_id = args.frame
            msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z = velocity
            pub.publish(msg)
            rclpy.spin_once(node, timeout_sec=0.0)
        stop = TwistStamped()  # leave the arm at rest
        stop.header.stamp = node.get_clock().now().to_msg()
        stop.header.frame_id = args.frame
        pub.publish(stop)
    except KeyboardInterrupt:
        pass
    finally:
        if saved is not None:
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
