"""Tests of collidability_ros.runtime.dds.arguments against rcl's documented behaviour.

Expected values come from rcl/rmw (their tests, design articles and C sources), not from our
own output: rcl/test/rcl/test_expand_topic_name.cpp, rcl's remap and arguments rules, rclpy's
parameter-override matching and rcl_yaml_param_parser's typing.
"""

from __future__ import annotations

import math
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.runtime.dds.arguments import (
    InvalidNamespaceException,
    InvalidNodeNameException,
    InvalidServiceNameException,
    InvalidTopicNameException,
    NodeIdentity,
    expand_topic_name,
    parse_parameter_value,
    parse_params_file,
    parse_ros_args,
    remove_ros_args,
    resolve_node_identity,
    resolve_parameter_overrides,
    resolve_topic_name,
    validate_full_topic_name,
    validate_namespace,
    validate_node_name,
    validate_topic_name,
)
from collidability_ros.runtime.dds.logging import LoggingSeverity


def _write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _values(args, fqn: str) -> dict:
    return {k: v.value for k, v in resolve_parameter_overrides(args, fqn).items()}


# ------------------------------------------------------------------------------------------
# --ros-args sections
# ------------------------------------------------------------------------------------------


def test_user_args_are_separated_from_several_ros_sections():
    argv = ['prog', 'a', '--ros-args', '-p', 'x:=1', '--', 'b', '--ros-args', '-r', 'c:=d']
    args = parse_ros_args(argv)
    assert args.user_args == ('prog', 'a', 'b')
    assert [(r.match, r.replacement) for r in args.remap_rules] == [('c', 'd')]
    # Without '--' a section runs to the end, so a trailing user argument is a ROS argument.
    with pytest.raises(ConfigError, match="'e'"):
        parse_ros_args([*argv, 'e'])


def test_ros_section_ends_at_double_dash_and_unknown_ros_arg_is_an_error():
    args = parse_ros_args(['prog', '--ros-args', '-p', 'x:=1', '--', 'b', '--ros-args', '--', 'c'])
    assert args.user_args == ('prog', 'b', 'c')
    assert _values(args, '/n') == {'x': 1}
    with pytest.raises(ConfigError, match='not_a_flag'):
        parse_ros_args(['prog', '--ros-args', 'not_a_flag'])


def test_remove_ros_args_keeps_only_user_args():
    argv = ['prog', '--ros-args', '-r', '__node:=x', '--log-level', 'warn', '--', '--my-flag', '3']
    assert remove_ros_args(argv) == ['prog', '--my-flag', '3']


def test_flag_without_value_names_the_flag():
    for flag in ('-p', '--param', '-r', '--remap', '--params-file', '--log-level', '-e'):
        with pytest.raises(ConfigError, match=f'a value after {flag}'):
            parse_ros_args(['prog', '--ros-args', flag])


def test_deprecated_bare_remap_outside_ros_args_is_a_remap_rule():
    args = parse_ros_args(['prog', '__node:=renamed', 'plain_user_arg'])
    assert args.user_args == ('prog', 'plain_user_arg')
    assert resolve_node_identity(args, 'orig').name == 'renamed'


def test_enclave_and_logging_flags_are_accepted_and_ignored():
    args = parse_ros_args(
        ['p', '--ros-args', '-e', '/enc', '--disable-rosout-logs', '--enable-stdout-logs']
    )
    assert args.enclave == '/enc'
    assert args.user_args == ('p',)


# ------------------------------------------------------------------------------------------
# -p typing (rcl_yaml_param_parser get_value)
# ------------------------------------------------------------------------------------------

RCL_TYPED = [
    ('1', 1),
    ('-42', -42),
    ('1.0', 1.0),
    ('-2.5e-3', -2.5e-3),
    ('1e3', 1000.0),  # strtod: a double (PyYAML would keep a string)
    ('.5', 0.5),
    ('true', True),
    ('False', False),
    ('yes', True),
    ('y', True),  # rcl's list, not PyYAML's
    ('off', False),
    ('0x1A', 26),  # strtoll base 0: hex
    ('017', 15),  # ... and octal
    ('08', 8.0),  # not octal: strtod reads it
    ('"5"', '5'),  # quoted scalars are strings
    ("'true'", 'true'),
    ('!!str 12', '12'),
    ('null', 'null'),  # no null in ROS parameters
    ('~', '~'),
    ('hello world', 'hello world'),
    ('.inf', math.inf),
    ('-.INF', -math.inf),
    ('1e999', '1e999'),  # ERANGE: rcl falls back to a string
    ('[1, 2]', (1, 2)),
    ('[1.0, 2.5]', (1.0, 2.5)),
    ('[true, no]', (True, False)),
    ('[a, "1"]', ('a', '1')),
]


