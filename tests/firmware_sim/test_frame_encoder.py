"""The generated frame encoders against the general path they stand in for (``Firmware._payload``: clip to
the wire range, then ``MessagePacker.encode``), on every message every device class sends, with values in
range, on and beyond the limits, ints, bools, numpy floats, -0.0 and values that are not finite; and the
frames ``Firmware._queue`` builds against ``can.Message``'s own constructor."""
from __future__ import annotations

import math
import random

import can
import numpy as np
import pytest

from firmware_sim.base import new_frame
from firmware_sim.frame_encoder import frame_encoder
from firmware_sim.link import link_pair
from firmware_sim.simulator import Simulator
from protocol.bench_file import parse_bench
from protocol.clock import SimClock
from protocol.tomlfile import TomlFile

CLASSES = ("motor", "loadcell", "daq", "sma", "lock", "regulator", "tracker")
KINDS = ("STATUS", "STATUS2", "HEARTBEAT", "EMCY", "CONFIG_RESP")


def _bench_text() -> str:
    text = '[bench]\nname = "every-class"\nrobot = "none"\n'
    for node, cls in enumerate(CLASSES):
        text += f'[[devices]]\nname = "{cls}0"\nclass = "{cls}"\nnode = {node}\nrole = "{cls}:0"\n'
    return text


@pytest.fixture(scope="module")
def devices():
    bench = parse_bench(TomlFile.parse(_bench_text(), "every-class.toml"))
    sim_bus, host_bus = link_pair("frame-encoder-test")
    sim = Simulator(bench, sim_bus, SimClock(), seed=0)
    return list(sim.devices.values())


def _value(rng: random.Random, lo, hi, is_float: bool):
    lo = -1e4 if lo is None else lo
    hi = 1e4 if hi is None else hi
    span = (hi - lo) or 1.0
    pick = rng.random()
    if pick < 0.3:
        return rng.uniform(lo, hi)
    if pick < 0.4:
        return rng.choice((lo, hi, float(lo), float(hi), lo - 1e-9 * span, hi + 1e-9 * span))
    if pick < 0.5:
        return rng.choice((lo - span, hi + span, lo - 1e6 * span, hi * 1e6 + 1.0))
    if pick < 0.6:
        return rng.randint(int(max(lo, -1e9)), int(min(hi, 1e9)))
    if pick < 0.65:
        return rng.choice((True, False))
    if pick < 0.75:
        return np.float64(rng.uniform(lo - 0.1 * span, hi + 0.1 * span))
    if pick < 0.8:
        return rng.choice((-0.0, 0.0, 0.5, -0.5, 1.5, 2.5))
    if pick < 0.85 and is_float:
        return float(np.float32(rng.uniform(lo, hi)))
    if pick < 0.9:
        return rng.choice((math.nan, math.inf, -math.inf)) if rng.random() < 0.3 else rng.uniform(lo, hi)
    return round(rng.uniform(lo, hi), 3)


def _general(fw, kind: str, signals: dict, packer):
    """``Firmware._payload`` (bytes) or the type of what it raises."""
    try:
        return fw._payload(kind, dict(signals), (packer, 0, None, None))
    except Exception as exc:          # noqa: BLE001 - the type is what is compared
        return type(exc)


def _fast(encode, signals: dict):
    try:
        return encode(dict(signals))
    except Exception as exc:          # noqa: BLE001
        return type(exc)


def test_every_device_message_encodes_as_the_general_path(devices):
    rng = random.Random(7)
    checked = fell_back = 0
    for fw in devices:
        for kind in KINDS:
            if kind not in fw._limits:
                continue
            packer = fw.codec.packer(fw.device_class, kind, fw.node)
            limits = fw._limits[kind]
            encode = frame_encoder(packer, limits, kind)
            assert encode is not None, (fw.device_class, kind)
            fields = {f[0]: f for f in packer.root}
            for _ in range(600):
                signals = {name: _value(rng, *limits[name], f[4]) for name, f in fields.items()}
                want, got = _general(fw, kind, signals, packer), _fast(encode, signals)
                if got is None:                  # left to the general path: only for a value it must refuse
                    fell_back += 1
                    assert any(isinstance(v, float) and not math.isfinite(v)
                               and not (kind == "EMCY" and k == "value") for k, v in signals.items())
                    continue
                assert got == want, (fw.device_class, kind, signals)
                checked += 1
    assert checked > 10000 and fell_back > 100


def _pool(lo, hi) -> list:
    """A few values, repeated: equal numbers of several types, on, inside and beyond the limits."""
    lo = -1e4 if lo is None else lo
    hi = 1e4 if hi is None else hi
    mid = (lo + hi) / 2
    return [lo, hi, float(lo), float(hi), 0, 0.0, -0.0, 1, 1.0, True, np.float64(1.0), mid, np.float64(mid),
            round(mid), float(round(mid)), hi + 1, float(hi + 1), lo - 1, float(lo - 1), 2 * hi + 7, 2.5, 3.5]


