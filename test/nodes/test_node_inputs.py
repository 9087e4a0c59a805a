"""Malformed and stale input: each node warns naming the problem and keeps running.

The controller (realtime) is fed valid ``joint_states`` and ``obstacles`` from the test
process, then one malformed or stale input at a time: it must warn naming the problem, publish
its safe command (zero velocity; gravity compensation with damping for the dynamic law) while
the input stays bad, and control again once valid input returns. The plant and the tracker
ignore malformed commands, wrenches and detections with a warning and keep publishing.
"""

import signal
import time

import numpy as np
import pytest
from system_helpers import DYNAMIC, KINEMATIC, NodeProc, Observer, system_domain

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.laws.dynamic_law import gravity_compensation_with_damping
from collidability_ros.messages import conversions as conv
from collidability_ros.nodes.common import RELIABLE
from collidability_ros.runtime import rclpy
from collidability_ros.runtime.msgs import JointState, Marker, MarkerArray, WrenchStamped

REALTIME = ('-p', 'timing.mode:=realtime')


class Feed:
    """Publishes ``joint_states`` and ``obstacles`` every 5 ms while the test waits."""

    def __init__(self, observer: Observer, scenario):
        self.observer = observer
        self.scenario = scenario
        self.order = conv.JointOrder(scenario.controller.robot.joint_names)
        self.q = np.array(scenario.plant.q0)
        self.v = np.zeros(scenario.controller.robot.nv)
        self.js_pub = observer.publisher(JointState, 'joint_states', RELIABLE)
        self.obs_pub = observer.publisher(MarkerArray, 'obstacles', RELIABLE)
        self.joint_states = self.valid_joint_states
        self.obstacles = self.valid_obstacles

    def now(self) -> int:
        return self.observer.node.get_clock().now().nanoseconds

    def valid_joint_states(self, t_ns: int) -> JointState:
        return conv.joint_state_msg(self.order, t_ns, self.q, self.v, np.zeros_like(self.v))

    def valid_obstacles(self, t_ns: int) -> MarkerArray:
        return conv.spheres_to_markers(self.scenario.tracker.scripted, t_ns, 'world')

    def spin_until(self, condition, timeout: float = 20.0, what: str = 'condition'):
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f'timed out waiting for {what}')
            t_ns = self.now()
            if self.joint_states is not None:
                self.js_pub.publish(self.joint_states(t_ns))
            if self.obstacles is not None:
                self.obs_pub.publish(self.obstacles(t_ns))
            rclpy.spin_once(self.observer.node, timeout_sec=0.005)


def _edit(make, change):
    """A message factory: ``make(t_ns)`` then ``change(msg, t_ns)``."""

    def factory(t_ns):
        msg = make(t_ns)
        change(msg, t_ns)
        return msg

    return factory


def _set(obj, **values):
    for key, value in values.items():
        setattr(obj, key, value)


NAN, INF = float('nan'), float('inf')
JOINT_STATE_CASES = {
    'nan_position': (lambda m, t: _set(m, position=[NAN] + m.position[1:]), 'NaN or Inf'),
    'inf_velocity': (lambda m, t: _set(m, velocity=m.velocity[:3] + [INF]), 'NaN or Inf'),
    'wrong_length': (lambda m, t: _set(m, position=m.position[:3]), 'expected 4 values'),
    # An extra name is ignored (a real robot's fingers); the joint it replaced is then missing.
    'unknown_name': (lambda m, t: _set(m, name=m.name[:3] + ['elbow']), 'missing joints'),
    'empty_arrays': (lambda m, t: _set(m, name=[], position=[], velocity=[]), 'empty joint name'),
    'future_stamp': (lambda m, t: _set(m.header, stamp=conv.time_msg(t + 5 * 10**9)), 'future'),
}


def _nan_centre(m, t):
    m.markers[0].pose.position.x = float('nan')


def _arrow_points(m, t):
    m.markers[1].points = m.markers[1].points[:1]


def _future(m, t):
    for marker in m.markers:
        marker.header.stamp = conv.time_msg(t + 5 * 10**9)


OBSTACLE_CASES = {
    'nan_centre': (_nan_centre, 'NaN/Inf'),
    'arrow_points': (_arrow_points, 'expected 2 points'),
    'no_arrow': (lambda m, t: _set(m, markers=m.markers[::2]), 'no ARROW marker'),
    'empty_array': (lambda m, t: _set(m, markers=[]), 'empty MarkerArray'),
    'future_stamp': (_future, 'future'),
}


def _zero(msg) -> bool:
    return len(msg.velocity) == 4 and not any(msg.velocity)