@pytest.mark.parametrize(('text', 'expected'), RCL_TYPED)
def test_param_value_typing_matches_rcl(text, expected):
    value = parse_parameter_value(text)
    assert value == expected
    assert type(value) is type(expected)
    if isinstance(expected, tuple):
        assert [type(v) for v in value] == [type(v) for v in expected]


def test_nan_is_a_double():
    assert math.isnan(parse_parameter_value('.nan'))


@pytest.mark.parametrize(
    ('text', 'problem'),
    [
        ('[1, 2.5]', 'one type'),
        ('[]', 'non-empty list'),
        ('{a: 1}', 'a scalar or a list'),
        ('', 'a value'),
        ('[[1], [2]]', 'scalars'),
        ('[1, 2', 'valid YAML'),
    ],
)
def test_bad_param_values_name_the_argument_and_the_problem(text, problem):
    with pytest.raises(ConfigError, match=problem) as info:
        parse_ros_args(['p', '--ros-args', '-p', f'gains:={text}'])
    assert info.value.name == 'gains'
    assert info.value.source == f'-p gains:={text}'


def test_param_rule_without_separator_is_rejected():
    with pytest.raises(ConfigError, match="missing ':='") as info:
        parse_ros_args(['p', '--ros-args', '-p', 'rate=3'])
    assert info.value.value == 'rate=3'


@settings(max_examples=200)
@given(st.integers(min_value=-(2**63), max_value=2**63 - 1))
def test_int64_round_trips(i):
    value = parse_parameter_value(str(i))
    assert value == i and type(value) is int


@settings(max_examples=200)
@given(
    st.floats(allow_nan=False, allow_infinity=False).filter(lambda x: x == 0 or abs(x) > 1e-300)
)
def test_double_repr_round_trips(x):
    value = parse_parameter_value(repr(x))
    assert value == x and type(value) is float


@settings(max_examples=100)
@given(st.text(alphabet='abcXYZ019 _-.', min_size=0, max_size=20))
def test_double_quoted_text_stays_a_string(s):
    assert parse_parameter_value(f'"{s}"') == s


def test_node_prefixed_param_rule_applies_to_that_node_only():
    args = parse_ros_args(['p', '--ros-args', '-p', 'talker:rate:=5', '-p', 'common:=1'])
    assert _values(args, '/talker') == {'rate': 5, 'common': 1}
    assert _values(args, '/listener') == {'common': 1}


# ------------------------------------------------------------------------------------------
# --params-file: layout, wildcards, precedence
# ------------------------------------------------------------------------------------------

WILDCARDS = """
/**:
  ros__parameters:
    everywhere: 1
/*:
  ros__parameters:
    root_level: 2
/robot/*:
  ros__parameters:
    under_robot: 3
/robot/controller:
  ros__parameters:
    exact: 4
    gains:
      kp: 1.5
      inner: {deep: true}
plain_name:
  ros__parameters:
    no_slash: 5
ns1:
  ns2:
    node:
      ros__parameters:
        nested_ns: 6
"""


def test_params_file_wildcards_and_node_names_match_as_rclpy(tmp_path):
    args = parse_ros_args(
        ['p', '--ros-args', '--params-file', _write(tmp_path, 'w.yaml', WILDCARDS)]
    )
    assert _values(args, '/robot/controller') == {
        'everywhere': 1,
        'under_robot': 3,
        'exact': 4,
        'gains.kp': 1.5,
        'gains.inner.deep': True,
    }
    assert _values(args, '/plain_name') == {'everywhere': 1, 'root_level': 2, 'no_slash': 5}
    assert _values(args, '/ns1/ns2/node') == {'everywhere': 1, 'nested_ns': 6}
    assert _values(args, '/robot/arm/controller') == {'everywhere': 1}


