"""Parameter value encoding on the wire (PARAM_VALUE / PARAM_SET), by MAV_PARAM_TYPE.

PARAM_VALUE.param_value is always a float32 field. ArduPilot casts integers to float
(the integer 8 travels as 8.0). PX4 declares MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE:
the integer's little-endian bytes are copied into the float's four bytes, so the integer 1
reads as 1.4e-45 (docs/mavlink.md). Decode by ``param_type``; never guess from the value.
"""

from __future__ import annotations

import math
import struct

from asmc_offboard.link.modes import AutopilotKind

# MAV_PARAM_TYPE -> (struct code of the integer, is_integer)
MAV_PARAM_TYPE_UINT8, MAV_PARAM_TYPE_INT8 = 1, 2
MAV_PARAM_TYPE_UINT16, MAV_PARAM_TYPE_INT16 = 3, 4
MAV_PARAM_TYPE_UINT32, MAV_PARAM_TYPE_INT32 = 5, 6
MAV_PARAM_TYPE_UINT64, MAV_PARAM_TYPE_INT64 = 7, 8
MAV_PARAM_TYPE_REAL32, MAV_PARAM_TYPE_REAL64 = 9, 10

_INT_CODES: dict[int, str] = {
    MAV_PARAM_TYPE_UINT8: "<B",
    MAV_PARAM_TYPE_INT8: "<b",
    MAV_PARAM_TYPE_UINT16: "<H",
    MAV_PARAM_TYPE_INT16: "<h",
    MAV_PARAM_TYPE_UINT32: "<I",
    MAV_PARAM_TYPE_INT32: "<i",
}
_REAL_TYPES = (MAV_PARAM_TYPE_REAL32, MAV_PARAM_TYPE_REAL64)


def _check_type(param_type: int) -> int:
    param_type = int(param_type)
    if param_type not in _INT_CODES and param_type not in _REAL_TYPES:
        raise ValueError(
            f"unsupported MAV_PARAM_TYPE {param_type}; a 4-byte PARAM_VALUE carries types 1-6 and 9"
        )
    return param_type


def decode_param_value(
    raw: bytes | float, param_type: int, autopilot: AutopilotKind
) -> int | float:
    """PARAM_VALUE.param_value -> the parameter's value (int for integer types, else float).

    ``raw`` is preferably the field's 4 little-endian bytes as received (exact even for bit
    patterns that are float NaNs); a Python float is accepted and re-packed as float32.
    """
    param_type = _check_type(param_type)
    if isinstance(raw, (bytes, bytearray)):
        if len(raw) != 4:
            raise ValueError(f"param_value must be 4 bytes, got {len(raw)}")
        field = bytes(raw)
    else:
        field = struct.pack("<f", float(raw))
    as_float = struct.unpack("<f", field)[0]
    if param_type in _REAL_TYPES:
        return float(as_float)
    if autopilot is AutopilotKind.PX4:
        code = _INT_CODES[param_type]
        size = struct.calcsize(code)
        return int(struct.unpack(code, field[:size])[0])
    if not math.isfinite(as_float):
        raise ValueError(f"integer parameter arrived as non-finite float {as_float!r}")
    return int(round(as_float))


def encode_param_value(value: float, param_type: int, autopilot: AutopilotKind) -> float:
    """Value -> the float to put in PARAM_SET.param_value for this autopilot and type.

    For PX4 integers the returned float carries the integer's bytes (it prints as a
    denormal); send it through a float32 field unchanged.
    """
    param_type = _check_type(param_type)
    if param_type in _REAL_TYPES:
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"parameter value must be finite, got {value!r}")
        return v
    if isinstance(value, float) and not value.is_integer():
        raise ValueError(f"integer parameter (MAV_PARAM_TYPE {param_type}) cannot take {value!r}")
    ivalue = int(value)
    code = _INT_CODES[param_type]
    try:
        packed = struct.pack(code, ivalue)
    except struct.error:
        raise ValueError(
            f"value {ivalue} is out of range for MAV_PARAM_TYPE {param_type} ({code[1:]})"
        ) from None
    if autopilot is AutopilotKind.PX4:
        field = packed.ljust(4, b"\x00")
        as_float = struct.unpack("<f", field)[0]
        if struct.pack("<f", as_float) != field:
            # a signalling-NaN bit pattern: the float32 -> double -> float32 trip quiets it
            raise ValueError(
                f"PX4 integer {ivalue} cannot be sent byte-wise through a Python float "
                "(its bytes are a signalling NaN)"
            )
        return as_float
    return float(ivalue)


def param_id_str(param_id: str | bytes) -> str:
    """PARAM_VALUE.param_id (up to 16 chars, NUL-padded) -> str."""
    if isinstance(param_id, bytes):
        param_id = param_id.decode("ascii", errors="replace")
    return param_id.split("\x00", 1)[0]
