"""Switching the input type over DDS (realtime, Panda, orientation task): twist, pose, twist.

The controller starts on ``command_in.type: twist`` with ``task.orientation: true``. A twist
stream in ``panda_link0`` (the Panda's root link, fixed to the world), +y and turning about z,
moves the hand along +y and turns it about the world z axis (measured from ``joint_states``
with our own forward kinematics); ``~/switch_command_type`` 2 makes it follow a pose goal
(position and a turned orientation) while twists are warned about and ignored; an unknown value
(5) is warned about and ignored (still pose); 1 brings the twist back (+z). ``diagnostics``
carries the command type and the ``~/status`` code: each phase's type, and at the end the
stale status (7) that ``~/status`` reports. No timing is asserted.
"""

import numpy as np
import pinocchio as pin
from system_helpers import CONFIG_DIR, NodeProc, Observer, system_domain

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.messages.conversions import time_msg
from collidability_ros.runtime.msgs import (
    DiagnosticArray,
    Int8,
    JointState,
    PointStamped,
    PoseStamped,
    TwistStamped,
)

PANDA = CONFIG_DIR / 'panda_kinematic.yaml'
RATE_HZ = 250.0
TOPIC = 'redundancy_controller/'


class Hand:
    """The hand's pose from a joint state, with the Panda model of the parameter file."""

    def __init__(self):
        self.robot = load_scenario(PANDA).plant.robot
        self.data = self.robot.create_data()
        self.index = {
            name: self.robot.model.joints[self.robot.model.getJointId(name)].idx_q
            for name in self.robot.joint_names
        }

    def pose(self, msg: JointState) -> pin.SE3:
        q = pin.neutral(self.robot.model)
        for name, value in zip(msg.name, msg.position, strict=True):
            if name in self.index:
                q[self.index[name]] = value
        pin.framesForwardKinematics(self.robot.model, self.data, q)
        return self.data.oMf[self.robot.ee_frame_id].copy()


def _point(msg: PointStamped) -> np.ndarray:
    return np.array([msg.point.x, msg.point.y, msg.point.z])


def _values(msg: DiagnosticArray) -> dict[str, str]:
    status = [s for s in msg.status if s.name.startswith('redundancy_controller')]
    return {kv.key: kv.value for s in status for kv in s.values}


def _controller_values(msgs: list[DiagnosticArray]) -> list[dict[str, str]]:
    """The controller's key-values of each message of ``msgs`` that has a controller status."""
    return [values for values in map(_values, msgs) if values]


