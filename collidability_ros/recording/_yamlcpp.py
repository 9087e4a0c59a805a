r"""Minimal YAML emitter reproducing ``YAML::Dump`` of yaml-cpp (what rosbag2 uses).

Block style, 2-space indentation, sequences inside mappings indented (``key:\n  - item``),
mapping keys in insertion order, ``~`` for null, ``""`` for the empty string, ``true``/``false``,
no trailing newline.
"""

from __future__ import annotations

import json
import re
from typing import Any

import yaml

__all__ = ['dump']

_PLAIN_SAFE = re.compile(r'^[A-Za-z0-9_/.][A-Za-z0-9_/.\- ]*$')


def _scalar(value: Any) -> str:
    if value is None:
        return '~'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if text and _PLAIN_SAFE.match(text) and text[-1] != ' ' and yaml.safe_load(text) == text:
        return text
    return json.dumps(text)


def _block(value: Any) -> list[str]:
    """Lines of a non-empty mapping or sequence, unindented."""
    lines: list[str] = []
    if isinstance(value, dict):
        for key, item in value.items():
            if isinstance(item, dict | list) and item:
                lines.append(f'{_scalar(key)}:')
                lines.extend('  ' + line for line in _block(item))
            else:
                lines.append(f'{_scalar(key)}: {_inline(item)}')
    else:
        for item in value:
            if isinstance(item, dict | list) and item:
                sub = _block(item)
                lines.append('- ' + sub[0])
                lines.extend('  ' + line for line in sub[1:])
            else:
                lines.append(f'- {_inline(item)}')
    return lines


def _inline(value: Any) -> str:
    if isinstance(value, dict):
        return '{}'
    if isinstance(value, list):
        return '[]'
    return _scalar(value)


def dump(value: Any) -> str:
    """yaml-cpp ``YAML::Dump`` text of nested dicts/lists of str, int, float, bool, None."""
    if isinstance(value, dict | list) and value:
        return '\n'.join(_block(value))
    return _inline(value)
