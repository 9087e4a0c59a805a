"""Parameter files and overrides of the node executables, as rcl reads them.

Bad values, wrong types, out-of-range numbers, unknown choices and unknown names (in a file or
with ``-p``) stop the node with exit status 2 and one fatal line that names the parameter, the
value and what is allowed (no traceback). Wildcard sections (``/**``, ``/**/node``), ``-p``
precedence, namespaces and topic remaps reach the node.
"""

import math
from pathlib import Path
import shutil
import signal

import pytest
from system_helpers import DYNAMIC, KINEMATIC, NodeProc, Observer, system_domain
import yaml

from collidability_ros.core.config.params import CONTROLLER, ROBOT_ITEMS
from collidability_ros.nodes.parameters import declared_default, descriptor
from collidability_ros.runtime import Parameter
from collidability_ros.runtime.msgs import MarkerArray

# rcl: node-specific entries beat wildcard ones; among equals the later (here -p) wins.
WILDCARDS = """\
/**:
  ros__parameters:
    use_sim_time: false
    frame_id: map
/**/obstacle_tracker:
  ros__parameters:
    publish_rate_hz: 50.0
    obstacles:
      names: [ball]
      ball: {position_m: [1.0, 2.0, 3.0], radius_m: 0.5}
"""


def _fatal(node: str, *ros_args, timeout: float = 60.0) -> str:
    proc = NodeProc(node, system_domain(), *ros_args)
    try:
        assert proc.wait(timeout) == 2, proc.text
    finally:
        proc.kill()
    fatal = [line for line in proc.output if '[FATAL]' in line]
    assert len(fatal) == 1 and 'Traceback' not in proc.text, proc.text
    return fatal[0]


@pytest.mark.parametrize(
    ('node', 'config', 'override', 'expected'),
    [
        # wrong type: a string for a double
        ('redundancy_controller', KINEMATIC, 'alpha_measure:=abc', ["'abc'", 'double']),
        # an integer for a double: ROS does not convert, the message says how to write it
        ('redundancy_controller', KINEMATIC, 'control_rate_hz:=500', ['500', 'decimal point']),
        # out of range
        ('redundancy_controller', DYNAMIC, 'collidability.phi_max_rad:=2.0', ['2.0', '<= 1.57']),
        # not one of the choices
        ('redundancy_controller', KINEMATIC, 'law:=pid', ["'pid'", "'kinematic', 'dynamic'"]),
        # a misspelt name given with -p
        ('simulated_plant', KINEMATIC, 'duration:=1.0', ['duration', "'duration_s'"]),
        # per-item value out of range
        ('obstacle_tracker', KINEMATIC, 'obstacles.oncoming.radius_m:=-0.1', ['-0.1', '> 0']),
        # a per-item entry with a required value missing
        (
            'obstacle_tracker',
            KINEMATIC,
            'obstacles.names:=[oncoming,receding,extra]',
            ['obstacles.extra.position_m', 'required'],
        ),
        # the lockstep plant is the clock: it must not follow /clock itself
        ('simulated_plant', KINEMATIC, 'use_sim_time:=true', ['use_sim_time', 'lockstep']),
        # a CPU this machine does not have, checked when the node pins itself
        ('redundancy_controller', KINEMATIC, 'timing.cpu:=4096', ['4096', 'CPUs this process']),
        ('simulated_plant', DYNAMIC, 'timing.cpu:=-2', ['-2', '>= -1']),
    ],
)
def test_bad_override_exits_2_naming_parameter_value_and_allowed(node, config, override, expected):
    line = _fatal(node, '--params-file', config, '-p', override)
    assert f"invalid parameter '{node}." in line, line
    for text in expected:
        assert text in line, line


def test_unknown_name_in_a_wildcard_section_of_a_file_exits_2(tmp_path):
    extra = tmp_path / 'typo.yaml'
    extra.write_text('/**:\n  ros__parameters:\n    publish_rate: 10.0\n')
    line = _fatal('obstacle_tracker', '--params-file', KINEMATIC, '--params-file', extra)
    assert 'obstacle_tracker.publish_rate' in line and str(extra) in line, line
    assert "did you mean 'publish_rate_hz'" in line, line