def test_repeated_values_give_the_bytes_of_packing_them_again(devices):
    """Values drawn from small pools, so that the payload cache answers most of them."""
    rng = random.Random(11)
    cached = 0
    for fw in devices:
        for kind in KINDS:
            if kind not in fw._limits:
                continue
            packer = fw.codec.packer(fw.device_class, kind, fw.node)
            limits = fw._limits[kind]
            encode = frame_encoder(packer, limits, kind)
            pools = {f[0]: _pool(*limits[f[0]]) for f in packer.root}
            encode.namespace["payloads"].clear()
            encode.namespace.update(caching=True, hits=0)
            for _ in range(400):
                signals = {name: rng.choice(pool[:6]) if rng.random() < 0.7 else rng.choice(pool)
                           for name, pool in pools.items()}
                got = _fast(encode, signals)
                if got is not None:
                    assert got == _general(fw, kind, signals, packer), (fw.device_class, kind, signals)
            cached += encode.namespace["hits"]
    assert cached > 1000


def test_a_message_whose_values_do_not_repeat_stops_and_resumes_its_lookups(devices):
    from firmware_sim.frame_encoder import CACHE_SIZE, REPROBE_CALLS

    fw = next(d for d in devices if d.device_class == "daq")
    packer = fw.codec.packer("daq", "STATUS", fw.node)
    encode = frame_encoder(packer, fw._limits["STATUS"], "STATUS")
    space = encode.namespace
    space["payloads"].clear()
    space.update(caching=True, hits=0)
    rng = random.Random(3)
    states = []
    for _ in range(CACHE_SIZE + REPROBE_CALLS + 10):
        signals = {f"ai{i}": rng.uniform(-10.0, 10.0) for i in range(4)}
        assert encode(dict(signals)) == _general(fw, "STATUS", signals, packer)
        states.append(space["caching"])
    assert states[0] and not states[CACHE_SIZE + 5] and states[-1]


def test_missing_and_unknown_signals_are_left_to_the_general_path(devices):
    fw = next(d for d in devices if d.device_class == "loadcell")
    packer = fw.codec.packer("loadcell", "STATUS", fw.node)
    encode = frame_encoder(packer, fw._limits["STATUS"], "STATUS")
    full = dict(force=0.5, raw_counts=12, saturated=0, tared=1, stale=0)
    assert encode(dict(full)) == _general(fw, "STATUS", full, packer)
    assert encode({k: v for k, v in full.items() if k != "stale"}) is None
    assert encode({**{k: v for k, v in full.items() if k != "stale"}, "other": 0}) is None
    assert encode({**full, "other": 0}) is None


def test_a_multiplexed_or_foreign_message_gets_no_encoder(devices):
    fw = devices[0]
    assert frame_encoder(fw.codec.packer("motor", "COMMAND", 0), None, "COMMAND") is None     # multiplexed
    assert frame_encoder(None, None, "STATUS") is None


def _status_and_heartbeats(fw) -> list:
    fw.outbox.clear()
    fw.rng = np.random.default_rng(0)
    fw.hb_counter = 0
    for _ in range(3):
        fw.send_status(1.0)
        fw._send_heartbeat(1.0)
    frames = [(m.arbitration_id, bytes(m.data), m.timestamp) for m in fw.outbox]
    fw.outbox.clear()
    return frames


def test_queued_frames_are_the_frames_of_the_general_path(devices):
    """Every device's status and heartbeat frames, through ``_queue`` with and without its encoders."""
    for fw in devices:
        _status_and_heartbeats(fw)                     # every kind encoded once: encoders in place
        fast = _status_and_heartbeats(fw)
        saved = dict(fw._fast)
        assert any(v[3] is not None for v in saved.values())
        fw._fast = {k: (v[0], v[1], v[2], None) for k, v in saved.items()}
        try:
            general = _status_and_heartbeats(fw)
        finally:
            fw._fast = saved
        assert fast and fast == general, fw.device_class


SLOTS = tuple(s for cls in can.Message.__mro__ for s in getattr(cls, "__slots__", ()) if not s.startswith("__"))


@pytest.mark.parametrize("data", [b"", b"\x01", bytes(range(8))])
def test_a_new_frame_has_every_field_of_the_constructor(data):
    want = can.Message(arbitration_id=0x2A1, data=data, is_extended_id=False)
    want.timestamp = 3.25
    got = new_frame(0x2A1, data, 3.25)
    assert SLOTS
    for name in SLOTS:
        assert getattr(got, name) == getattr(want, name), name
        assert type(getattr(got, name)) is type(getattr(want, name)), name
    assert got.equals(want)


def test_offsets_and_float32_signals_of_other_messages_pack_as_the_packer_does():
    """A message unlike bench.dbc's device messages: offsets, a signed field, a float32 signal."""
    from cantools.database.can import Message, Signal
    from cantools.database.conversion import BaseConversion

    from protocol.packing import packer_for

    signals = [Signal("a", 0, 16, is_signed=True, conversion=BaseConversion.factory(0.01, -3.5)),
               Signal("b", 16, 8, conversion=BaseConversion.factory(1, 0)),
               Signal("c", 24, 32, conversion=BaseConversion.factory(1, 0, is_float=True)),
               Signal("d", 56, 8, conversion=BaseConversion.factory(0.5, 0.25))]
    packer = packer_for(Message(0x321, "OTHER", 8, signals, strict=False))
    encode = frame_encoder(packer, {s.name: (None, None) for s in signals}, "OTHER")
    rng = random.Random(2)
    for _ in range(3000):
        values = {"a": rng.uniform(-300.0, 300.0), "b": rng.randint(0, 255),
                  "c": rng.choice((rng.uniform(-1e6, 1e6), -0.0, 0.0, 1)), "d": rng.uniform(0.25, 120.0)}
        assert encode(dict(values)) == packer.encode(values), values
