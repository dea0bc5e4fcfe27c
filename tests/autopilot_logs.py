"""Minimal writers of the autopilot log formats `report --autopilot-log` reads, so tests carry
no binary files: PX4 ULog (docs.px4.io, "ULog File Format") and ArduPilot dataflash (.BIN, the
FMT-described binary records pymavlink's DFReader reads)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

ULOG_MAGIC = b"ULog\x01\x12\x35"
ULOG_TYPES = {"uint64_t": "Q", "float": "f", "double": "d", "uint8_t": "B", "int32_t": "i"}


def _ulog_msg(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def write_ulog(path: Path, topics: dict[str, dict[str, np.ndarray]],
               types: dict[str, str] | None = None) -> Path:
    """A ULog with one instance of each topic; fields {name: array}, `timestamp` (µs) first.
    Field types default to float (timestamp: uint64_t)."""
    types = types or {}
    out = bytearray(ULOG_MAGIC + b"\x01" + struct.pack("<Q", 0))
    out += _ulog_msg(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
    for name, fields in topics.items():
        decl = "".join(f"{'uint64_t' if f == 'timestamp' else types.get(f, 'float')} {f};"
                       for f in fields)
        out += _ulog_msg(b"F", f"{name}:{decl}".encode())
    for msg_id, (name, fields) in enumerate(topics.items()):
        out += _ulog_msg(b"A", struct.pack("<BH", 0, msg_id) + name.encode())
    for msg_id, (name, fields) in enumerate(topics.items()):
        codes = "<" + "".join("Q" if f == "timestamp" else ULOG_TYPES[types.get(f, "float")]
                              for f in fields)
        for row in zip(*fields.values()):
            values = [int(v) if c in "QBi" else float(v) for v, c in zip(row, codes[1:])]
            out += _ulog_msg(b"D", struct.pack("<H", msg_id) + struct.pack(codes, *values))
    path.write_bytes(bytes(out))
    return path


DF_HEAD = b"\xa3\x95"
# "L" (1e-7 deg) and "e" (1e-2) are int32 on the wire: rows carry the raw integers.
DF_CODES = {"Q": "Q", "B": "B", "f": "f", "d": "d", "n": "4s", "N": "16s", "Z": "64s",
            "L": "i", "e": "i"}


def _df_fmt(type_id: int, name: str, fmt: str, columns: str) -> bytes:
    length = 3 + struct.calcsize("<" + "".join(DF_CODES[c] for c in fmt))
    return DF_HEAD + bytes([128]) + struct.pack("<BB4s16s64s", type_id, length, name.encode(),
                                                fmt.encode(), columns.encode())


def write_dataflash(path: Path, messages: dict[str, tuple[str, str, list[tuple]]]) -> Path:
    """A dataflash log: {name: (format chars, "Col1,Col2", rows)}, written in time order of
    their first column (TimeUS)."""
    out = bytearray(_df_fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns"))
    ids = {}
    for i, (name, (fmt, cols, _)) in enumerate(messages.items()):
        ids[name] = 129 + i
        out += _df_fmt(ids[name], name, fmt, cols)
    records = [(row[0], name, row) for name, (_, _, rows) in messages.items() for row in rows]
    for _, name, row in sorted(records, key=lambda r: r[0]):
        fmt = messages[name][0]
        out += DF_HEAD + bytes([ids[name]]) + struct.pack(
            "<" + "".join(DF_CODES[c] for c in fmt), *row)
    path.write_bytes(bytes(out))
    return path