@pytest.fixture(scope='class')
def kinematic_controller():
    domain = system_domain()
    observer = Observer(domain)
    commands = observer.record(JointState, 'joint_command')
    proc = NodeProc('redundancy_controller', domain, '--params-file', KINEMATIC, *REALTIME)
    feed = Feed(observer, load_scenario(KINEMATIC))
    try:
        feed.spin_until(lambda: any(not _zero(c) for c in commands), 60.0, 'a first command')
        yield feed, commands, proc
        assert proc.signal(signal.SIGINT) == 0, proc.text
    finally:
        proc.kill()
        observer.close()


def _bad_then_good(feed, commands, proc, expected: str) -> None:
    """Safe commands while the input is bad and a warning naming it; control after."""
    start = len(commands)
    feed.spin_until(lambda: sum(map(_zero, commands[start:])) >= 3, 10.0, 'safe commands')
    feed.spin_until(lambda: expected in proc.text, 10.0, f'a warning with {expected!r}')
    first_safe = start + next(i for i, c in enumerate(commands[start:]) if _zero(c))
    assert all(_zero(c) for c in commands[first_safe:]), 'a non-safe command while input is bad'
    warning = [line for line in proc.output if expected in line][-1]
    assert '[WARN]' in warning and 'safe command' in warning, warning
    feed.joint_states, feed.obstacles = feed.valid_joint_states, feed.valid_obstacles
    resume = len(commands)
    feed.spin_until(lambda: any(not _zero(c) for c in commands[resume:]), 10.0, 'control back')
    assert proc.proc.poll() is None, proc.text


class TestKinematicController:
    """One realtime controller process for all cases (class-scoped fixture)."""

    @pytest.mark.parametrize('case', JOINT_STATE_CASES)
    def test_malformed_joint_states(self, kinematic_controller, case):
        feed, commands, proc = kinematic_controller
        change, expected = JOINT_STATE_CASES[case]
        feed.joint_states = _edit(feed.valid_joint_states, change)
        _bad_then_good(feed, commands, proc, expected)

    @pytest.mark.parametrize('case', OBSTACLE_CASES)
    def test_malformed_obstacles(self, kinematic_controller, case):
        feed, commands, proc = kinematic_controller
        change, expected = OBSTACLE_CASES[case]
        feed.obstacles = _edit(feed.valid_obstacles, change)
        _bad_then_good(feed, commands, proc, expected)

    @pytest.mark.parametrize('topic', ['joint_states', 'obstacles'])
    def test_stale_input(self, kinematic_controller, topic):
        feed, commands, proc = kinematic_controller
        setattr(feed, topic, None)  # stop publishing it
        _bad_then_good(feed, commands, proc, f'stale {topic}')


def test_dynamic_controller_safe_command_is_gravity_compensation_with_damping():
    scenario = load_scenario(DYNAMIC)
    domain = system_domain()
    observer = Observer(domain)
    commands = observer.record(JointState, 'joint_command')
    # With gravity (as a real arm has), so that the safe torque is not only damping.
    gravity = ('-p', 'robot.gravity_m_s2:=[0.0, 0.0, -9.81]')
    proc = NodeProc('redundancy_controller', domain, '--params-file', DYNAMIC, *REALTIME, *gravity)
    feed = Feed(observer, scenario)
    feed.v = np.array([0.1, -0.2, 0.3, 0.0])
    try:
        feed.spin_until(lambda: commands, 60.0, 'a first command')
        feed.obstacles = _edit(feed.valid_obstacles, _nan_centre)
        start = len(commands)
        robot = scenario.controller.robot
        robot.model.gravity.linear = np.array([0.0, 0.0, -9.81])
        safe = gravity_compensation_with_damping(
            robot.model, robot.create_data(), feed.q, feed.v, 20.0, 300.0
        ).tau
        assert np.linalg.norm(safe + 20.0 * feed.v) > 1.0  # gravity matters here

        def safe_seen():
            return any(np.allclose(c.effort, safe, atol=1e-9) for c in commands[start:])

        feed.spin_until(safe_seen, 10.0, 'the safe torque')
        # The log line may reach our pipe reader after the command reached the observer.
        feed.spin_until(lambda: 'malformed obstacles' in proc.text, 10.0, 'the warning')
        assert proc.signal(signal.SIGTERM) == 0, proc.text
    finally:
        proc.kill()
        observer.close()


