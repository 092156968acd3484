"""bench.dbc: parsed by cantools' own CLI, in sync with its generator, and consistent with the device spec."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import cantools

from protocol import dbc_layout
from protocol.generate_dbc import render
from protocol.spec import DBC_PATH, load_spec

ROOT = Path(__file__).resolve().parents[2]


def test_cantools_cli_dump_lists_every_class_and_the_host():
    out = subprocess.run([sys.executable, "-m", "cantools", "dump", str(DBC_PATH)], capture_output=True,
                         text=True, check=True, timeout=120).stdout
    names = set(re.findall(r"Name:\s+(\S+)", out))
    assert {"HOST_NMT", "HOST_HEARTBEAT"} <= names
    for cls in ("MOTOR", "DAQ", "LOADCELL", "REGULATOR", "SMA", "LOCK", "TRACKER"):
        for kind in ("EMCY", "COMMAND", "STATUS", "CONFIG_REQ", "CONFIG_RESP", "HEARTBEAT"):
            for node in (0, 15):
                assert f"{cls}{node}_{kind}" in names, f"{cls}{node}_{kind} missing from cantools dump"


def test_committed_dbc_matches_generator():
    assert DBC_PATH.read_text() == render(), "bench.dbc is stale: run python -m protocol.generate_dbc"


def test_identifiers_follow_function_class_node_layout():
    spec = load_spec()
    db = cantools.database.load_file(str(DBC_PATH))
    ids = [m.frame_id for m in db.messages]
    assert len(ids) == len(set(ids))
    assert all(0 <= i < 0x800 for i in ids), "every identifier fits 11 bits"
    for cls in spec.classes.values():
        for node in range(16):
            m = db.get_message_by_frame_id(spec.frame_id(cls.name, "STATUS", node))
            assert m.name == f"{cls.name.upper()}{node}_STATUS"
            assert m.cycle_time == round(cls.status_period_s * 1000)
    # emergencies win arbitration over everything but network management; heartbeats lose to all
    assert max(spec.frame_id(c, "EMCY", 15) for c in spec.classes) < min(
        spec.frame_id(c, "COMMAND", 0) for c in spec.classes)
    # HOST_NMT off CiA 301 NMT (0x000), still above every device EMCY
    assert db.get_message_by_name("HOST_NMT").frame_id == 0x001


def test_every_signal_has_unit_range_and_fits_its_dlc():
    db = cantools.database.load_file(str(DBC_PATH))
    for m in db.messages:
        for s in m.signals:
            assert s.minimum is not None and s.maximum is not None, f"{m.name}.{s.name} lacks a range"
            assert s.start + s.length <= 8 * m.length, f"{m.name}.{s.name} overflows DLC {m.length}"
            # the range must be representable by the raw integer
            if not s.is_float:
                raw_lo = -(2 ** (s.length - 1)) if s.is_signed else 0
                raw_hi = 2 ** (s.length - 1) - 1 if s.is_signed else 2 ** s.length - 1
                assert raw_lo * s.scale - 1e-9 <= s.minimum and s.maximum <= raw_hi * s.scale + 1e-9, \
                    f"{m.name}.{s.name} range exceeds its {s.length}-bit raw value"
    physical = [s for sigs in (v for c in dbc_layout.CLASSES.values() for v in c.values()) for s in sigs[1]
                if s.factor != 1]
    assert all(s.unit for s in physical), "every scaled signal names its SI unit"


def test_spec_fault_codes_unique_and_meaningful():
    spec = load_spec()
    codes = [f.code for f in spec.faults.values()]
    assert len(codes) == len(set(codes))
    assert spec.faults["WATCHDOG"].latching and not spec.faults["OUT_OF_RANGE"].latching
    assert all(f.meaning for f in spec.faults.values())
    for cls in spec.classes.values():
        ids = [p.id for p in cls.params.values()]
        assert len(ids) == len(set(ids)), f"{cls.name}: duplicate parameter ids"
