"""Live tuning of a running controller (issue 20, item 2; ``nodes/live_parameters.py``).

The controller, plant and tracker run as processes (realtime, the paper's kinematic file with
the safety filter on); ``set_parameters`` comes from a plain Cyclone client laid out as
rmw_cyclonedds puts a request on the wire (what ``ros2 param set`` sends), and the effect is
read where a user reads it: the ``get_parameters`` answer, the controller's ``diagnostics``
(``parameter_updates``, ``last_update``, counted when the next control step swaps the new
settings in) and ``/parameter_events`` (``changed_parameters``, as rclpy's
``Node._set_parameters`` publishes them).
"""

from pathlib import Path
import signal
import sys

from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
import pytest
from system_helpers import KINEMATIC, NodeProc, Observer, system_domain

sys.path.insert(0, str(Path(__file__).parents[1] / 'runtime'))  # the plain parameter client
from dds_helpers import take_until  # noqa: E402
from param_client import (  # noqa: E402
    PARAMETER_EVENTS_QOS,
    ParamClient,
    ParameterEvent_,
    python_value,
)

from collidability_ros.nodes.live_parameters import CONTROLLER_TUNABLE  # noqa: E402
from collidability_ros.runtime.msgs import DiagnosticArray  # noqa: E402

NODE = 'redundancy_controller'
SAFETY = ('-p', 'safety.enabled:=true')


@pytest.fixture(scope='module')
def system():
    """Tracker, controller (safety filter on) and plant in realtime; a client; an observer."""
    domain = system_domain()
    common = ('--params-file', str(KINEMATIC), '-p', 'timing.mode:=realtime')
    procs = [
        NodeProc('obstacle_tracker', domain, '--params-file', str(KINEMATIC)),
        NodeProc(NODE, domain, *common, *SAFETY),
        NodeProc('simulated_plant', domain, *common, '-p', 'duration_s:=0.0'),
    ]
    participant = DomainParticipant(domain)
    observer = Observer(domain)
    try:
        procs[1].wait_line(r'kinematic law', timeout=90.0)
        yield participant, ParamClient(participant, f'/{NODE}'), observer, procs
    finally:
        observer.close()
        # SIGINT to every node, then SIGKILL to any left, before a slow exit is reported: a
        # failed wait must not leave the others running (a plant left so published on its
        # domain for hours and disturbed a later run's test that drew the same domain).
        running = [proc for proc in procs if proc.proc.poll() is None]
        for proc in running:
            proc.proc.send_signal(signal.SIGINT)
        try:
            for proc in running:
                proc.wait()
        finally:
            for proc in procs:
                proc.kill()


def _diagnostics(observer, store, key: str, wanted: str) -> dict:
    """The controller's next diagnostics whose ``key`` holds ``wanted``."""

    def found():
        for array in store:
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name.startswith(NODE) and wanted in values.get(key, ''):
                    return values
        return None

    return observer.spin_until(found, 30.0, f'diagnostics with {key}={wanted}')


def test_a_gain_set_at_run_time_is_applied_at_the_next_step_and_reported(system):
    participant, client, observer, _ = system
    diagnostics = observer.record(DiagnosticArray, '/diagnostics', 50)
    events = DataReader(
        participant,
        Topic(participant, 'rt/parameter_events', ParameterEvent_),
        qos=PARAMETER_EVENTS_QOS,
    )
    client.names()  # the services are matched before the set
    (result,) = client.set_named({'alpha_measure': -0.3})
    assert (result.successful, result.reason) == (True, ''), result.reason
    assert python_value(client.get(['alpha_measure'])[0]) == -0.3
    values = _diagnostics(observer, diagnostics, 'last_update', 'alpha_measure=-0.3')
    assert int(values['parameter_updates']) >= 1

    def changed(event):
        if event.node == f'/{NODE}':
            for p in event.changed_parameters:
                if p.name == 'alpha_measure':
                    return python_value(p.value)
        return None

    assert take_until(participant, events, changed) == -0.3


def test_several_tunables_at_once_and_the_safety_filter_margins(system):
    _, client, observer, _ = system
    diagnostics = observer.record(DiagnosticArray, '/diagnostics', 50)
    update = {
        'safety.margin_m': 0.05,
        'safety.gain_per_s': 8.0,
        'kinematic.position_gain_per_s': 15.0,
        'command_in.max_speed_m_s': 0.2,
        'joint_state_timeout_s': 0.2,
    }
    results = client.set_named(update)
    assert all(r.successful for r in results), [r.reason for r in results]
    got = dict(zip(update, map(python_value, client.get(list(update))), strict=True))
    assert got == update
    # set_parameters sets them one by one in one service call: one step applies them all
    values = _diagnostics(observer, diagnostics, 'last_update', 'joint_state_timeout_s=0.2')
    assert all(f'{n}={v!r}' in values['last_update'] for n, v in update.items()), values


def test_a_bad_value_is_refused_with_the_start_up_line_and_the_old_value_kept(system):
    _, client, _, _ = system
    before = python_value(client.get(['kinematic.position_gain_per_s'])[0])
    (result,) = client.set_named({'kinematic.position_gain_per_s': 0.0})  # K_p > 0
    assert not result.successful
    assert result.reason.count('\n') == 0
    assert 'got 0.0; allowed: double > 0' in result.reason, result.reason
    assert python_value(client.get(['kinematic.position_gain_per_s'])[0]) == before
    # the same value given at start-up: the same line, as the node's one fatal line
    proc = NodeProc(
        NODE,
        system_domain(),
        '--params-file',
        str(KINEMATIC),
        '-p',
        'kinematic.position_gain_per_s:=0.0',
    )
    try:
        assert proc.wait(90.0) == 2, proc.text
    finally:
        proc.kill()
    (fatal,) = [line for line in proc.output if '[FATAL]' in line]
    # the same line but for where the value came from ('in -p ...' / 'in set_parameters')
    head = f"invalid parameter '{NODE}.kinematic.position_gain_per_s' in "
    assert fatal.split(']: ', 1)[1].startswith(head + '-p '), fatal
    assert result.reason.startswith(head + 'set_parameters: '), result.reason
    assert fatal.rstrip('\n').split(': ', 2)[-1] == result.reason.split(': ', 1)[1], fatal


