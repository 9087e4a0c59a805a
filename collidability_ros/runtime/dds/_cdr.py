"""Plain-CDR (XCDR1, little endian) codec generator for ROS 2 message field definitions.

For every message type a serializer and a deserializer are generated as Python source from
rosbags-style field definitions (see :mod:`collidability_ros.runtime.dds.interfaces`), then
compiled once. Nested structs are inlined; consecutive primitives whose alignment is known at
generation time are packed with one :func:`struct.pack` call. Alignment follows CDR: each
primitive is aligned to its size (max 8) relative to the byte after the 4-byte encapsulation
header; an empty primitive sequence adds no padding for its elements (as rmw_cyclonedds and
rosbags do).

Value conventions (as rclpy): ``byte`` is a length-1 :class:`bytes`, other integers are
:class:`int`, ``bool`` is :class:`bool`, strings are :class:`str`. Primitive sequences serialize
from any sequence (list, tuple, :class:`array.array`, numpy array; ``bytes`` for ``uint8[]``) and
deserialize to :class:`list`.
"""

from __future__ import annotations

from collections.abc import Callable
import struct
from typing import Any

import numpy as np

__all__ = ['PRIMITIVES', 'FieldType', 'generate_codec']

# ROS primitive -> (struct code, size [bytes], default value)
PRIMITIVES: dict[str, tuple[str, int, Any]] = {
    'bool': ('?', 1, False),
    'byte': ('c', 1, b'\x00'),
    'char': ('B', 1, 0),
    'int8': ('b', 1, 0),
    'uint8': ('B', 1, 0),
    'int16': ('h', 2, 0),
    'uint16': ('H', 2, 0),
    'int32': ('i', 4, 0),
    'uint32': ('I', 4, 0),
    'int64': ('q', 8, 0),
    'uint64': ('Q', 8, 0),
    'float32': ('f', 4, 0.0),
    'float64': ('d', 8, 0.0),
}

# A field type: ('prim', name) | ('string',) | ('msg', ros_type) | ('array', sub, n) | ('seq', sub)
FieldType = tuple


def _pack_prim_seq(code: str, value: Any, n: int) -> bytes:
    """Pack ``n`` primitives of struct ``code`` little endian (fast path for numpy and bytes)."""
    if isinstance(value, np.ndarray):
        return np.ascontiguousarray(value, dtype='<' + ('u1' if code == 'c' else code)).tobytes()
    if code in 'Bc' and isinstance(value, (bytes, bytearray, memoryview)):
        return bytes(value)
    return struct.pack(f'<{n}{code}', *value)


class _Gen:
    """Source-code generator for one message type (serializer or deserializer)."""

    def __init__(self, fields_of: Callable[[str], list[tuple[str, FieldType]]], endian: str):
        self.fields_of = fields_of
        self.e = endian
        self.lines: list[str] = []
        self.n = 0
        self.mod = 8  # offset is known modulo self.mod ...
        self.rem = 0  # ... to be self.rem
        self.fmt = ''  # pending primitive group (serializer: exprs, deserializer: targets)
        self.items: list[str] = []
        self.size = 0
        self.classes: dict[str, str] = {}

    def tmp(self) -> str:
        self.n += 1
        return f'_v{self.n}'

    def emit(self, ind: int, line: str) -> None:
        self.lines.append('    ' * ind + line)

    def align(self, ind: int, a: int) -> None:
        """Add padding for alignment ``a`` to the pending group, or dynamically if unknown."""
        if a == 1:
            return
        if a <= self.mod:
            pad = (-self.rem) % a
            if pad:
                self.fmt += f'{pad}x'
                self.size += pad
                self.rem = (self.rem + pad) % self.mod
            return
        self.flush(ind)
        self.dyn_align(ind, a)
        self.mod, self.rem = a, 0

    def advance(self, nbytes: int) -> None:
        self.rem = (self.rem + nbytes) % self.mod

    def unknown(self) -> None:
        self.mod, self.rem = 1, 0


class _SerGen(_Gen):
    def flush(self, ind: int) -> None:
        if self.fmt:
            args = ', '.join(self.items)
            self.emit(ind, f"buf += _pack('<{self.fmt}'{', ' if args else ''}{args})")
        self.fmt, self.items, self.size = '', [], 0

    def dyn_align(self, ind: int, a: int) -> None:
        if a > 1:
            self.emit(ind, f'buf += _Z[:(4 - len(buf)) % {a}]')

    def prim(self, ind: int, name: str, expr: str) -> None:
        code, size, _ = PRIMITIVES[name]
        self.align(ind, size)
        self.fmt += code
        self.items.append(expr)
        self.advance(size)

    def field(self, ind: int, ftype: FieldType, expr: str) -> None:
        kind = ftype[0]
        if kind == 'prim':
            self.prim(ind, ftype[1], expr)
        elif kind == 'string':
            s = self.tmp()
            self.emit(ind, f'{s} = {expr}.encode()')
            self.prim(ind, 'uint32', f'len({s}) + 1')
            self.flush(ind)
            self.emit(ind, f'buf += {s}')
            self.emit(ind, 'buf.append(0)')
            self.unknown()
        elif kind == 'msg':
            for fname, sub in self.fields_of(ftype[1]):
                self.field(ind, sub, f'{expr}.{fname}')
        elif kind in ('seq', 'array'):
            sub = ftype[1]
            v = self.tmp()
            self.emit(ind, f'{v} = {expr}')
            if kind == 'seq':
                self.prim(ind, 'uint32', f'len({v})')
            if sub[0] == 'prim':
                code, size, _ = PRIMITIVES[sub[1]]
                if kind == 'array' and self.mod >= size:
                    self.align(ind, size)
                    self.fmt += f'{ftype[2]}{code}'
                    self.items.append(f'*{v}')
                    self.advance(size * ftype[2])
                    return
                self.flush(ind)
                self.emit(ind, f'if len({v}):')
                self.dyn_align(ind + 1, size)
                self.emit(ind + 1, f"buf += _pack_seq('{code}', {v}, len({v}))")
                self.unknown()
                return
            self.flush(ind)
            e = self.tmp()
            self.emit(ind, f'for {e} in {v}:')
            self.unknown()
            self.field(ind + 1, sub, e)
            self.flush(ind + 1)
            self.unknown()
        else:
            raise ValueError(f'unsupported field type {ftype!r}')


