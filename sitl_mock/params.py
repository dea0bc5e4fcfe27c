"""The vehicle's parameter table and its wire encoding (PARAM_VALUE / PARAM_SET).

A real autopilot stores typed parameters and speaks one float32 field on the wire:

* PX4 (declares ``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``) copies an integer's
  little-endian bytes into the float's four bytes: INT32 ``1`` travels as the float 1.4e-45.
* ArduPilot (``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST``) casts: INT8 ``8`` travels as 8.0.

`ParamTable` holds `ParamSpec`s (name, MAV_PARAM_TYPE, default, allowed range, unit) and their
current values; `encode_wire` / `decode_wire` turn values into the float field and back by
``param_type`` and encoding. A PARAM_SET with a wrong type, an out-of-range or a non-finite value
is refused; like the real autopilots, the reply is then a PARAM_VALUE with the unchanged value.
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass

MAV_PARAM_TYPE_UINT8, MAV_PARAM_TYPE_INT8 = 1, 2
MAV_PARAM_TYPE_UINT16, MAV_PARAM_TYPE_INT16 = 3, 4
MAV_PARAM_TYPE_UINT32, MAV_PARAM_TYPE_INT32 = 5, 6
MAV_PARAM_TYPE_REAL32 = 9

_INT_FORMATS: dict[int, str] = {
    MAV_PARAM_TYPE_UINT8: "<B",
    MAV_PARAM_TYPE_INT8: "<b",
    MAV_PARAM_TYPE_UINT16: "<H",
    MAV_PARAM_TYPE_INT16: "<h",
    MAV_PARAM_TYPE_UINT32: "<I",
    MAV_PARAM_TYPE_INT32: "<i",
}
_INT_RANGES: dict[int, tuple[int, int]] = {
    MAV_PARAM_TYPE_UINT8: (0, 255),
    MAV_PARAM_TYPE_INT8: (-128, 127),
    MAV_PARAM_TYPE_UINT16: (0, 65535),
    MAV_PARAM_TYPE_INT16: (-32768, 32767),
    MAV_PARAM_TYPE_UINT32: (0, 2**32 - 1),
    MAV_PARAM_TYPE_INT32: (-(2**31), 2**31 - 1),
}


class ParamEncoding(enum.Enum):
    """How an integer parameter travels in PARAM_VALUE.param_value (a float32)."""

    BYTEWISE = "bytewise"  # PX4
    C_CAST = "c_cast"  # ArduPilot


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: wire name (<= 16 chars), MAV_PARAM_TYPE, default and allowed [min, max]."""

    name: str
    param_type: int
    default: float
    min_value: float
    max_value: float
    unit: str = ""
    description: str = ""

    def __post_init__(self) -> None:
        if not 0 < len(self.name) <= 16:
            raise ValueError(f"parameter name {self.name!r} must be 1..16 characters")
        if self.param_type not in _INT_FORMATS and self.param_type != MAV_PARAM_TYPE_REAL32:
            raise ValueError(f"{self.name}: unsupported MAV_PARAM_TYPE {self.param_type}")
        if not self.min_value <= self.default <= self.max_value:
            raise ValueError(f"{self.name}: default {self.default} outside "
                             f"[{self.min_value}, {self.max_value}]")

    @property
    def is_integer(self) -> bool:
        return self.param_type in _INT_FORMATS


def _float32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


def encode_wire(value: float, param_type: int, encoding: ParamEncoding) -> float:
    """A parameter value -> the float32 PARAM_VALUE.param_value field (as a Python float)."""
    if param_type == MAV_PARAM_TYPE_REAL32:
        return _float32(float(value))
    fmt = _INT_FORMATS.get(param_type)
    if fmt is None:
        raise ValueError(f"unsupported MAV_PARAM_TYPE {param_type}")
    if encoding is ParamEncoding.C_CAST:
        return float(int(value))
    raw = struct.pack(fmt, int(value)).ljust(4, b"\x00")
    if is_signalling_nan_pattern(raw):
        raise ValueError(f"integer {int(value)} is a signalling-NaN bit pattern in the float "
                         "field; a float round trip would change it")
    return struct.unpack("<f", raw)[0]


