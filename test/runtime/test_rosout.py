"""``/rosout`` and ``/parameter_events`` of a node on the standalone runtime (issue 20, item 4).

Read by plain Cyclone DDS readers with hand-written ``rcl_interfaces`` types, as a stock
``ros2 topic echo /rosout`` or rqt_console would read them: ``rcl_interfaces/msg/Log`` with the
fields rcl's ``rcl_logging_rosout_output_handler`` fills (``rcl/src/rcl/logging_rosout.c``:
system-time stamp, severity, logger name, message, file, function, line) on
``rcl_qos_profile_rosout_default`` (transient local: a reader that joins late still gets the
start-up lines), and ``rcl_interfaces/msg/ParameterEvent`` as rclpy's ``Node._set_parameters``
publishes one (``node`` the fully qualified name, each declared parameter in
``new_parameters``).
"""

from pathlib import Path
import sys
import time

from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from dds_helpers import REPO, Proc, new_domain, take_until
from param_client import PARAMETER_EVENTS_QOS, ROSOUT_QOS, Log_, ParameterEvent_, python_value

from collidability_ros.core.config.params import TRACKER
from collidability_ros.runtime.dds.discovery import loopback_environment

PARAMS_FILE = Path(REPO) / 'config' / 'paper_kinematic.yaml'


def test_start_up_line_reaches_rosout_and_declarations_reach_parameter_events():
    domain = new_domain()
    participant = DomainParticipant(domain)
    events = DataReader(
        participant,
        Topic(participant, 'rt/parameter_events', ParameterEvent_),
        qos=PARAMETER_EVENTS_QOS,
    )
    before_ns = time.time_ns()
    proc = Proc(
        [
            sys.executable,
            '-m',
            'collidability_ros.nodes.obstacle_tracker',
            '--ros-args',
            '--params-file',
            str(PARAMS_FILE),
        ],
        loopback_environment(domain),
    )
    try:
        declared: dict[str, object] = {}
        wanted = {s.name for s in TRACKER.params} | {'use_sim_time'}

        def accept(event):
            if event.node == '/obstacle_tracker':
                declared.update((p.name, python_value(p.value)) for p in event.new_parameters)
            return True if wanted <= set(declared) else None

        assert take_until(participant, events, accept, timeout=60.0), sorted(declared)
        assert declared['publish_rate_hz'] == 100.0 and declared['use_sim_time'] is False
        # a reader that joins after the line was logged (transient local)
        assert proc.wait_line('[INFO]', timeout=60.0) is not None, proc.text
        rosout = DataReader(participant, Topic(participant, 'rt/rosout', Log_), qos=ROSOUT_QOS)
        line = take_until(
            participant,
            rosout,
            lambda log: log if 'scripted source' in log.msg else None,
            timeout=30.0,
        )
        assert line is not None, proc.text
        assert (line.level, line.name) == (20, 'obstacle_tracker')  # Log.INFO
        assert line.file.endswith('obstacle_tracker.py') and line.function == '__init__'
        assert line.line > 0
        stamp_ns = line.stamp.sec * 10**9 + line.stamp.nanosec
        assert before_ns <= stamp_ns <= time.time_ns()  # system time, as rcutils
    finally:
        proc.stop()
    assert proc.proc.returncode == 0, proc.text