def test_a_section_for_another_node_does_not_apply(tmp_path):
    # rate_hz (an int, and not a tracker parameter) is for the plant only.
    extra = tmp_path / 'other.yaml'
    extra.write_text('simulated_plant:\n  ros__parameters:\n    rate_hz: 10\n')
    domain = system_domain()
    proc = NodeProc('obstacle_tracker', domain, '--params-file', KINEMATIC, '--params-file', extra)
    try:
        proc.wait_line(r'scripted source, 100 Hz')
        assert proc.signal(signal.SIGINT) == 0, proc.text
    finally:
        proc.kill()


def test_wildcards_p_precedence_namespace_and_remap(tmp_path):
    params = tmp_path / 'wildcards.yaml'
    params.write_text(WILDCARDS)
    domain = system_domain()
    observer = Observer(domain)
    states = observer.record(MarkerArray, '/arm/spheres', 10)
    args = ('--params-file', params, '-p', 'frame_id:=odom', '-r', '__ns:=/arm')
    proc = NodeProc('obstacle_tracker', domain, *args, '-r', 'obstacles:=spheres')
    try:
        proc.wait_line(r'scripted source, 50 Hz, wall-clock time')
        observer.spin_until(lambda: states, 30.0, 'obstacles on /arm/spheres')
        sphere = states[-1].markers[0]
        assert sphere.header.frame_id == 'odom'  # the later -p wins over the file's /**
        assert sphere.text == 'ball' and sphere.scale.x == 1.0
        assert (sphere.pose.position.y, sphere.pose.position.z) == (2.0, 3.0)
        assert proc.signal(signal.SIGTERM) == 0, proc.text
    finally:
        proc.kill()
        observer.close()


def test_file_parameters_are_relative_to_the_params_file_that_sets_them(tmp_path):
    """A relative ``robot.urdf`` is relative to the params file that sets it.

    Set with ``-p`` it stays relative to the current directory (the checkout: no arm.urdf).
    """
    urdf = Path(__file__).parents[2] / 'collidability_ros' / 'description' / 'paper_arm.urdf'
    setups = tmp_path / 'setups'
    setups.mkdir()
    shutil.copy(urdf, setups / 'arm.urdf')
    params = yaml.safe_load(KINEMATIC.read_text())
    params['redundancy_controller']['ros__parameters']['robot']['urdf'] = 'arm.urdf'
    (setups / 'relative.yaml').write_text(yaml.safe_dump(params))
    assert not Path('arm.urdf').exists()
    proc = NodeProc(
        'redundancy_controller', system_domain(), '--params-file', setups / 'relative.yaml'
    )
    try:
        proc.wait_line(r'kinematic law, collidability measure')
        assert proc.signal(signal.SIGINT) == 0, proc.text
    finally:
        proc.kill()
    fatal = _fatal(
        'redundancy_controller', '--params-file', KINEMATIC, '-p', 'robot.urdf:=arm.urdf'
    )
    assert 'redundancy_controller.robot.urdf' in fatal and "'arm.urdf'" in fatal, fatal


def test_descriptors_carry_ranges_and_constraints():
    spec = CONTROLLER.spec('collidability.phi_max_rad')
    desc = descriptor(spec)
    assert desc.read_only and desc.description == spec.description
    rng = desc.floating_point_range[0]
    assert (rng.from_value, rng.to_value) == (0.0, 1.5707)
    assert desc.additional_constraints == spec.allowed()
    assert 'one of' in descriptor(CONTROLLER.spec('law')).additional_constraints


def test_optional_parameters_are_declared_with_their_sentinel_and_read_back_unset():
    """A ROS 2 parameter has no null: an unset one is declared with ``params.UNSET``."""
    for name, sentinel in (
        ('robot.srdf', ''),
        ('command_out.joints', ['']),
        ('dynamic.torque_limit_nm', None),  # [nan]: compared below
    ):
        spec = CONTROLLER.spec(name)
        declared = declared_default(spec)
        assert spec.is_unset(declared), name
        if sentinel is not None:
            assert declared == sentinel
        assert 'unset' in descriptor(spec).additional_constraints
        # a parameter file holding the sentinel (a dump) is read as unset
        given = {name: declared, 'robot.ellipsoids.fit': 'joints'}  # no explicit items
        assert CONTROLLER.resolve(given)[name] is None
    assert math.isnan(declared_default(CONTROLLER.spec('dynamic.torque_limit_nm'))[0])
    # a required per-item value is declared by type alone (the node fails without it)
    frame = ROBOT_ITEMS[1][0]
    assert declared_default(frame) == Parameter.Type.STRING