def test_multi_level_wildcard_before_a_node_name(tmp_path):
    text = '/**/controller:\n  ros__parameters:\n    x: 1\n'
    args = parse_ros_args(['p', '--ros-args', '--params-file', _write(tmp_path, 'a.yaml', text)])
    assert _values(args, '/controller') == {'x': 1}
    assert _values(args, '/a/b/controller') == {'x': 1}
    assert _values(args, '/a/b/other') == {}


def test_params_file_node_name_with_repeated_slash_is_rejected(tmp_path):
    path = _write(tmp_path, 'a.yaml', '/a//b:\n  ros__parameters:\n    x: 1\n')
    with pytest.raises(ConfigError, match='repeated'):
        parse_params_file(path)


def test_params_file_source_is_recorded(tmp_path):
    path = _write(tmp_path, 'w.yaml', WILDCARDS)
    args = parse_ros_args(['p', '--ros-args', '--params-file', path])
    assert resolve_parameter_overrides(args, '/robot/controller')['exact'].source == path
    assert args.params_files == (path,)


def test_later_file_and_later_p_override_within_the_same_entry(tmp_path):
    a = _write(tmp_path, 'a.yaml', '/**:\n  ros__parameters:\n    x: 1\n    y: 1\n')
    b = _write(tmp_path, 'b.yaml', '/**:\n  ros__parameters:\n    x: 2\n')
    args = parse_ros_args(['p', '--ros-args', '--params-file', a, '--params-file', b])
    assert _values(args, '/n') == {'x': 2, 'y': 1}
    args = parse_ros_args(['p', '--ros-args', '--params-file', a, '-p', 'y:=3'])
    assert _values(args, '/n') == {'x': 1, 'y': 3}
    # Command-line order, not "files then -p": a file after -p wins.
    args = parse_ros_args(['p', '--ros-args', '-p', 'y:=3', '--params-file', a])
    assert _values(args, '/n') == {'x': 1, 'y': 1}


def test_node_specific_entry_beats_wildcard_declared_before_it(tmp_path):
    both = '/**:\n  ros__parameters:\n    x: 1\n/n:\n  ros__parameters:\n    x: 2\n'
    args = parse_ros_args(['p', '--ros-args', '--params-file', _write(tmp_path, 'a.yaml', both)])
    assert _values(args, '/n') == {'x': 2}
    assert _values(args, '/other') == {'x': 1}
    # rclpy walks rcl's node entries in order of first appearance: the /n entry was created
    # after the /** entry, so it still wins over a later `-p x:=3` (which joins /**).
    args = parse_ros_args(
        ['p', '--ros-args', '--params-file', _write(tmp_path, 'b.yaml', both), '-p', 'x:=3']
    )
    assert _values(args, '/n') == {'x': 2}
    assert _values(args, '/other') == {'x': 3}


def test_wildcard_entry_created_after_node_entry_wins(tmp_path):
    first = _write(tmp_path, 'a.yaml', '/n:\n  ros__parameters:\n    x: 2\n')
    second = _write(tmp_path, 'b.yaml', '/**:\n  ros__parameters:\n    x: 1\n')
    args = parse_ros_args(['p', '--ros-args', '--params-file', first, '--params-file', second])
    assert _values(args, '/n') == {'x': 1}


@pytest.mark.parametrize(
    ('text', 'match'),
    [
        ('node:\n  params: {a: 1}\n', 'ros__parameters'),
        ('node:\n  a: 1\n', 'ros__parameters'),
        ('just a string\n', 'mapping'),
        ('node: {ros__parameters: {a: [1, 2.0]}}\n', 'one type'),
        ('node: {ros__parameters: {a: []}}\n', 'non-empty list'),
        ('node: {ros__parameters: {a: }}\n', 'a value'),
        ('node: {ros__parameters: 5}\n', 'mapping of parameter names'),
        ('ros__parameters: {a: 1}\n', 'node name'),
        ('"bad name": {ros__parameters: {a: 1}}\n', 'valid node name'),
        ('node: {ros__parameters: {a: &x 1, b: *x}}\n', 'aliases'),
        ('node: {ros__parameters: {a: [1, 2}\n', 'valid YAML'),
    ],
)
def test_bad_params_files_name_the_file_and_the_problem(tmp_path, text, match):
    path = _write(tmp_path, 'bad.yaml', text)
    with pytest.raises(ConfigError, match=match) as info:
        parse_ros_args(['p', '--ros-args', '--params-file', path])
    assert info.value.source == path
    assert path in str(info.value)


