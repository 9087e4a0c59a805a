"""Twist input over DDS (realtime, Panda): a stream that stops decelerates within the bound.

The controller on ``command_in.type: twist`` gets a +y twist at 50 Hz, then nothing: its
desired end-effector velocity (from consecutive ``ee_target`` points, one per control period)
never changes by more than ``max_acceleration_m_s2 * dt`` per period, ends at rest, ``~/status``
reports the stale command (7), and the arm comes to rest. A twist in an unknown frame is
ignored with a warning naming the frame. No timing is asserted.
"""

import numpy as np
from system_helpers import CONFIG_DIR, NodeProc, Observer, system_domain

from collidability_ros.messages.conversions import time_msg
from collidability_ros.runtime.msgs import Int8, JointState, PointStamped, TwistStamped

PANDA = CONFIG_DIR / 'panda_kinematic.yaml'
RATE_HZ = 250.0
ACCEL_M_S2 = 0.5
SPEED_M_S = 0.05


def _ns(stamp) -> int:
    return stamp.sec * 10**9 + stamp.nanosec


def test_a_stopped_twist_stream_halts_smoothly_and_an_unknown_frame_is_ignored():
    domain = system_domain()
    observer = Observer(domain)
    targets = observer.record(PointStamped, 'ee_target')
    states = observer.record(JointState, 'joint_states')
    status = observer.record(Int8, 'redundancy_controller/status')
    twist_pub = observer.publisher(TwistStamped, 'redundancy_controller/delta_twist_cmds')
    rt = ('--params-file', PANDA, '-p', 'timing.mode:=realtime')
    live = ('-p', 'command_in.type:=twist', '-p', f'control_rate_hz:={RATE_HZ}')
    live += ('-p', f'command_in.max_acceleration_m_s2:={ACCEL_M_S2}')
    procs = [
        NodeProc(
            'simulated_plant',
            domain,
            *rt,
            '-p',
            'duration_s:=0.0',
            '-p',
            f'joint_state_rate_hz:={RATE_HZ}',
        ),
        NodeProc('redundancy_controller', domain, *rt, *live),
        # a sphere far away: the controller needs an obstacle state to act
        NodeProc(
            'obstacle_tracker',
            domain,
            '--params-file',
            PANDA,
            '-p',
            'obstacles.crossing.position_m:=[3.0,3.0,3.0]',
            '-p',
            'obstacles.crossing.velocity_m_s:=[0.0,0.0,0.0]',
        ),
    ]
    controller = procs[1]

    def twist(frame: str, vy: float) -> TwistStamped:
        msg = TwistStamped()
        msg.header.stamp = time_msg(observer.node.get_clock().now().nanoseconds)
        msg.header.frame_id = frame
        msg.twist.linear.y = vy
        return msg

    try:
        controller.wait_line('law,', 300.0)
        observer.spin_until(lambda: len(targets) > 10, 60.0, 'control')
        twist_pub.publish(twist('camera_link', SPEED_M_S))
        controller.wait_line("ignoring delta_twist_cmds in frame 'camera_link'", 30.0)
        sent = [0]

        def stream() -> bool:  # one twist per call (every ~20 ms), 100 of them
            twist_pub.publish(twist('world', SPEED_M_S))
            sent[0] += 1
            return sent[0] >= 100

        observer.spin_until(stream, 60.0, 'the stream')
        n_moving = len(targets)
        observer.spin_until(lambda: 7 in [m.data for m in status], 30.0, 'the stale status')
        observer.spin_until(lambda: len(targets) > n_moving + 2 * RATE_HZ, 60.0, 'the halt')
    finally:
        for proc in procs:
            proc.kill()
        observer.close()
    # per control period: desired velocity from consecutive ee_target points
    stamps = sorted({_ns(m.header.stamp): m for m in targets}.items())
    t = np.array([s for s, _ in stamps]) * 1e-9
    x = np.array([[m.point.x, m.point.y, m.point.z] for _, m in stamps])
    dt = 1.0 / RATE_HZ
    v = np.diff(x, axis=0) / dt  # one sample per control step (missed ticks are not steps)
    consecutive = np.diff(t) < 1.5 * dt
    dv = np.linalg.norm(np.diff(v, axis=0), axis=1)[consecutive[1:] & consecutive[:-1]]
    speeds = np.linalg.norm(v, axis=1)
    assert speeds.max() > 0.5 * SPEED_M_S, 'the twist never moved the target'
    assert speeds.max() <= SPEED_M_S * (1 + 1e-6) + 1e-9
    assert dv.max() <= ACCEL_M_S2 * dt * (1 + 1e-6) + 1e-9
    assert speeds[-1] == 0.0
    last = states[-1]
    assert np.max(np.abs(last.velocity)) < 1e-3, last.velocity
    assert [m.data for m in status][-1] == 7