def test_a_cross_parameter_rule_refuses_the_whole_set(system):
    _, client, _, _ = system
    before = python_value(client.get(['safety.margin_m'])[0])
    (result,) = client.set_named({'safety.margin_m': 0.5})  # d_s must stay below d_i (0.3)
    assert not result.successful
    head = f"invalid parameter '{NODE}.safety.margin_m' in set_parameters"
    assert result.reason.startswith(head), result.reason
    assert 'got 0.5' in result.reason
    assert 'safety.influence_distance_m' in result.reason
    assert python_value(client.get(['safety.margin_m'])[0]) == before


@pytest.mark.parametrize(
    ('name', 'value', 'why'),
    [
        ('law', 'dynamic', 'chooses the law'),
        ('robot.urdf', 'panda', 'robot model'),
        ('control_rate_hz', 500.0, 'period and timers'),
        ('command_out.topic', 'commands', 'publishers'),
        ('timing.mode', 'lockstep', 'scheduled'),
    ],
)
def test_structural_parameters_are_read_only_with_the_reason(system, name, value, why):
    _, client, _, _ = system
    before = python_value(client.get([name])[0])
    (result,) = client.set_named({name: value})
    assert not result.successful
    assert result.reason.startswith(f"parameter '{NODE}.{name}' is read-only while the node runs")
    assert why in result.reason and 'restart the node' in result.reason
    assert python_value(client.get([name])[0]) == before


def test_descriptors_say_which_parameters_can_change(system):
    _, client, _, _ = system
    names = ['alpha_measure', 'law', 'safety.margin_m']
    tunable, law, margin = client.describe(names)
    assert 'settable while the node runs' in tunable.additional_constraints
    assert 'read-only while the node runs' in law.additional_constraints
    assert 'settable while the node runs' in margin.additional_constraints
    assert not tunable.read_only and set(CONTROLLER_TUNABLE) >= {'alpha_measure'}


def test_retune_swaps_new_frozen_configs_into_the_running_controller():
    """No DDS: the swap itself (what the node does at the start of its next step)."""
    from dataclasses import replace

    import yaml

    from collidability_ros.core.config.params import CONTROLLER, flatten
    from collidability_ros.core.config.scenario import controller_settings
    from collidability_ros.core.control.control_inputs import ControlInputs
    from collidability_ros.core.control.controller import RedundancyController
    from collidability_ros.nodes.live_parameters import (
        build_controller_settings,
        retune_controller,
    )

    section = yaml.safe_load(KINEMATIC.read_text())[NODE]['ros__parameters']
    values = CONTROLLER.resolve(dict(flatten(section), **{'safety.enabled': True}))
    settings = controller_settings(values)
    controller = RedundancyController(settings.robot, settings.controller)
    inputs = ControlInputs(False, settings.joint_state_timeout_s, settings.obstacle_timeout_s)
    tunable = {n: values[n] for n in CONTROLLER_TUNABLE}
    old_config, old_safety = settings.controller, settings.controller.safety
    new = build_controller_settings(
        settings,
        dict(tunable, alpha_measure=-0.25, **{'safety.margin_m': 0.04}, obstacle_timeout_s=0.7),
    )
    retune_controller(controller, new, inputs, None)
    assert controller.config.alpha_measure == -0.25
    assert controller.safety_filter.config.margin_m == 0.04  # read at each call
    assert inputs.obstacle_timeout_s == 0.7
    # frozen: the old configs are untouched, the new ones are replacements
    assert (old_config.alpha_measure, old_safety.margin_m) == (-0.4, 0.02)
    assert new.controller == replace(
        old_config, alpha_measure=-0.25, safety=replace(old_safety, margin_m=0.04)
    )


@pytest.mark.parametrize(
    ('name', 'why'),
    [
        ('robot.srdf', 'robot model'),
        ('measure', 'chooses the law'),
        ('publish_rate_hz', 'period and timers'),
        ('command_in.topic', 'publishers'),
        ('timing.busy_wait', 'scheduled'),
        ('trajectory.kind', 'start-up only'),
    ],
)
def test_structural_reasons(name, why):
    from collidability_ros.nodes.live_parameters import structural_reason

    assert why in structural_reason(name)


def test_the_plant_and_the_tracker_take_their_timeouts_live(system):
    participant, _, observer, _ = system
    diagnostics = observer.record(DiagnosticArray, '/diagnostics', 50)
    plant = ParamClient(participant, '/simulated_plant')
    (result,) = plant.set_named({'command_timeout_s': 0.08})
    assert result.successful, result.reason
    (refused,) = plant.set_named({'rate_hz': 500.0})
    assert 'read-only while the node runs' in refused.reason

    def plant_update():
        for array in diagnostics:
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name.startswith('simulated_plant'):
                    if 'command_timeout_s=0.08' in values.get('last_update', ''):
                        return values
        return None

    observer.spin_until(plant_update, 30.0, "the plant's diagnostics with the new timeout")
    tracker = ParamClient(participant, '/obstacle_tracker')
    (result,) = tracker.set_named({'kalman.track_timeout_s': 2.0})
    assert result.successful, result.reason
    assert python_value(tracker.get(['kalman.track_timeout_s'])[0]) == 2.0