def test_missing_params_file_is_a_config_error(tmp_path):
    path = str(tmp_path / 'nope.yaml')
    with pytest.raises(ConfigError, match='readable') as info:
        parse_params_file(path)
    assert info.value.value == path


def test_empty_params_file_has_no_parameters(tmp_path):
    assert parse_params_file(_write(tmp_path, 'e.yaml', '# nothing\n')) == ()


# ------------------------------------------------------------------------------------------
# Node name and namespace remapping
# ------------------------------------------------------------------------------------------


def test_node_and_namespace_remaps():
    args = parse_ros_args(['p', '--ros-args', '-r', '__node:=new', '-r', '__ns:=/robot'])
    assert resolve_node_identity(args, 'old', '/ns') == NodeIdentity('new', '/robot', '/robot/new')
    args = parse_ros_args(['p', '--ros-args', '-r', '__name:=alias'])
    assert resolve_node_identity(args, 'old').name == 'alias'


def test_namespace_is_normalised_as_rclpy_does():
    args = parse_ros_args([])
    assert resolve_node_identity(args, 'n', '').fully_qualified_name == '/n'
    assert resolve_node_identity(args, 'n', 'ns').namespace == '/ns'
    assert resolve_node_identity(args, 'n', '/a/b').fully_qualified_name == '/a/b/n'


def test_node_targeted_remaps_and_first_match_wins():
    argv = ['p', '--ros-args', '-r', 'talker:__node:=speaker', '-r', '__node:=generic']
    argv += ['-r', '__node:=ignored', '-r', 'speaker:__ns:=/loud', '-r', 'talker:__ns:=/never']
    args = parse_ros_args(argv)
    # __ns rules match the remapped node name (rcl_node_init).
    assert resolve_node_identity(args, 'talker') == NodeIdentity(
        'speaker', '/loud', '/loud/speaker'
    )
    assert resolve_node_identity(args, 'listener') == NodeIdentity('generic', '/', '/generic')


@pytest.mark.parametrize(
    'rule',
    ['__node:=bad-name', '__ns:=relative', '__ns:=/a//b', 'a b:=c', 'foo:=', ':=bar', '*:=x',
     'foo:=\\1', 'foo:=bar:=baz'],
)  # fmt: skip
def test_invalid_remap_rules_are_rejected_with_the_rule(rule):
    with pytest.raises(ConfigError) as info:
        parse_ros_args(['p', '--ros-args', '-r', rule])
    assert info.value.value == rule


def test_invalid_node_name_and_namespace_errors_point_at_the_character():
    with pytest.raises(InvalidNodeNameException, match='alphanumerics') as info:
        resolve_node_identity(parse_ros_args([]), 'my-node')
    assert info.value.invalid_index == 2
    assert "'my-node'" in str(info.value) and '^' in str(info.value)
    with pytest.raises(InvalidNamespaceException, match='repeated'):
        resolve_node_identity(parse_ros_args([]), 'n', '/a//b')


# ------------------------------------------------------------------------------------------
# Topic name expansion: rcl/test/rcl/test_expand_topic_name.cpp (various_valid_topics)
# ------------------------------------------------------------------------------------------

RCL_EXPANSION = [
    ('/chatter', 'my_node', '/my_ns', '/chatter'),
    ('chatter', 'my_node', '/my_ns', '/my_ns/chatter'),
    ('{node}/chatter', 'my_node', '/my_ns', '/my_ns/my_node/chatter'),
    ('/{node}', 'my_node', '/my_ns', '/my_node'),
    ('{node}', 'my_node', '/my_ns', '/my_ns/my_node'),
    ('{ns}', 'my_node', '/my_ns', '/my_ns'),
    ('{namespace}', 'my_node', '/my_ns', '/my_ns'),
    ('{namespace}/{node}/chatter', 'my_node', '/my_ns', '/my_ns/my_node/chatter'),
    ('/foo/{namespace}', 'my_node', '/my_ns', '/foo//my_ns'),
    ('ping', 'my_node', '/', '/ping'),
    ('ping', 'my_node', '/my_ns', '/my_ns/ping'),
    ('/ping', 'my_node', '/', '/ping'),
    ('/ping', 'my_node', '/my_ns', '/ping'),
    ('~', 'my_node', '/', '/my_node'),
    ('~', 'my_node', '/my_ns', '/my_ns/my_node'),
    ('~/ping', 'my_node', '/', '/my_node/ping'),
    ('~/ping', 'my_node', '/my_ns', '/my_ns/my_node/ping'),
]


