"""protocol.packing against cantools, the reference it replaces on the frame path: every message of
bench.dbc, encoded from random in-range values (and NaN where a float may carry it) and decoded from
random payloads, gives the same bytes, the same values of the same types, in the same order."""
from __future__ import annotations

import math
import random

import pytest

from protocol.codec import get_codec
from protocol.packing import packer_for

CODEC = get_codec()
MESSAGES = list(CODEC.db.messages)


def _random_value(sig, rng: random.Random):
    lo = sig.minimum if sig.minimum is not None else -1e3
    hi = sig.maximum if sig.maximum is not None else 1e3
    if sig.is_float:
        return rng.choice([lo, hi, 0.0, rng.uniform(lo, hi), rng.uniform(lo, hi)])
    scale, offset = sig.scale, sig.offset
    raw = rng.randint(math.ceil((lo - offset) / scale - 1e-9), math.floor((hi - offset) / scale + 1e-9))
    value = raw * scale + offset
    return value if rng.random() < 0.8 else value + rng.uniform(-0.49, 0.49) * scale   # off-grid: rounding


def _values(message, rng: random.Random) -> dict:
    mux = next((s for s in message.signals if s.is_multiplexer), None)
    values = {}
    choice = None
    if mux is not None:
        ids = sorted(message._codecs["multiplexers"][mux.name])     # cantools' branches, empty ones too
        choice = rng.choice(ids)
        values[mux.name] = choice
    for s in message.signals:
        if s.is_multiplexer or (s.multiplexer_ids and choice not in s.multiplexer_ids):
            continue
        values[s.name] = _random_value(s, rng)
    return values


def test_every_message_is_packed_here():
    assert all(packer_for(m) is not None for m in MESSAGES)


@pytest.mark.parametrize("seed", [1, 2])
def test_encode_gives_cantools_bytes(seed):
    rng = random.Random(seed)
    for message in MESSAGES:
        packer = packer_for(message)
        for _ in range(6):
            values = _values(message, rng)
            for s in message.signals:
                if s.is_float and s.name in values and rng.random() < 0.1:
                    values[s.name] = math.nan
            assert packer.encode(values) == bytes(message.encode(values, scaling=True, strict=False)), \
                (message.name, values)


@pytest.mark.parametrize("seed", [3, 4])
def test_decode_gives_cantools_values_types_and_order(seed):
    rng = random.Random(seed)
    for message in MESSAGES:
        packer = packer_for(message)
        for k in range(8):
            data = bytes(rng.getrandbits(8) for _ in range(message.length)) if k % 2 else \
                bytes(message.encode(_values(message, rng), scaling=True, strict=False))
            try:
                want = message.decode(data, decode_choices=False, scaling=True)
            except Exception:
                with pytest.raises(
                    ValueError, match="multiplexer"
                ):  # an undefined multiplexer value: the codec reports it
                    packer.decode(data)
                continue
            got = packer.decode(data)
            assert list(got) == list(want), message.name
            for name in want:
                a, b = got[name], want[name]
                assert type(a) is type(b), (message.name, name)
                assert a == b or (a != a and b != b), (message.name, name, a, b)


@pytest.mark.parametrize("seed", [5])
def test_compiled_fields_do_what_the_field_loop_does(seed):
    """The straight-line pack/unpack functions against MessagePacker._pack/_unpack, field list by field list."""
    rng = random.Random(seed)
    for message in MESSAGES:
        packer = packer_for(message)
        root, branches = packer._compiled_pack()
        unroot, unbranches = packer._compiled_unpack()
        for k in range(4):
            values = _values(message, rng)
            fields = packer.root if packer.mux_name is None else packer.root + packer.branches[values[packer.mux_name]]
            want = packer._pack(fields, values, 0)
            got = root(values, 0)
            if packer.mux_name is not None:
                got = branches[values[packer.mux_name]](values, got)
            assert got == want, message.name
            payload = rng.getrandbits(8 * message.length)
            for fields, compiled in [(packer.root, unroot), *((packer.branches[v], f) for v, f in unbranches.items())]:
                want_out, got_out = {}, {}
                packer._unpack(fields, payload, want_out)
                compiled(payload, got_out)
                assert list(got_out) == list(want_out), message.name
                for name, b in want_out.items():
                    a = got_out[name]
                    assert type(a) is type(b) and (a == b or (a != a and b != b)), (message.name, name, a, b)
