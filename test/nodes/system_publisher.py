"""Publishes the paper system's traffic shape on the system topics (test and bench helper).

``python test/nodes/system_publisher.py --rate 1000 --seconds 5 [--ros-args ...]``

Per tick k (``--rate`` Hz, wall-clock timer; simulated time t = k / rate): ``/clock``,
``joint_states`` (position[0] = k), ``redundancy_controller/telemetry``, ``ee_target`` and
``joint_command``; ``obstacles`` every 10th tick, ``robot_markers`` every 33rd,
``diagnostics`` every 1000th, ``external_wrench`` every 100th. Header stamps are the wall
time of publication (``--sim-stamps``: simulated time). It waits until every publisher has a
matched subscriber (``--wait-subscribers``), prints ``READY``, then ``SENT k`` every
``--report`` ticks, and at the end (``--seconds`` elapsed or SIGINT/SIGTERM) one JSON line
``{"sent": {topic: count}, "first_ns": ..., "last_ns": ...}``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from collidability_ros.core.model.obstacles import SphereObstacles
from collidability_ros.messages import conversions as conv
from collidability_ros.recording.wire import clock_msg
from collidability_ros.runtime import ExternalShutdownException, Node, rclpy
from collidability_ros.runtime.msgs import Clock as ClockMsg
from collidability_ros.runtime.msgs import (
    DiagnosticArray,
    Float64MultiArray,
    JointState,
    MarkerArray,
    MultiArrayDimension,
    MultiArrayLayout,
    PointStamped,
    WrenchStamped,
)

__all__ = ['main']

NAMES = ['joint1', 'joint2', 'joint3', 'joint4']
ORDER = conv.JointOrder(NAMES)
LINKS = ('link1', 'link2', 'link3', 'link4')
SPHERES = SphereObstacles([[2.6, -0.5, 0.2], [0.1, -1.9, 0.2]], [[-0.6, 0, 0], [0, -0.1, 0]],
                          [0.25, 0.25], 0.0, ('oncoming', 'receding'))  # fmt: skip


class _Kin:
    """Link ellipsoids for ``robot_markers`` (four links along x)."""

    p_WC = np.array([[0.5 + k, 0.0, 0.0] for k in range(4)])
    R_WE = np.repeat(np.eye(3)[None], 4, axis=0)
    a = np.full(4, 0.6)
    b = np.full(4, 0.1)


class _Target:
    """What ``ee_target_msg`` reads of a controller output: ``x_d``."""

    def __init__(self, k: int):
        self.x_d = np.array([1.0, 0.5, float(k)])


def _telemetry(k: int) -> Float64MultiArray:
    sizes = [('scalars', 9), ('qdot_N', 4), ('pair_region', 8), ('pair_distance_m', 8)]
    layout = MultiArrayLayout(
        dim=[MultiArrayDimension(label=n, size=s, stride=4) for n, s in sizes], data_offset=0
    )
    return Float64MultiArray(layout=layout, data=[float(k)] * 29)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    parser = argparse.ArgumentParser()
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--seconds', type=float, default=0.0, help='0: until a signal')
    parser.add_argument('--report', type=int, default=100)
    parser.add_argument('--sim-stamps', action='store_true')
    parser.add_argument('--wait-subscribers', action='store_true')
    args = parser.parse_args(rclpy.utilities.remove_ros_args(argv)[1:])
    sent: dict[str, int] = {}
    state = {'k': 0, 'first': None, 'last': None}
    try:
        with rclpy.init(args=argv):
            node = Node('system_publisher')
            pubs = {
                name: node.create_publisher(cls, name, 1000)
                for name, cls in (
                    ('/clock', ClockMsg),
                    ('joint_states', JointState),
                    ('redundancy_controller/telemetry', Float64MultiArray),
                    ('ee_target', PointStamped),
                    ('joint_command', JointState),
                    ('obstacles', MarkerArray),
                    ('robot_markers', MarkerArray),
                    ('diagnostics', DiagnosticArray),
                    ('external_wrench', WrenchStamped),
                )
            }
            while args.wait_subscribers and not all(
                p.get_subscription_count() > 0 for p in pubs.values()
            ):
                rclpy.spin_once(node, timeout_sec=0.01)
            print('READY', flush=True)
            period_ns = int(round(1e9 / args.rate))

            def publish(name: str, msg) -> None:
                pubs[name].publish(msg)
                sent[node.resolve_topic_name(name)] = (
                    sent.get(node.resolve_topic_name(name), 0) + 1
                )

            def tick() -> None:
                k = state['k']
                sim_ns = k * period_ns
                wall_ns = time.time_ns()
                t_ns = sim_ns if args.sim_stamps else wall_ns
                state['first'] = state['first'] or wall_ns
                state['last'] = wall_ns
                q = np.array([float(k), 0.1, 0.2, 0.3])
                publish('/clock', clock_msg(sim_ns))
                publish('joint_states', conv.joint_state_msg(ORDER, t_ns, q, q * 0.1, q * 2.0))
                publish('redundancy_controller/telemetry', _telemetry(k))
                publish('ee_target', conv.ee_target_msg(_Target(k), t_ns))
                publish('joint_command', conv.command_msg(ORDER, t_ns, q, 'kinematic'))
                if k % 10 == 0:
                    spheres = SPHERES.at(k / args.rate)
                    publish('obstacles', conv.spheres_to_markers(spheres, t_ns, 'world'))
                if k % 33 == 0:
                    publish('robot_markers', conv.ellipsoid_markers(_Kin, t_ns, LINKS))
                if k % 100 == 0:
                    msg = WrenchStamped()
                    msg.header.stamp = conv.time_msg(t_ns)
                    msg.wrench.force.x = float(k)
                    publish('external_wrench', msg)
                if k % 1000 == 0:
                    values = {'tick': str(k)}
                    status = conv.diagnostic_status('publisher', 'OK', 'ok', values)
                    publish('diagnostics', conv.diagnostic_array(t_ns, [status]))
                state['k'] = k + 1
                if args.report and state['k'] % args.report == 0:
                    print(f'SENT {state["k"]}', flush=True)
                if args.seconds and state['k'] >= args.seconds * args.rate:
                    raise SystemExit(0)

            node.create_timer(period_ns * 1e-9, tick)
            try:
                rclpy.spin(node)
            except SystemExit:
                pass
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print(json.dumps({'sent': sent, 'first_ns': state['first'], 'last_ns': state['last']}),
          flush=True)  # fmt: skip
    return 0


if __name__ == '__main__':
    sys.exit(main())
