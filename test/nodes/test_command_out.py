"""ros2_control outputs over DDS: Float64MultiArray in a shuffled joint order, zeros on SIGTERM.

- Lockstep: controller on ``command_out.type: float64_multi_array`` with a shuffled
  ``command_out.joints``, plant on the same ``command_in``: the states equal the in-process
  simulator's (which equals the JointState run, test_lockstep.py) to 1e-9 at every tick.
- Realtime: a plain Cyclone DDS reader (no code of ours) of ``rt/forward/commands`` sees the
  controller's last message after SIGTERM: all zeros (forward controllers hold the last one).
"""

from dataclasses import dataclass
import signal
import time

from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, sequence, uint32
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
import numpy as np
from system_helpers import KINEMATIC, NodeProc, Observer, lockstep_stamps, stamp_ns, system_domain

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.simulation.simulator import simulate
from collidability_ros.runtime.msgs import JointState

DURATION_S = 0.3
SHUFFLED = "['joint3','joint1','joint4','joint2']"


def test_float64_multi_array_in_a_shuffled_order_drives_the_plant_as_joint_state():
    domain = system_domain()
    observer = Observer(domain)
    states = observer.record(JointState, 'joint_states')
    out = ('-p', 'command_out.type:=float64_multi_array', '-p', f'command_out.joints:={SHUFFLED}')
    out += ('-p', 'command_out.topic:=forward/commands')
    inp = ('-p', 'command_in.type:=float64_multi_array', '-p', f'command_in.joints:={SHUFFLED}')
    inp += ('-p', 'command_in.topic:=forward/commands')
    sim = ('--params-file', KINEMATIC, '-p', 'use_sim_time:=true')
    procs = [
        NodeProc('obstacle_tracker', domain, *sim),
        NodeProc('redundancy_controller', domain, *sim, *out),
        NodeProc(
            'simulated_plant',
            domain,
            '--params-file',
            KINEMATIC,
            *inp,
            '-p',
            f'duration_s:={DURATION_S}',
        ),
    ]
    try:
        plant = procs[2]
        observer.spin_until(lambda: plant.proc.poll() is not None, 120.0, 'the plant to finish')
        assert plant.wait() == 0, plant.text
        assert 'lockstep: no joint_command' not in plant.text, plant.text
        observer.spin_until_stamps(['joint_states'], len(lockstep_stamps(DURATION_S)))
    finally:
        for proc in procs:
            proc.kill()
        observer.close()
    result = simulate(load_scenario(KINEMATIC), DURATION_S)
    by_stamp = {stamp_ns(m.header.stamp): m for m in states}
    ticks = [round(t * 1e9) for t in result.t_s]
    assert sorted(by_stamp) == ticks
    q = np.array([by_stamp[t].position for t in ticks])
    v = np.array([by_stamp[t].velocity for t in ticks])
    np.testing.assert_allclose(q, result.q, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(v, result.qdot, rtol=0.0, atol=1e-9)


@dataclass
class MultiArrayDimension_(IdlStruct, typename='std_msgs::msg::dds_::MultiArrayDimension_'):  # noqa: N801
    label: str
    size: uint32
    stride: uint32


@dataclass
class MultiArrayLayout_(IdlStruct, typename='std_msgs::msg::dds_::MultiArrayLayout_'):  # noqa: N801
    dim: sequence[MultiArrayDimension_]
    data_offset: uint32


@dataclass
class Float64MultiArray_(IdlStruct, typename='std_msgs::msg::dds_::Float64MultiArray_'):  # noqa: N801
    layout: MultiArrayLayout_
    data: sequence[float64]


def test_sigterm_leaves_zeros_as_the_last_velocity_command():
    domain = system_domain()
    participant = DomainParticipant(domain)
    topic = Topic(participant, 'rt/forward/commands', Float64MultiArray_)
    reader = DataReader(
        participant, topic, qos=Qos(Policy.Reliability.Reliable(10**9), Policy.History.KeepAll)
    )
    waitset = WaitSet(participant)
    waitset.attach(ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any))
    out = (
        '-p',
        'command_out.type:=float64_multi_array',
        '-p',
        'command_out.topic:=forward/commands',
    )
    inp = (
        '-p',
        'command_in.type:=float64_multi_array',
        '-p',
        'command_in.topic:=forward/commands',
    )
    rt = ('--params-file', KINEMATIC, '-p', 'timing.mode:=realtime')
    procs = [
        NodeProc('obstacle_tracker', domain, '--params-file', KINEMATIC),
        NodeProc('redundancy_controller', domain, *rt, *out),
        NodeProc('simulated_plant', domain, *rt, *inp, '-p', 'duration_s:=0.0'),
    ]
    samples = []
    try:
        controller = procs[1]
        controller.wait_line('law,', 120.0)
        deadline = time.monotonic() + 60.0
        # wait until the arm moves: some non-zero commands arrived
        while sum(bool(np.any(np.array(s.data) != 0.0)) for s in samples) < 20:
            assert time.monotonic() < deadline, controller.text
            waitset.wait(10**9)
            samples += reader.take(N=1000)
        assert controller.signal(signal.SIGTERM) == 0, controller.text
        while waitset.wait(2 * 10**9) > 0:  # until the writer has been silent for 2 s
            samples += reader.take(N=1000)
    finally:
        for proc in procs:
            proc.kill()
    assert len(samples) > 20
    np.testing.assert_array_equal(samples[-1].data, np.zeros(4))