def test_switch_from_twist_to_pose_and_back_and_the_status_in_diagnostics():
    hand = Hand()
    domain = system_domain()
    observer = Observer(domain)
    targets = observer.record(PointStamped, 'ee_target')
    states = observer.record(JointState, 'joint_states')
    status = observer.record(Int8, TOPIC + 'status')
    diagnostics = observer.record(DiagnosticArray, 'diagnostics')
    twist_pub = observer.publisher(TwistStamped, TOPIC + 'delta_twist_cmds')
    pose_pub = observer.publisher(PoseStamped, TOPIC + 'pose_target_cmds')
    switch_pub = observer.publisher(Int8, TOPIC + 'switch_command_type')
    rt = ('--params-file', PANDA, '-p', 'timing.mode:=realtime')
    live = ('-p', 'command_in.type:=twist', '-p', 'task.orientation:=true')
    live += ('-p', f'control_rate_hz:={RATE_HZ}', '-p', 'diagnostics_rate_hz:=20.0')
    plant_rate = ('-p', f'joint_state_rate_hz:={RATE_HZ}')
    far = ('-p', 'obstacles.crossing.position_m:=[3.0,3.0,3.0]')
    far += ('-p', 'obstacles.crossing.velocity_m_s:=[0.0,0.0,0.0]')
    procs = [
        NodeProc('simulated_plant', domain, *rt, '-p', 'duration_s:=0.0', *plant_rate),
        NodeProc('redundancy_controller', domain, *rt, *live),
        NodeProc('obstacle_tracker', domain, '--params-file', PANDA, *far),
    ]
    controller = procs[1]

    def now():
        return time_msg(observer.node.get_clock().now().nanoseconds)

    def twist(frame: str, v, w=(0.0, 0.0, 0.0)) -> TwistStamped:
        msg = TwistStamped()
        msg.header.stamp, msg.header.frame_id = now(), frame
        t = msg.twist
        t.linear.x, t.linear.y, t.linear.z = v
        t.angular.x, t.angular.y, t.angular.z = w
        return msg

    def stream_until(msg_of, condition, what: str):
        def step():
            twist_pub.publish(msg_of())
            return condition()

        observer.spin_until(step, 60.0, what)

    def switch(value: int, line: str) -> None:
        switch_pub.publish(Int8(data=value))
        controller.wait_line(line, 30.0)

    def diagnosed(key: str, value: str, since: int):
        return lambda: any(_values(m).get(key) == value for m in diagnostics[since:])

    try:
        controller.wait_line('law,', 300.0)
        observer.spin_until(lambda: len(targets) > 10 and states, 60.0, 'control')
        start, M0 = _point(targets[-1]), hand.pose(states[-1])
        observer.spin_until(diagnosed('command_type', 'twist', 0), 30.0, 'twist diagnostics')

        # twist in panda_link0: +y, turning about z; then the stream stops (stale: 7)
        stream_until(
            lambda: twist('panda_link0', (0.0, 0.05, 0.0), (0.0, 0.0, 0.4)),
            lambda: _point(targets[-1])[1] - start[1] > 0.03,
            'the twist to move the target',
        )
        observer.spin_until(lambda: 7 in [m.data for m in status], 30.0, 'the stale status')

        def turned():  # measured hand orientation, relative to the start, in world
            return pin.log3(hand.pose(states[-1]).rotation @ M0.rotation.T)

        observer.spin_until(lambda: turned()[2] > 0.1, 60.0, 'the hand to turn about z')
        rot = turned()
        moved = _point(targets[-1]) - start
        assert moved[1] > 0.03 and abs(moved[0]) < 1e-6 and abs(moved[2]) < 1e-6, moved
        assert np.linalg.norm(rot[:2]) < 1e-3, rot  # about world z only
        print(f'twist: target +{moved[1]:.4f} m in y, hand turned {rot} rad')

        # pose: a goal with a position and an orientation turned back about z
        n_diag = len(diagnostics)
        switch(2, 'command type switched to pose')
        twist_pub.publish(twist('world', (0.05, 0.0, 0.0)))
        controller.wait_line('ignoring a twist command: the command type is pose', 30.0)
        M = hand.pose(states[-1])
        goal_p = _point(targets[-1]) + [0.0, -0.04, 0.03]
        goal_R = pin.exp3(np.array([0.0, 0.0, -0.2])) @ M.rotation
        goal = PoseStamped()
        goal.header.stamp, goal.header.frame_id = now(), 'world'
        goal.pose.position.x, goal.pose.position.y, goal.pose.position.z = goal_p
        quat = pin.Quaternion(goal_R).coeffs()
        o = goal.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in quat)
        pose_pub.publish(goal)

        def at_goal() -> bool:
            M = hand.pose(states[-1])
            p_err = np.linalg.norm(M.translation - goal_p)
            r_err = np.linalg.norm(pin.log3(goal_R @ M.rotation.T))
            on_target = np.linalg.norm(_point(targets[-1]) - goal_p) < 1e-6
            errors[:] = [p_err, r_err]
            return on_target and p_err < 2e-3 and r_err < 0.01

        errors = []

        observer.spin_until(at_goal, 60.0, 'the pose goal (position and orientation)')
        print(f'pose: at the goal within {errors[0]:.2e} m and {errors[1]:.2e} rad')
        observer.spin_until(diagnosed('command_type', 'pose', n_diag), 30.0, 'pose diagnostics')

        # an unknown value: warned about, ignored (still pose)
        n_diag = len(diagnostics)
        switch(5, r'~/switch_command_type 5: 1 twist or 2 pose')
        # (the plant and the tracker publish on diagnostics too: only the controller's count)
        observer.spin_until(
            lambda: len(_controller_values(diagnostics[n_diag:])) > 2, 30.0, 'diagnostics'
        )
        assert _controller_values(diagnostics[n_diag:])[-1]['command_type'] == 'pose'

        # back to twist: +z in world
        n_diag, n_status = len(diagnostics), len(status)
        switch(1, 'command type switched to twist')
        z0 = _point(targets[-1])[2]
        stream_until(
            lambda: twist('world', (0.0, 0.0, 0.04)),
            lambda: _point(targets[-1])[2] - z0 > 0.02,
            'the twist again',
        )
        observer.spin_until(
            lambda: 7 in [m.data for m in status[n_status:]], 30.0, 'the stale status again'
        )

        def stale_at_last() -> bool:
            # (a gap in the stream on a loaded machine makes a stale status that a late twist
            # ends: the last status and the controller's last diagnostics must both be 7)
            last = _controller_values(diagnostics[n_diag:])
            return status[-1].data == 7 and bool(last) and last[-1].get('status') == '7'

        observer.spin_until(stale_at_last, 30.0, 'the stale status diagnosed')
    finally:
        for proc in procs:
            proc.kill()
        observer.close()
    last = _controller_values(diagnostics)[-1]
    assert last['command_type'] == 'twist', last
    assert last['status'] == str(status[-1].data) == '7', (last, status[-1].data)
    published = {str(m.data) for m in status}
    ours = [v for v in map(_values, diagnostics) if 'status' in v]
    reported = {v['status'] for v in ours} - {'None'}  # None: before the first step
    assert reported <= published, (reported, published)
