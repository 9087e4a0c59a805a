r"""ROS 2 message definitions (``ros2msg`` schemas) as rosbag2 writes them into MCAP files.

rosbag2 (``rosbag2_cpp::LocalMessageDefinitionSource::get_full_text``) stores, per type, the
type's own ``.msg`` text followed, for every dependency not yet written (depth first, the direct
dependencies of each type visited in sorted ``pkg/Type`` order), by::

    \n
    ================================================================================\n
    MSG: pkg/Type\n
    <definition of pkg/Type>

We have no ``.msg`` files (no ROS install), so each definition is regenerated from the field
definitions of the Jazzy type store of PyPI ``rosbags``. Compared with ``rosbags``'
``Typestore.generate_msgdef`` this fixes two differences from rosbag2: the blank line before every
delimiter and the dependency order (rosbags uses field order). Still different from a real
rosbag2 file: comments and default values of the ``.msg`` files are absent, constants come first
and field types are always package-qualified. None of this changes the wire format.
"""

from __future__ import annotations

from functools import lru_cache
import re

from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.base import Nodetype
from rosbags.typesys.store import Typestore

from collidability_ros.recording.errors import RecordingError

__all__ = [
    'SCHEMA_ENCODING',
    'MESSAGE_ENCODING',
    'DEFINITION_DELIMITER',
    'jazzy_typestore',
    'normalize_type_name',
    'message_definition',
    'type_description_hash',
]

SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
DEFINITION_DELIMITER = '=' * 80

_TYPE_NAME = re.compile(r'^([A-Za-z][A-Za-z0-9_]*)/(?:(msg)/)?([A-Za-z][A-Za-z0-9_]*)$')


@lru_cache(maxsize=1)
def jazzy_typestore() -> Typestore:
    """The shared ROS 2 Jazzy type store of ``rosbags`` (do not register types into it)."""
    return get_typestore(Stores.ROS2_JAZZY)


def normalize_type_name(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``; RecordingError if malformed."""
    match = _TYPE_NAME.match(type_name) if isinstance(type_name, str) else None
    if match is None:
        raise RecordingError(
            f'malformed ROS message type name {type_name!r} (expected pkg/msg/Type)'
        )
    return f'{match.group(1)}/msg/{match.group(3)}'


def _short(type_name: str) -> str:
    """``pkg/msg/Type`` -> ``pkg/Type`` as written in ``.msg`` files and MSG: delimiters."""
    pkg, _, name = type_name.split('/')
    return f'{pkg}/{name}'


def _fields(store: Typestore, type_name: str):
    if type_name not in store.fielddefs:
        raise RecordingError(f'unknown ROS message type {type_name!r} (not in the type store)')
    return store.fielddefs[type_name]


def _own_definition(store: Typestore, type_name: str) -> str:
    """The definition of one type alone: constants then fields, one per line."""
    _fields(store, type_name)
    text, _ = store.gendefhash(type_name, {}, ros_version=2)
    return text


def _direct_dependencies(store: Typestore, type_name: str) -> list[str]:
    """Names (``pkg/msg/Type``) of the message types used by the fields, sorted as rosbag2."""
    deps = set()
    for _, desc in _fields(store, type_name)[1]:
        node, arg = desc
        if node in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            node, arg = arg[0]
        if node == Nodetype.NAME:
            deps.add(arg)
    return sorted(deps, key=_short)


@lru_cache(maxsize=512)
def _cached_definition(type_name: str) -> str:
    return _full_text(jazzy_typestore(), type_name)


def _full_text(store: Typestore, root: str) -> str:
    seen: set[str] = set()

    def append(type_name: str) -> str:
        text = _own_definition(store, type_name)
        for dep in _direct_dependencies(store, type_name):
            if dep not in seen:
                seen.add(dep)
                text += f'\n{DEFINITION_DELIMITER}\nMSG: {_short(dep)}\n' + append(dep)
        return text

    return append(root)


def message_definition(type_name: str, store: Typestore | None = None) -> str:
    """Complete ``ros2msg`` schema text of a type including all its dependencies.

    Args:
        type_name: ``pkg/msg/Type`` (``pkg/Type`` accepted).
        store: Type store to take definitions from; default the ROS 2 Jazzy store.

    Raises:
        RecordingError: Malformed or unknown type name.
    """
    name = normalize_type_name(type_name)
    return _cached_definition(name) if store is None else _full_text(store, name)


def type_description_hash(type_name: str, store: Typestore | None = None) -> str:
    """REP-2011 type hash ``RIHS01_<sha256 hex>`` (rosbag2's ``type_description_hash``)."""
    name = normalize_type_name(type_name)
    store = jazzy_typestore() if store is None else store
    _fields(store, name)
    return store.hash_rihs01(name)