class _DesGen(_Gen):
    def flush(self, ind: int) -> None:
        if self.fmt:
            targets = ''.join(f'{t}, ' for t in self.items)
            self.emit(ind, f"{targets}= _unpack_from('{self.e}{self.fmt}', data, pos)")
            self.emit(ind, f'pos += {self.size}')
        self.fmt, self.items, self.size = '', [], 0

    def dyn_align(self, ind: int, a: int) -> None:
        if a > 1:
            self.emit(ind, f'pos += (4 - pos) % {a}')

    def prim(self, ind: int, name: str) -> str:
        code, size, _ = PRIMITIVES[name]
        self.align(ind, size)
        t = self.tmp()
        self.fmt += code
        self.items.append(t)
        self.size += size
        self.advance(size)
        return t

    def field(self, ind: int, ftype: FieldType) -> str:
        """Emit code reading one field; return the expression holding its value."""
        kind = ftype[0]
        if kind == 'prim':
            return self.prim(ind, ftype[1])
        if kind == 'string':
            n = self.prim(ind, 'uint32')
            self.flush(ind)
            s = self.tmp()
            self.emit(ind, f"{s} = str(data[pos:pos + {n} - 1], 'utf-8')")
            self.emit(ind, f'pos += {n}')
            self.unknown()
            return s
        if kind == 'msg':
            cls = self.classes.setdefault(ftype[1], f'_C{len(self.classes)}')
            args = [f'{fname}={self.field(ind, sub)}' for fname, sub in self.fields_of(ftype[1])]
            return f'{cls}({", ".join(args)})'
        if kind in ('seq', 'array'):
            sub = ftype[1]
            if kind == 'seq':
                n = self.prim(ind, 'uint32')
                self.flush(ind)
            else:
                n = str(ftype[2])
            v = self.tmp()
            if sub[0] == 'prim':
                code, size, _ = PRIMITIVES[sub[1]]
                self.flush(ind)
                self.emit(ind, f'if {n}:')
                self.dyn_align(ind + 1, size)
                fmt = f"f'{self.e}{{{n}}}{code}'"
                self.emit(ind + 1, f'{v} = list(_unpack_from({fmt}, data, pos))')
                self.emit(ind + 1, f'pos += {n} * {size}')
                self.emit(ind, 'else:')
                self.emit(ind + 1, f'{v} = []')
                self.unknown()
                return v
            self.flush(ind)
            self.emit(ind, f'{v} = []')
            self.emit(ind, f'for _ in range({n}):')
            self.unknown()
            elem = self.field(ind + 1, sub)
            self.flush(ind + 1)
            self.emit(ind + 1, f'{v}.append({elem})')
            self.unknown()
            return v
        raise ValueError(f'unsupported field type {ftype!r}')


def generate_codec(
    ros_type: str,
    fields_of: Callable[[str], list[tuple[str, FieldType]]],
    class_of: Callable[[str], type],
    endian: str = '<',
) -> tuple[Callable[[Any], bytes], Callable[[Any, int], tuple[Any, int]], str]:
    """Generate ``(serialize, deserialize, source)`` for ``ros_type``.

    ``serialize(msg) -> bytes`` returns the CDR payload with the encapsulation header
    ``00 01 00 00`` (always little endian). ``deserialize(data, pos) -> (msg, end_pos)`` reads a
    payload whose header ends at ``pos`` (normally 4) in byte order ``endian``.
    """
    ser = _SerGen(fields_of, '<')
    ser.emit(1, "buf = bytearray(b'\\x00\\x01\\x00\\x00')")
    ser.field(1, ('msg', ros_type), 'msg')
    ser.flush(1)
    ser.emit(1, 'return bytes(buf)')
    des = _DesGen(fields_of, endian)
    result = des.field(1, ('msg', ros_type))
    des.flush(1)
    des.emit(1, f'return {result}, pos')
    source = '\n'.join(
        ['def serialize(msg):', *ser.lines, '', 'def deserialize(data, pos):', *des.lines]
    )
    namespace: dict[str, Any] = {
        '_pack': struct.pack,
        '_unpack_from': struct.unpack_from,
        '_pack_seq': _pack_prim_seq,
        '_Z': bytes(8),
    }
    namespace.update({alias: class_of(name) for name, alias in des.classes.items()})
    exec(compile(source, f'<cdr {ros_type}>', 'exec'), namespace)  # noqa: S102 - generated code
    return namespace['serialize'], namespace['deserialize'], source
