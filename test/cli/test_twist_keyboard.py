"""twist_keyboard through a pseudo-terminal: keys become TwistStamped on delta_twist_cmds."""

import os
from pathlib import Path
import pty
import subprocess
import sys
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'nodes'))
from system_helpers import Observer, system_domain  # noqa: E402

from collidability_ros.cli.twist_keyboard import twist_for  # noqa: E402
from collidability_ros.runtime.dds.discovery import loopback_environment  # noqa: E402
from collidability_ros.runtime.msgs import TwistStamped  # noqa: E402

TOPIC = '/redundancy_controller/delta_twist_cmds'


def test_keys_map_to_directions_and_unknown_keys_do_nothing():
    assert twist_for('w', 0.1) == (0.1, 0.0, 0.0)
    assert twist_for('d', 0.1) == (0.0, -0.1, 0.0)
    assert twist_for('f', 0.2) == (0.0, 0.0, -0.2)
    assert twist_for(' ', 0.1) == (0.0, 0.0, 0.0)
    assert twist_for('?', 0.1) is None


def test_a_key_in_a_terminal_moves_space_stops_x_quits():
    domain = system_domain()
    observer = Observer(domain)
    received = observer.record(TwistStamped, TOPIC)
    master, slave = pty.openpty()
    env = dict(loopback_environment(domain), PYTHONUNBUFFERED='1')
    proc = subprocess.Popen(
        [sys.executable, '-m', 'collidability_ros.cli.twist_keyboard', '--speed', '0.1'],
        stdin=slave,
        stdout=slave,
        stderr=slave,
        env=env,
        close_fds=True,
    )
    os.close(slave)
    last_key = [0.0]

    def press(key: bytes, want) -> bool:
        # keep the key "held" as a terminal's auto-repeat does
        if time.monotonic() - last_key[0] > 0.1:
            os.write(master, key)
            last_key[0] = time.monotonic()
        return any(want(m) for m in received[-5:])

    try:
        observer.spin_until(
            lambda: press(b'w', lambda m: m.twist.linear.x == 0.1), 60.0, 'a +x twist'
        )
        seen = len(received)
        observer.spin_until(
            lambda: press(b' ', lambda m: m.twist.linear.x == 0.0) and len(received) > seen,
            30.0,
            'a stop',
        )
        os.write(master, b'x')
        assert proc.wait(timeout=30) == 0
        # the goodbye zero twist is the last message
        observer.spin_until(
            lambda: received[-1].twist.linear.x == 0.0 and len(received) > seen, 10.0, 'a stop'
        )
        final = received[-1]
        assert final.header.frame_id == 'world'
        assert (final.twist.linear.x, final.twist.linear.y, final.twist.linear.z) == (0, 0, 0)
        assert all(m.header.stamp.sec > 0 for m in received)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(master)
        observer.close()
