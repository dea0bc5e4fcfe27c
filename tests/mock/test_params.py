"""The mock's parameters without a running vehicle: integer and float values in the PARAM_VALUE
float field (PX4's bytewise and ArduPilot's C-cast encodings), and the table's range checks."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl_mock.params import (
    MAV_PARAM_TYPE_INT8,
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    MAV_PARAM_TYPE_UINT16,
    ParamEncoding,
    decode_wire,
    encode_wire,
    int_range,
    is_signalling_nan_pattern,
)
from sitl_mock.px4 import Px4Autopilot


def test_that_px4_sends_integer_one_as_the_float_with_the_same_bytes():
    field = encode_wire(1, MAV_PARAM_TYPE_INT32, ParamEncoding.BYTEWISE)
    assert field == pytest.approx(1.4e-45, rel=0.01)
    assert struct.pack("<f", field) == struct.pack("<i", 1)
    assert encode_wire(8, MAV_PARAM_TYPE_INT32, ParamEncoding.C_CAST) == 8.0


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_UINT16, MAV_PARAM_TYPE_INT32]),
       st.sampled_from(list(ParamEncoding)), st.data())
def test_that_integer_params_round_trip_through_the_wire_field(ptype, enc, data):
    lo, hi = int_range(ptype)
    if enc is ParamEncoding.C_CAST:
        lo, hi = max(lo, -(2**24)), min(hi, 2**24)  # exact in a float32
    v = data.draw(st.integers(lo, hi))
    raw = struct.pack({2: "<b", 3: "<H", 6: "<i"}[ptype], v).ljust(4, b"\0")
    if enc is ParamEncoding.BYTEWISE and is_signalling_nan_pattern(raw):
        with pytest.raises(ValueError, match="signalling-NaN"):
            encode_wire(v, ptype, enc)
        return
    assert decode_wire(encode_wire(v, ptype, enc), ptype, enc) == v


def test_that_a_signalling_nan_integer_is_refused_not_corrupted():
    with pytest.raises(ValueError, match="signalling-NaN"):
        encode_wire(-4194305, MAV_PARAM_TYPE_INT32, ParamEncoding.BYTEWISE)
    assert decode_wire(encode_wire(-1, MAV_PARAM_TYPE_INT32, ParamEncoding.BYTEWISE),
                       MAV_PARAM_TYPE_INT32, ParamEncoding.BYTEWISE) == -1


def test_that_bad_wire_values_are_refused():
    with pytest.raises(ValueError, match="not an integer"):
        decode_wire(2.5, MAV_PARAM_TYPE_INT32, ParamEncoding.C_CAST)
    with pytest.raises(ValueError, match="non-finite"):
        decode_wire(float("nan"), MAV_PARAM_TYPE_REAL32, ParamEncoding.BYTEWISE)
    with pytest.raises(ValueError, match="padding"):  # 0x00010000 is not an int8
        decode_wire(struct.unpack("<f", struct.pack("<i", 65536))[0], MAV_PARAM_TYPE_INT8,
                    ParamEncoding.BYTEWISE)
    table = Px4Autopilot.make_params()
    with pytest.raises(ValueError, match=r"COM_OBL_RC_ACT: 9.0 outside \[0, 7\]"):
        table.set("COM_OBL_RC_ACT", 9)
    with pytest.raises(KeyError, match="NOPE"):
        table.get("NOPE")
    with pytest.raises(ValueError, match="param_type 9"):
        table.set_from_wire("COM_OBL_RC_ACT", 1.0, 9)
