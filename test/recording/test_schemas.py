"""ros2msg schema text: parses as ROS 2 definitions, rosbag2's layout and dependency order."""

from __future__ import annotations

import pytest
from rosbags.typesys import get_types_from_msg

from collidability_ros.recording import RecordingError
from collidability_ros.recording.schemas import (
    DEFINITION_DELIMITER,
    jazzy_typestore,
    message_definition,
    normalize_type_name,
    type_description_hash,
)

TS = jazzy_typestore()
ALL_TYPES = sorted(TS.fielddefs)
PLACEHOLDER = 'structure_needs_at_least_one_member'


def blocks(text: str) -> list[tuple[str, str]]:
    """(name, own text) of the root (name '') and every ``MSG:`` block."""
    parts = text.split(f'\n{DEFINITION_DELIMITER}\n')
    out = [('', parts[0])]
    for part in parts[1:]:
        first, _, body = part.partition('\n')
        assert first.startswith('MSG: ')
        out.append((first[len('MSG: ') :], body))
    return out


def short(name: str) -> str:
    pkg, _, typ = name.split('/')
    return f'{pkg}/{typ}'


def direct_deps(name: str) -> set[str]:
    deps = set()
    for _, (node, arg) in TS.fielddefs[name][1]:
        if node in (3, 4):
            node, arg = arg[0]
        if node == 2:
            deps.add(short(arg))
    return deps


def closure(name: str) -> set[str]:
    seen, todo = set(), [name]
    while todo:
        for dep in direct_deps(todo.pop()):
            full = normalize_type_name(dep)
            if dep not in seen:
                seen.add(dep)
                todo.append(full)
    return seen


@pytest.mark.parametrize('type_name', ALL_TYPES)
def test_every_type_parses_back_to_its_field_definitions(type_name):
    parsed = get_types_from_msg(message_definition(type_name), type_name)
    assert set(parsed) == {type_name} | {normalize_type_name(d) for d in closure(type_name)}
    for name, (consts, fields) in parsed.items():
        want_consts, want_fields = TS.fielddefs[name]
        assert consts == want_consts
        assert fields == [f for f in want_fields if f[0] != PLACEHOLDER]


@pytest.mark.parametrize('type_name', ALL_TYPES)
def test_layout_is_rosbag2s(type_name):
    text = message_definition(type_name)
    parts = blocks(text)
    names = [n for n, _ in parts[1:]]
    # Every dependency exactly once, no self-reference, each block ends with a newline so that
    # rosbag2's '\n' before the delimiter leaves an empty line.
    assert sorted(names) == sorted(closure(type_name))
    for _, body in parts:
        assert body == '' or body.endswith('\n')
    # Depth first, the direct dependencies of every type visited in sorted order: right after a
    # block comes the smallest of its dependencies that are not written before it (if any).
    position = {n: i for i, n in enumerate(['<root>', *names])}
    for i, (name, _) in enumerate(parts):
        own = type_name if i == 0 else normalize_type_name(name)
        later = sorted(d for d in direct_deps(own) if position[d] > i)
        if later:
            assert position[later[0]] == i + 1


def test_known_dependency_orders():
    """Orders derived by hand from rosbag2's algorithm (sorted std::set, depth first)."""
    assert [n for n, _ in blocks(message_definition('sensor_msgs/msg/JointState'))[1:]] == [
        'std_msgs/Header',
        'builtin_interfaces/Time',
    ]
    assert [n for n, _ in blocks(message_definition('geometry_msgs/msg/WrenchStamped'))[1:]] == [
        'geometry_msgs/Wrench',
        'geometry_msgs/Vector3',
        'std_msgs/Header',
        'builtin_interfaces/Time',
    ]
    text = message_definition('rosgraph_msgs/msg/Clock')
    assert text == (
        f'builtin_interfaces/Time clock\n\n{DEFINITION_DELIMITER}\n'
        'MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n'
    )


def test_short_names_accepted_and_unknown_rejected():
    assert message_definition('std_msgs/Float64MultiArray') == message_definition(
        'std_msgs/msg/Float64MultiArray'
    )
    with pytest.raises(RecordingError, match='unknown ROS message type'):
        message_definition('nope_msgs/msg/Nothing')
    with pytest.raises(RecordingError, match='malformed'):
        message_definition('not a type')


def test_type_hash_matches_ros_jazzy():
    # Published REP-2011 hash of std_msgs/msg/String in Jazzy (ros2 topic info -v).
    assert type_description_hash('std_msgs/msg/String') == (
        'RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18'
    )