def test_plant_and_tracker_ignore_malformed_input_and_keep_publishing():
    scenario = load_scenario(KINEMATIC)
    domain = system_domain()
    observer = Observer(domain)
    states = observer.record(JointState, 'joint_states', 10)
    obstacles = observer.record(MarkerArray, 'obstacles', 10)
    # Unbounded: the test stops it (a bounded run could end before the last bad input).
    plant = NodeProc(
        'simulated_plant', domain, '--params-file', KINEMATIC, *REALTIME, '-p', 'duration_s:=0.0'
    )
    tracker = NodeProc(
        'obstacle_tracker', domain, '--params-file', KINEMATIC, '-p', 'source:=detections'
    )
    command_pub = observer.publisher(JointState, 'joint_command', RELIABLE)
    wrench_pub = observer.publisher(WrenchStamped, 'external_wrench', 10)
    detection_pub = observer.publisher(MarkerArray, 'obstacle_detections', RELIABLE)
    order = conv.JointOrder(scenario.plant.robot.joint_names)
    try:
        observer.spin_until(lambda: states and obstacles, 60.0, 'both nodes publishing')
        # Bad input only after the nodes' readers have matched our writers (a sample written
        # before the match is lost; seen on a loaded machine): the bad wrench and detections
        # are sent once, the bad commands again until the plant logs them (below).
        for pub in (command_pub, wrench_pub, detection_pub):
            observer.spin_until(lambda p=pub: p.get_subscription_count() > 0, 30.0, pub.topic)

        def command(t_ns, velocity, names=order.names):
            msg = JointState(name=list(names), velocity=list(velocity))
            msg.header.stamp = conv.time_msg(t_ns)
            return msg

        def now():
            return observer.node.get_clock().now().nanoseconds

        bad_commands = {
            'NaN or Inf': lambda t: command(t, [float('nan'), 0.0, 0.0, 0.0]),
            'expected 4 values': lambda t: command(t, [0.1, 0.0]),
            'unknown joint names': lambda t: command(t, [0.1] * 4, ['a', 'b', 'c', 'd']),
            'empty joint name array': lambda t: command(t, [], []),
            'in the future': lambda t: command(t + 10**9, [0.1, 0.0, 0.0, 0.0]),
        }
        for expected, make in bad_commands.items():
            sent_s = [-1.0]

            def logged(expected=expected, make=make, sent_s=sent_s):
                # Sent again every half second until the plant logs it: the writer matching the
                # plant's reader does not mean the reader has matched the writer yet.
                if expected in plant.text:
                    return True
                if time.monotonic() - sent_s[0] > 0.5:
                    command_pub.publish(make(now()))
                    sent_s[0] = time.monotonic()
                return False

            observer.spin_until(logged, 30.0, expected, lambda: f'plant:\n{plant.text[-3000:]}')
        bad_wrench = WrenchStamped()
        bad_wrench.header.frame_id = 'camera'
        wrench_pub.publish(bad_wrench)
        observer.spin_until(lambda: 'external_wrench.header.frame_id' in plant.text, 10.0)
        # still running: a valid command moves the (velocity-controlled) arm
        count = len(states)

        def moving():
            command_pub.publish(command(now(), [0.1, 0.0, 0.0, 0.0]))
            return any(s.velocity[0] == 0.1 for s in states[count:])

        observer.spin_until(moving, 10.0, 'the valid command applied')

        def detection(t_ns, x, scale=0.5):
            sphere = Marker(ns='camera', id=3, type=Marker.SPHERE, action=Marker.ADD)
            sphere.header.stamp, sphere.header.frame_id = conv.time_msg(t_ns), 'world'
            sphere.pose.position.x = x
            sphere.scale.x = sphere.scale.y = sphere.scale.z = scale
            return MarkerArray(markers=[sphere])

        detection_pub.publish(detection(now(), float('inf')))
        observer.spin_until(lambda: 'NaN/Inf' in tracker.text, 10.0, 'the NaN warning')
        bad_scale = detection(now(), 1.0)
        bad_scale.markers[0].scale.z = 0.2
        detection_pub.publish(bad_scale)
        observer.spin_until(lambda: 'equal diameters' in tracker.text, 10.0, 'scale warning')
        count = len(obstacles)

        def tracked():
            detection_pub.publish(detection(now(), 1.0))
            return any(m.markers[0].type == Marker.SPHERE for m in obstacles[count:])

        observer.spin_until(tracked, 10.0, 'the valid detection tracked')
        for proc in (plant, tracker):
            observer.spin_until(lambda proc=proc: '[WARN]' in proc.text, 10.0, 'a warning')
            assert proc.signal(signal.SIGINT) == 0, proc.text
    finally:
        plant.kill()
        tracker.kill()
        observer.close()