def is_signalling_nan_pattern(raw4: bytes) -> bool:
    """True if 4 little-endian bytes read as a float32 signalling NaN (quieted by any copy)."""
    (u,) = struct.unpack("<I", raw4)
    return (u & 0x7F800000) == 0x7F800000 and (u & 0x007FFFFF) != 0 and not u & 0x00400000


def decode_wire(field: float, param_type: int, encoding: ParamEncoding) -> float:
    """The float32 PARAM_SET.param_value field -> the value it stands for (ints as float).

    Raises ValueError for a field that is not a valid value of ``param_type`` (e.g. 2.5 for an
    integer under C_CAST, NaN, or a bytewise pattern whose padding bytes are not zero).
    """
    if param_type == MAV_PARAM_TYPE_REAL32:
        value = float(field)
        if not math.isfinite(value):
            raise ValueError(f"non-finite value {value!r}")
        return value
    fmt = _INT_FORMATS.get(param_type)
    if fmt is None:
        raise ValueError(f"unsupported MAV_PARAM_TYPE {param_type}")
    if encoding is ParamEncoding.C_CAST:
        value = float(field)
        if not math.isfinite(value) or value != math.floor(value):
            raise ValueError(f"{value!r} is not an integer")
        return value
    raw = struct.pack("<f", field)
    size = struct.calcsize(fmt)
    if any(raw[size:]):
        raise ValueError(f"bytewise field {raw.hex()} has non-zero padding for a {size}-byte int")
    return float(struct.unpack(fmt, raw[:size])[0])


class ParamTable:
    """Current values of one autopilot's parameters, in a fixed order (the wire index)."""

    def __init__(self, specs: tuple[ParamSpec, ...], encoding: ParamEncoding) -> None:
        names = [s.name for s in specs]
        if len(set(names)) != len(names):
            raise ValueError("duplicate parameter names in table")
        self._specs = specs
        self._index = {s.name: i for i, s in enumerate(specs)}
        self._values = [float(s.default) for s in specs]
        self.encoding = encoding

    def __len__(self) -> int:
        return len(self._specs)

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def spec(self, name: str) -> ParamSpec:
        try:
            return self._specs[self._index[name]]
        except KeyError:
            raise KeyError(f"unknown parameter {name!r}") from None

    def index_of(self, name: str) -> int:
        return self._index[name]

    def name_at(self, index: int) -> str | None:
        return self._specs[index].name if 0 <= index < len(self._specs) else None

    def get(self, name: str) -> float:
        """The value (integers as whole floats); KeyError for an unknown name."""
        return self._values[self._index[name]] if name in self._index else self._unknown(name)

    def get_int(self, name: str) -> int:
        return int(self.get(name))

    @staticmethod
    def _unknown(name: str) -> float:
        raise KeyError(f"unknown parameter {name!r}")

    def set(self, name: str, value: float) -> None:
        """Set a value in the parameter's units; ValueError naming the range if out of it."""
        spec = self.spec(name)
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{name}: non-finite value {value!r}")
        if spec.is_integer and value != math.floor(value):
            raise ValueError(f"{name}: {value!r} is not an integer")
        if not spec.min_value <= value <= spec.max_value:
            raise ValueError(f"{name}: {value} outside [{spec.min_value}, {spec.max_value}]")
        if spec.is_integer:
            encode_wire(value, spec.param_type, self.encoding)  # refuses unsendable patterns
        self._values[self._index[name]] = _float32(value) if not spec.is_integer else value

    def set_from_wire(self, name: str, field: float, param_type: int) -> None:
        """Apply a PARAM_SET; ValueError when its type, encoding or range is wrong."""
        spec = self.spec(name)
        if int(param_type) != spec.param_type:
            raise ValueError(f"{name}: param_type {param_type}, the parameter is {spec.param_type}")
        self.set(name, decode_wire(field, spec.param_type, self.encoding))

    def wire_value(self, name: str) -> float:
        spec = self.spec(name)
        return encode_wire(self.get(name), spec.param_type, self.encoding)

    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self._specs)


def int_range(param_type: int) -> tuple[int, int]:
    """The representable range of an integer MAV_PARAM_TYPE."""
    return _INT_RANGES[param_type]
