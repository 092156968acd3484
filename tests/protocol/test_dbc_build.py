"""The database built from the layout is the database cantools parses from ``bench.dbc``, and loading uses it."""
from __future__ import annotations

import cantools
import pytest

from protocol.dbc_build import build_database
from protocol.dbc_file import is_generated_dbc, load_dbc
from protocol.spec import DBC_PATH


@pytest.fixture(scope="module")
def parsed():
    """``bench.dbc`` as plain cantools parses it (no vsbench code in between)."""
    return cantools.database.load_file(str(DBC_PATH))


@pytest.fixture(scope="module")
def built():
    return build_database()


def _typed(x):
    return None if x is None else (type(x).__name__, x)


def _signal_fields(s) -> dict:
    return {
        "name": s.name, "start": s.start, "length": s.length, "byte_order": s.byte_order,
        "is_signed": s.is_signed, "is_float": s.is_float, "conversion": type(s.conversion).__name__,
        "scale": _typed(s.scale), "offset": _typed(s.offset),
        "minimum": _typed(s.minimum), "maximum": _typed(s.maximum), "unit": s.unit,
        "choices": None if s.choices is None else {k: str(v) for k, v in s.choices.items()},
        "comment": s.comment, "receivers": list(s.receivers), "is_multiplexer": s.is_multiplexer,
        "multiplexer_ids": s.multiplexer_ids, "multiplexer_signal": s.multiplexer_signal,
        "initial": s.raw_initial, "invalid": s.raw_invalid, "attributes": dict(s.dbc.attributes),
    }


def _message_fields(m) -> dict:
    return {
        "frame_id": m.frame_id, "name": m.name, "length": m.length, "extended": m.is_extended_frame,
        "is_fd": m.is_fd, "senders": list(m.senders), "cycle_time": m.cycle_time, "send_type": m.send_type,
        "comment": m.comment, "unused_bit_pattern": m.unused_bit_pattern, "signal_tree": m.signal_tree,
        "attributes": {k: a.value for k, a in m.dbc.attributes.items()},
        "signal_names": [s.name for s in m.signals],
    }


def test_the_built_database_equals_the_parsed_bench_dbc_message_for_message_signal_for_signal(parsed, built):
    assert [m.frame_id for m in built.messages] == [m.frame_id for m in parsed.messages]
    for b, p in zip(built.messages, parsed.messages, strict=True):
        assert _message_fields(b) == _message_fields(p), p.name
        for bs, ps in zip(b.signals, p.signals, strict=True):
            assert _signal_fields(bs) == _signal_fields(ps), f"{p.name}.{ps.name}"
    assert [n.name for n in built.nodes] == [n.name for n in parsed.nodes]
    assert built.version == parsed.version and built.buses == parsed.buses == []
    definitions = {k: (d.kind, d.type_name, d.minimum, d.maximum, d.default_value)
                   for k, d in parsed.dbc.attribute_definitions.items()}
    assert {k: (d.kind, d.type_name, d.minimum, d.maximum, d.default_value)
            for k, d in built.dbc.attribute_definitions.items()} == definitions
    # cantools' own deep comparison (every public attribute, recursively, DBC specifics included), exactly
    assert built._differences(parsed, tolerance=0.0) == []


def test_the_built_database_encodes_and_decodes_like_the_parsed_one(parsed, built):
    for name in ("MOTOR2_COMMAND", "LOADCELL5_STATUS", "SMA0_STATUS", "DAQ1_HEARTBEAT", "HOST_NMT"):
        b, p = built.get_message_by_name(name), parsed.get_message_by_name(name)
        values = {s.name: (s.minimum + s.maximum) / 2 if s.choices is None else min(s.choices) for s in p.signals
                  if not s.multiplexer_ids or 1 in s.multiplexer_ids}
        payload = p.encode(values, strict=False)
        assert b.encode(values, strict=False) == payload, name
        assert b.decode(payload, decode_choices=False) == p.decode(payload, decode_choices=False), name


def test_loading_builds_the_generated_file_and_parses_any_other(tmp_path, monkeypatch):
    store = tmp_path / "store"
    monkeypatch.setenv("VSBENCH_CACHE_DIR", str(store))
    assert is_generated_dbc(DBC_PATH)
    db = load_dbc(DBC_PATH)
    assert len(db.messages) == 706 and not (store.exists() and any(store.iterdir()))    # no cache involved
    edited = tmp_path / "bench.dbc"
    edited.write_text(DBC_PATH.read_text().replace(" (1e-07,0) ", " (2e-07,0) ", 1))   # a hand edit
    assert not is_generated_dbc(edited) and not is_generated_dbc(tmp_path / "missing.dbc")
    first = next(s for m in load_dbc(edited).messages for s in m.signals if s.scale != 1)
    assert first.scale == 2e-07 and any(store.iterdir())                                 # parsed, through the store