@pytest.mark.parametrize(('topic', 'node', 'ns', 'expected'), RCL_EXPANSION)
def test_expansion_matches_rcl_table(topic, node, ns, expected):
    assert expand_topic_name(topic, node, ns) == expected


def test_expansion_errors_as_rcl():
    with pytest.raises(InvalidTopicNameException):
        expand_topic_name('white space', 'my_node', '/my_ns')
    with pytest.raises(InvalidNodeNameException):
        expand_topic_name('{node}/chatter', '/invalid_node', '/my_ns')
    with pytest.raises(InvalidNamespaceException):
        expand_topic_name('{node}/chatter', 'my_node', 'white space')
    with pytest.raises(InvalidTopicNameException, match='unknown substitution'):
        expand_topic_name('{doesnotexist}', 'my_node', '/my_ns')
    assert expand_topic_name('{ping}', 'my_node', '/my_ns', substitutions={'ping': 'pong'}) == (
        '/my_ns/pong'
    )


def test_resolution_validates_the_expanded_name():
    args = parse_ros_args([])
    with pytest.raises(InvalidTopicNameException, match="repeated '/'"):
        resolve_topic_name(args, '/foo/{namespace}', 'my_node', '/my_ns')
    with pytest.raises(InvalidServiceNameException):
        resolve_topic_name(args, 'bad name', 'n', '/', is_service=True)


# Topic names from the design article "Topic and Service names" (valid / invalid examples),
# each with its expansion for node my_node in /my_ns, {foo} -> sub and {ping} -> pong, worked
# by hand from the article's rules (relative: namespace prefixed; ~: /my_ns/my_node).
@pytest.mark.parametrize(
    ('name', 'expanded'),
    [('foo', '/my_ns/foo'), ('abc123', '/my_ns/abc123'), ('_foo', '/my_ns/_foo'),
     ('Foo', '/my_ns/Foo'), ('BAR', '/my_ns/BAR'), ('~', '/my_ns/my_node'),
     ('foo/bar', '/my_ns/foo/bar'), ('~/foo', '/my_ns/my_node/foo'),
     ('{foo}_bar', '/my_ns/sub_bar'), ('foo/{ping}/bar', '/my_ns/foo/pong/bar'),
     ('foo/_bar', '/my_ns/foo/_bar'), ('foo_/bar', '/my_ns/foo_/bar'), ('foo_', '/my_ns/foo_')],
)  # fmt: skip
def test_valid_topic_names(name, expanded):
    assert validate_topic_name(name) is None  # accepted: no exception, nothing returned
    subs = {'foo': 'sub', 'ping': 'pong'}
    full = expand_topic_name(name, 'my_node', '/my_ns', substitutions=subs)
    assert full == expanded
    assert validate_full_topic_name(full) is None


@pytest.mark.parametrize('name', ['123abc', '123', 'foo bar', '', 'foo//bar', '/~', '~foo',
                                  'foo~', 'foo~/bar', 'foo/~bar', 'foo/~/bar', 'foo/', '/',
                                  'foo/1bar', '{1foo}', 'foo{', 'foo}', '{fo/o}'])  # fmt: skip
def test_invalid_topic_names(name):
    # 'foo//bar' passes rcl's relative check but fails once fully qualified.
    with pytest.raises(InvalidTopicNameException):
        validate_topic_name(name)
        validate_full_topic_name(expand_topic_name(name, 'n', '/ns'))


def test_full_name_length_limit():
    validate_full_topic_name('/' + 'a' * 246)
    with pytest.raises(InvalidTopicNameException, match='exceed'):
        validate_full_topic_name('/' + 'a' * 247)
    validate_node_name('a' * 255)
    with pytest.raises(InvalidNodeNameException):
        validate_node_name('a' * 256)
    validate_namespace('/')
    with pytest.raises(InvalidNamespaceException, match="unless only a '/'"):
        validate_namespace('/a/')


