"""A message's CDR as one precomputed layout: its strings and sequence lengths fixed, its numbers free.

rosbags serialises a message by walking it in generated Python (1-2 us for a Twist, milliseconds
for a /tf of 200 robots); a topic's samples, though, differ only in their numbers: the frame ids,
the child frames of /tf and the number of transforms stay. ``CdrLayout`` walks rosbags' definition
of the type once over an example message and keeps every byte that is not a number; ``pack``
then writes a sample's numbers in place with ``struct`` (one C call per run of numbers between two
strings). CDR aligns each number to its size counted from after the 4-byte encapsulation header,
and padding is zero, as in ``runtime/records.py``'s ``cdr_packer``. rosbags stays the definition:
tests/test_ros2_cdr.py compares the bytes with its serialiser's for every type the swarm publishes.

    >>> from zenswarm.core.ros2_types import Ros2Types
    >>> from zenswarm.core.ros2_msgs import twist, pose_stamped
    >>> t = Ros2Types.of("jazzy")
    >>> tw = CdrLayout(t.store, twist(t, 0.0, 0.0))
    >>> tw.count, tw.pack(0.2, 0.0, 0.0, 0.0, 0.0, -0.5) == t.encode(twist(t, 0.2, -0.5))
    (6, True)
    >>> pose = CdrLayout(t.store, pose_stamped(t, 0.0, 0.0, 0.0, 0.0))     # frame "map" kept, 9 numbers free
    >>> pose.count, len(pose.pack(12, 500_000_000, 1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    (9, 76)
"""

from __future__ import annotations

import struct
from functools import partial

from rosbags.typesys.store import Nodetype

#: rosbags' primitive names -> (struct code, size)
NUMBERS = {"bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1), "int8": ("b", 1), "uint8": ("B", 1),
           "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4), "uint32": ("I", 4), "int64": ("q", 8),
           "uint64": ("Q", 8), "float32": ("f", 4), "float64": ("d", 8)}
HEADER = b"\x00\x01\x00\x00"     # CDR little-endian, rmw_zenoh's (and rosbags') encapsulation


class CdrLayout:
    """The CDR of messages shaped like ``example`` (same strings, same sequence lengths): ``pack``
    takes every number of the message in the order of its definition and returns the bytes rosbags
    would write. Raises ValueError for a type it cannot lay out (wstrings)."""

    def __init__(self, store, example):
        self.store = store
        self._fixed = bytearray()           # the message after the header, numbers zero
        self._runs: list[list] = []         # [offset, format, first number, end number] per run of numbers
        self.count = 0
        self._walk(example.__msgtype__, example)
        self.size = len(HEADER) + len(self._fixed)
        self._base = HEADER + bytes(self._fixed)
        self._structs = [(struct.Struct("<" + fmt), len(HEADER) + at, lo, hi) for at, fmt, lo, hi in self._runs]
        if len(self._structs) == 1 and self._structs[0][1] == len(HEADER) and self._structs[0][0].size == len(self._fixed):
            # numbers only (a Twist): one call, the header as its first four values
            self.pack = partial(struct.Struct("<4B" + self._runs[0][1]).pack, *HEADER)

    def pack(self, *numbers) -> bytes:
        if len(numbers) != self.count:
            raise ValueError(f"this layout takes {self.count} numbers, got {len(numbers)}")
        buf = bytearray(self._base)
        for s, at, lo, hi in self._structs:
            s.pack_into(buf, at, *numbers[lo:hi])
        return bytes(buf)

    # the walk: rosbags' field definitions, in order ------------------------------------------------------
    def _number(self, ros: str) -> None:
        code, size = NUMBERS[ros]
        pad = -len(self._fixed) % size
        if self._runs and self._runs[-1][0] + struct.calcsize("<" + self._runs[-1][1]) == len(self._fixed):
            self._runs[-1][1] += "x" * pad + code       # padding within a run is zero, as struct writes it
            self._runs[-1][3] += 1
        else:
            self._fixed += bytes(pad)
            self._runs.append([len(self._fixed), code, self.count, self.count + 1])
            pad = 0
        self._fixed += bytes(pad + size)
        self.count += 1

    def _constant_u32(self, value: int) -> None:
        self._fixed += bytes(-len(self._fixed) % 4) + value.to_bytes(4, "little")

    def _string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self._constant_u32(len(data))
        self._fixed += data

    def _value(self, node: tuple, value) -> None:
        kind, detail = node
        if kind == Nodetype.BASE:
            ros = detail[0]
            if ros == "string":
                self._string(value)
            elif ros in NUMBERS:
                self._number(ros)
            else:
                raise ValueError(f"no fixed layout for a {ros}")
        elif kind == Nodetype.NAME:
            self._walk(detail, value)
        elif kind == Nodetype.ARRAY:
            for item in value:
                self._value(detail[0], item)
        elif kind == Nodetype.SEQUENCE:
            self._constant_u32(len(value))
            for item in value:
                self._value(detail[0], item)
        else:
            raise ValueError(f"no fixed layout for node type {kind}")

    def _walk(self, ros_type: str, message) -> None:
        _, fields = self.store.fielddefs[ros_type]
        for name, node in fields:
            self._value(node, getattr(message, name))
