"""Small nodes on the facade, run as subprocesses by the DDS runtime tests.

``python test/runtime/dds_test_node.py MODE [--ros-args ...]`` with MODE:

* ``talker``: publishes ``sensor_msgs/JointState`` on ``joint_states`` every 10 ms [wall].
* ``sim_ticker``: a 0.1 s timer publishing ``std_msgs/String`` ``'<ROS time [ns]>'`` on ``tick``
  (start it with ``-p use_sim_time:=true``).
* ``spinner``: only spins (for signal tests).
* ``listener``: prints ``HEARD <frame_id>`` for the first ``joint_states`` message of each
  ``frame_id`` (the talker's node name) it receives.
* ``graph``: publishes ``chatter`` (``std_msgs/String``) and subscribes ``graph_cmd``; on the
  first ``graph_cmd`` it destroys the publisher, creates a second node ``late_node`` (in the
  same namespace) and prints ``CHANGED``.

Prints ``READY`` once its entities exist; exits 0 on SIGINT/SIGTERM.
"""

import sys

from collidability_ros.runtime import (
    DurabilityPolicy,
    ExternalShutdownException,
    Node,
    QoSProfile,
    rclpy,
)
from collidability_ros.runtime.msgs import JointState, String

__all__ = ['main']


def _talker(node: Node) -> None:
    pub = node.create_publisher(JointState, 'joint_states', 10)
    count = [0]

    def tick() -> None:
        count[0] += 1
        msg = JointState(name=['j1', 'j2'], position=[0.5, float(count[0])])
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.header.frame_id = node.get_fully_qualified_name()
        pub.publish(msg)

    node.create_timer(0.01, tick)


# Ticks are kept for late-joining readers: a reader that has matched the writer does not mean
# the writer has matched the reader yet, and a volatile writer drops what it sends before that.
TICK_QOS = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _sim_ticker(node: Node) -> None:
    pub = node.create_publisher(String, 'tick', TICK_QOS)

    def tick() -> None:
        pub.publish(String(data=str(node.get_clock().now().nanoseconds)))

    node.create_timer(0.1, tick)


def _listener(node: Node) -> None:
    heard: set[str] = set()

    def on_state(msg) -> None:
        if msg.header.frame_id not in heard:
            heard.add(msg.header.frame_id)
            print(f'HEARD {msg.header.frame_id}', flush=True)

    node.create_subscription(JointState, 'joint_states', on_state, 10)


def _graph(node: Node) -> None:
    pub = node.create_publisher(String, 'chatter', 10)
    late: list[Node] = []

    def on_cmd(msg) -> None:
        if late:
            return
        pub.destroy()
        late.append(Node('late_node', namespace=node.get_namespace()))
        print('CHANGED', flush=True)

    node.create_subscription(String, 'graph_cmd', on_cmd, TICK_QOS)


def main(argv: list[str] | None = None) -> int:
    """Run the node of ``argv[1]`` until shutdown."""
    argv = sys.argv if argv is None else argv
    try:
        with rclpy.init(args=argv):
            node = Node('test_node')
            modes = {
                'talker': _talker,
                'sim_ticker': _sim_ticker,
                'spinner': lambda n: None,
                'listener': _listener,
                'graph': _graph,
            }
            modes[argv[1]](node)
            print('READY', flush=True)
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0


if __name__ == '__main__':
    sys.exit(main())