# ------------------------------------------------------------------------------------------
# Topic remapping
# ------------------------------------------------------------------------------------------


def test_remap_from_side_is_expanded_relative_to_the_node():
    args = parse_ros_args(['p', '--ros-args', '-r', 'joint_states:=/robot/joint_states'])
    assert resolve_topic_name(args, 'joint_states', 'n', '/ns') == '/robot/joint_states'
    assert resolve_topic_name(args, '/ns/joint_states', 'n', '/ns') == '/robot/joint_states'
    # Relative `from` means /other/joint_states for a node in /other: /ns/... is not remapped.
    assert resolve_topic_name(args, '/ns/joint_states', 'n', '/other') == '/ns/joint_states'


def test_remap_to_side_is_expanded_too_and_private_names_work():
    args = parse_ros_args(['p', '--ros-args', '-r', '~/telemetry:=diagnostics'])
    assert resolve_topic_name(args, '~/telemetry', 'ctl', '/r') == '/r/diagnostics'
    assert resolve_topic_name(args, 'telemetry', 'ctl', '/r') == '/r/telemetry'


def test_topic_remaps_first_match_node_prefix_and_url_kind():
    argv = ['p', '--ros-args', '-r', 'other:cmd:=/never', '-r', 'cmd:=/first']
    argv += ['-r', 'cmd:=/second', '-r', 'rosservice://srv:=/service_only']
    argv += ['-r', 'rostopic://top:=/topic_only']
    args = parse_ros_args(argv)
    assert resolve_topic_name(args, 'cmd', 'me', '/') == '/first'
    assert resolve_topic_name(args, 'cmd', 'other', '/') == '/never'
    assert resolve_topic_name(args, 'srv', 'me', '/') == '/srv'
    assert resolve_topic_name(args, 'srv', 'me', '/', is_service=True) == '/service_only'
    assert resolve_topic_name(args, 'top', 'me', '/') == '/topic_only'
    assert resolve_topic_name(args, 'top', 'me', '/', is_service=True) == '/top'
    assert resolve_topic_name(args, 'cmd', 'me', '/', only_expand=True) == '/cmd'


_tokens = st.from_regex(r'[a-z][a-z0-9]{0,6}(_[a-z0-9]{1,4})?', fullmatch=True)
_relative = st.lists(_tokens, min_size=1, max_size=4).map('/'.join)
_namespaces = st.lists(_tokens, min_size=0, max_size=3).map(lambda p: '/' + '/'.join(p))


@settings(max_examples=200)
@given(_relative, _tokens, _namespaces)
def test_any_valid_name_expands_to_a_valid_full_name(name, node, ns):
    prefix = '' if ns == '/' else ns
    args = parse_ros_args([])
    assert resolve_topic_name(args, name, node, ns) == f'{prefix}/{name}'
    assert resolve_topic_name(args, '~/' + name, node, ns) == f'{prefix}/{node}/{name}'
    assert resolve_topic_name(args, '/' + name, node, ns) == '/' + name
    # An identity remap rule leaves every name unchanged; a rule for it moves it.
    same = parse_ros_args(['p', '--ros-args', '-r', f'{name}:={name}'])
    assert resolve_topic_name(same, name, node, ns) == f'{prefix}/{name}'
    moved = parse_ros_args(['p', '--ros-args', '-r', f'{name}:=/moved'])
    assert resolve_topic_name(moved, name, node, ns) == '/moved'


# ------------------------------------------------------------------------------------------
# --log-level
# ------------------------------------------------------------------------------------------


def test_log_levels():
    argv = ['p', '--ros-args', '--log-level', 'debug', '--log-level', 'ctl:=WARN', '--log-level',
            'a.b:=error']  # fmt: skip
    args = parse_ros_args(argv)
    assert args.log_level == LoggingSeverity.DEBUG
    assert args.logger_levels == (('ctl', LoggingSeverity.WARN), ('a.b', LoggingSeverity.ERROR))
    with pytest.raises(ConfigError, match='debug, info') as info:
        parse_ros_args(['p', '--ros-args', '--log-level', 'loud'])
    assert info.value.value == 'loud'
