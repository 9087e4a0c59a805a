"""``nodes/common.py``: the spin every node runs waits a bounded time at once (issue 20, item 5).

On rclpy a Python signal handler runs only when the main thread is back in the interpreter,
and ``rclpy.spin`` sits in ``rcl_wait`` without a timeout while nothing is due (rclpy's
``executors.py``: ``spin_once()`` with ``timeout_sec=None``); the two hangs caught with gdb
were there. :func:`spin_bounded` never waits longer than ``SIGNAL_POLL_S``: checked here on
the real executor of the standalone runtime (a node in this process, real DDS), whose calls
are recorded.
"""

from system_helpers import system_domain

from collidability_ros.nodes import common
from collidability_ros.runtime import Node, SingleThreadedExecutor, rclpy


class _Recording(SingleThreadedExecutor):
    timeouts: list = []

    def spin_once(self, timeout_sec=None):
        _Recording.timeouts.append(timeout_sec)
        super().spin_once(timeout_sec=timeout_sec)


def test_spin_bounded_never_waits_without_a_timeout(monkeypatch):
    monkeypatch.setattr(common, 'SingleThreadedExecutor', _Recording)
    rclpy.init(args=['spin_test'], domain_id=system_domain())
    node = Node('spin_test')
    ticks = []

    def tick():  # a few wake-ups, then the context goes down as a signal would take it
        ticks.append(1)
        if len(ticks) == 3:
            rclpy.shutdown()

    node.create_timer(0.3, tick)  # longer than SIGNAL_POLL_S: the bound wakes the loop too
    try:
        common.spin_bounded(node)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    assert len(ticks) == 3
    assert _Recording.timeouts and all(t == common.SIGNAL_POLL_S for t in _Recording.timeouts)
    assert len(_Recording.timeouts) > len(ticks)  # woken by the bound between the ticks
