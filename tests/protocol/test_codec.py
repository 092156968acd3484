"""Codec round trips at minimum, maximum and typical values for every message, and the one error type."""
from __future__ import annotations

import math

import can
import numpy as np
import pytest

from protocol.codec import get_codec
from protocol.errors import ProtocolError

codec = get_codec()


def _messages():
    for info in codec._by_id.values():
        yield info


def _values(message, signals, where: str):
    out = {}
    for s in signals:
        lo, hi = s.minimum, s.maximum
        if s.is_float:
            lo, hi = max(lo, -1e6), min(hi, 1e6)
        if where == "min":
            v = lo
        elif where == "max":
            v = hi
        else:
            v = lo + 0.37 * (hi - lo)
        if not s.is_float and (s.scale == 1 or s.length == 1):
            v = int(round(v))
        out[s.name] = v
    return out


@pytest.mark.parametrize("where", ["min", "max", "typical"])
def test_round_trip_every_message(where):
    checked = 0
    for info in _messages():
        m = info.message
        mux_values = sorted(info.mux_values) if info.mux_name else [None]
        for mux in mux_values:
            sigs = [s for s in m.signals if not s.multiplexer_ids or (mux in s.multiplexer_ids)]
            values = _values(m, sigs, where)
            if info.mux_name:
                values[info.mux_name] = mux
            kwargs = dict(values)
            msg = codec.encode(info.device_class, info.kind, info.node, **kwargs)
            assert msg.arbitration_id == m.frame_id and len(msg.data) == m.length and not msg.is_extended_id
            frame = codec.decode(msg)
            assert (frame.device_class, frame.kind, frame.node) == (info.device_class, info.kind, info.node)
            for s in sigs:
                tol = (s.scale / 2 + 1e-12) if not s.is_float else 1e-6 * max(1, abs(values[s.name]))
                assert frame.signals[s.name] == pytest.approx(values[s.name], abs=tol), f"{m.name}.{s.name}"
            checked += 1
    assert checked > 700


@pytest.mark.parametrize("where", ["min", "max", "typical"])
def test_encode_gives_cantools_strict_bytes_and_refusals(where):
    """The packer behind encode gives what cantools' strict encode gives; what only cantools refuses (an
    infinite EMCY value) is still refused by it."""
    for info in _messages():
        m = info.message
        for mux in sorted(info.mux_values) if info.mux_name else [None]:
            sigs = [s for s in m.signals if not s.multiplexer_ids or (mux in s.multiplexer_ids)]
            values = _values(m, sigs, where)
            if info.mux_name:
                values[info.mux_name] = mux
            got = codec.encode(info.device_class, info.kind, info.node, **values)
            assert bytes(got.data) == m.encode(values, scaling=True, strict=True), m.name
    emcy = {"fault_code": 1, "state": 1, "detail": 0}
    with pytest.raises(Exception) as err:
        codec.encode("motor", "EMCY", 0, **emcy, value=math.inf)
    with pytest.raises(type(err.value)):
        codec.dbc_message("motor", "EMCY", 0).encode({**emcy, "value": math.inf}, scaling=True, strict=True)


def test_out_of_range_names_message_and_signal():
    with pytest.raises(ProtocolError) as exc:
        codec.encode("sma", "COMMAND", 3, current_setpoint=7.5, enable=1)
    e = exc.value
    assert (e.reason, e.message, e.signal) == ("OUT_OF_RANGE", "SMA3_COMMAND", "current_setpoint")
    assert "7.5" in str(e) and "SMA3_COMMAND" in str(e)


def test_nan_refused_and_missing_or_unknown_signals_named():
    with pytest.raises(ProtocolError, match="NOT_FINITE.*pressure_setpoint"):
        codec.encode("regulator", "COMMAND", 0, pressure_setpoint=math.nan, vent=0)
    with pytest.raises(ProtocolError, match="MISSING_SIGNAL.*vent"):
        codec.encode("regulator", "COMMAND", 0, pressure_setpoint=1e5)
    with pytest.raises(ProtocolError, match="UNKNOWN_SIGNAL.*bogus"):
        codec.encode("regulator", "COMMAND", 0, pressure_setpoint=1e5, vent=0, bogus=1)
    with pytest.raises(ProtocolError, match="OUT_OF_RANGE.*mode"):
        codec.encode("motor", "COMMAND", 0, mode=9, seq=0)
    with pytest.raises(ProtocolError, match="UNKNOWN_ID"):
        codec.encode("motor", "COMMAND", 16, mode=0, seq=0)


def test_decode_rejects_unknown_id_wrong_dlc_extended_remote_and_out_of_range():
    ok = codec.encode("lock", "STATUS", 1, position=0.5, locked=1, moving=0, commanded=1)
    with pytest.raises(ProtocolError, match="WRONG_DLC.*LOCK1_STATUS"):
        codec.decode(can.Message(arbitration_id=ok.arbitration_id, data=bytes(ok.data) + b"\0",
                                 is_extended_id=False))
    with pytest.raises(ProtocolError, match="UNKNOWN_ID"):
        codec.decode(can.Message(arbitration_id=0x7F0, data=b"", is_extended_id=False))
    with pytest.raises(ProtocolError, match="UNKNOWN_ID"):
        codec.decode(can.Message(arbitration_id=ok.arbitration_id, data=ok.data, is_extended_id=True))
    with pytest.raises(ProtocolError, match="BAD_FRAME"):
        codec.decode(can.Message(arbitration_id=ok.arbitration_id, dlc=4, is_remote_frame=True,
                                 is_extended_id=False))
    # a raw position of 0x7FFF * 1e-4 rad = 3.2767 rad is representable but beyond the 3.2 rad range
    raw = bytearray(ok.data)
    raw[0:2] = (0x7FFF).to_bytes(2, "little")
    with pytest.raises(ProtocolError) as exc:
        codec.decode(can.Message(arbitration_id=ok.arbitration_id, data=raw, is_extended_id=False))
    assert exc.value.signal == "position" and exc.value.reason == "OUT_OF_RANGE"


def test_float_nan_config_value_refused_on_decode():
    msg = codec.encode("motor", "CONFIG_REQ", 0, op=1, param=17, seq=1, value=0.01)
    raw = bytearray(msg.data)
    raw[4:8] = np.float32(np.nan).tobytes()
    with pytest.raises(ProtocolError, match="NOT_FINITE"):
        codec.decode(can.Message(arbitration_id=msg.arbitration_id, data=raw, is_extended_id=False))


def test_fuzz_100k_random_frames_only_protocol_errors():
    rng = np.random.default_rng(20261214)
    n = 100_000
    ids = rng.integers(0, 0x800, n)
    dlcs = rng.integers(0, 9, n)
    payload = rng.integers(0, 256, (n, 8), dtype=np.uint8)
    # steer a third of the frames onto real identifiers with their real DLC, so decode paths are exercised
    known = np.array(sorted(codec._by_id))
    pick = rng.random(n) < 0.33
    ids[pick] = rng.choice(known, pick.sum())
    decoded = errors = 0
    for i in range(n):
        fid = int(ids[i])
        dlc = int(dlcs[i])
        if pick[i]:
            dlc = codec._by_id[fid].message.length
        try:
            codec.decode_raw(fid, payload[i, :dlc].tobytes())
            decoded += 1
        except ProtocolError:
            errors += 1
    assert decoded + errors == n
    assert decoded > 1000 and errors > 50_000
