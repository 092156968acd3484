"""Bench files with CANopen devices: every bad input refused at load with file:line, the shipped benches load."""
from __future__ import annotations

from pathlib import Path

import pytest
from benchfiles import DRIVE_EDS, MODULE_EDS, drive, loadcell, regulator, vsbench_motor, write

from protocol.bench_file import load_bench
from protocol.tomlfile import FileError

ROOT = Path(__file__).resolve().parents[2]


def refused(tmp_path, *parts) -> FileError:
    path = write(tmp_path, *parts)
    with pytest.raises(FileError) as info:
        load_bench(path)
    return info.value


def line_of(path: Path, text: str, nth: int = 1) -> int:
    lines = [i + 1 for i, line in enumerate(path.read_text().splitlines()) if text in line]
    return lines[nth - 1]


def test_shipped_canopen_benches_load_with_their_drives_and_module():
    b = load_bench(ROOT / "benches" / "yang-sma-canopen.toml")
    drives = [d for d in b.devices if d.driver == "cia402"]
    cells = [d for d in b.devices if d.driver == "cia401"]
    assert [d.canopen.node_id for d in drives] == [1, 2, 3, 4, 5, 6] and {d.canopen.mode for d in drives} == {"csp"}
    assert {d.canopen.node_id for d in cells} == {7} and sorted(d.canopen.channels["input"] for d in cells) == \
        [1, 2, 3, 4, 5, 6]
    assert {d.driver for d in b.devices if d.device_class in ("sma", "tracker", "daq")} == {"vsbench"}
    # internal (class, node) keys stay unique; the heartbeat the host supervises is the drive's 0x1017
    assert len({(d.device_class, d.node) for d in b.devices}) == len(b.devices)
    assert all(d.heartbeat_period_s == 0.1 and d.watchdog_timeout_s == 0.25 for d in drives)
    p = load_bench(ROOT / "benches" / "pam-manipulator-canopen.toml")
    regs = p.of_class("regulator")
    assert [r.canopen.channels for r in regs] == [{"output": k, "monitor": k} for k in (1, 2, 3, 4)]


def test_unknown_driver_and_driver_not_for_the_class(tmp_path):
    e = refused(tmp_path, drive().replace('driver = "cia402"', 'driver = "epos"'))
    assert "epos" in str(e) and e.line == line_of(tmp_path / "bench.toml", 'driver = "epos"')
    e = refused(tmp_path, loadcell().replace('driver = "cia401"', 'driver = "cia402"'))
    assert "cia402" in str(e) and "loadcell" in str(e)


def test_missing_eds_and_eds_of_the_wrong_profile(tmp_path):
    e = refused(tmp_path, drive(eds=tmp_path / "nope.eds"))
    assert "not found" in str(e) and e.line == line_of(tmp_path / "bench.toml", "nope.eds")
    e = refused(tmp_path, drive(eds=MODULE_EDS))
    assert "CiA 401" in str(e) and "CiA 402" in str(e)
    (tmp_path / "bad.eds").write_text("this is not an EDS\n[")
    e = refused(tmp_path, drive(eds=tmp_path / "bad.eds"))
    assert "bad.eds" in str(e) and "EDS" in str(e)


def test_eds_lacking_an_object_the_driver_needs(tmp_path):
    text = DRIVE_EDS.read_text()
    start = text.index("[6065]")
    end = text.index("\n[", start + 1)
    (tmp_path / "no6065.eds").write_text(text[:start] + text[end + 1:])
    e = refused(tmp_path, drive(eds=tmp_path / "no6065.eds"))
    assert "0x6065:0 following error window" in str(e)
    assert e.line == line_of(tmp_path / "bench.toml", "no6065.eds")


def test_node_id_used_twice_and_module_channels(tmp_path):
    e = refused(tmp_path, drive("a", 3), drive("b", 3))
    assert "node_id 3 already used by a" in str(e) and e.line == line_of(tmp_path / "bench.toml", "node_id = 3", 2)
    e = refused(tmp_path, drive("a", 7), loadcell("lc", 7))
    assert "already used by a" in str(e)
    # one module serves several entries on distinct channels ...
    b = load_bench(write(tmp_path, loadcell("lc1", 7, 1), loadcell("lc2", 7, 2), regulator("r", 7, 1, 5)))
    assert [d.canopen.node_id for d in b.devices] == [7, 7, 7]
    # ... but not the same input twice
    e = refused(tmp_path, loadcell("lc1", 7, 2), loadcell("lc2", 7, 2))
    assert "input channel 2 of node 7 already used by lc1" in str(e)


def test_canopen_cob_id_colliding_with_a_vsbench_id(tmp_path):
    # node 16: EMCY 0x090 = function 1 (COMMAND), class 1 (motor), node 0 = MOTOR0_COMMAND
    e = refused(tmp_path, vsbench_motor("m0", 0), drive("d", 16))
    assert "0x090" in str(e) and "MOTOR0_COMMAND" in str(e) and e.line == line_of(tmp_path / "bench.toml",
                                                                                    "node_id = 16")
    load_bench(write(tmp_path, vsbench_motor("m0", 1), drive("d", 16)))     # motor node 1 instead: no clash


def test_table_values_checked(tmp_path):
    assert "mode" in str(refused(tmp_path, drive(mode="pv")))
    assert "node_id" in str(refused(tmp_path, drive(node_id=128)))
    assert "twice the host heartbeat" in str(refused(tmp_path, drive(extra="heartbeat_consumer_ms = 30\n")))
    e = refused(tmp_path, loadcell(channel=13))
    assert "channel input" in str(e) and "0x6401" in str(e)
    e = refused(tmp_path, drive(extra="channels = { input = 1 }\n"))
    assert "unknown key 'channels'" in str(e)
    e = refused(tmp_path, regulator().replace("output = 1, ", ""))
    assert "needs a 'output' channel" in str(e)
    e = refused(tmp_path, drive().replace('driver = "cia402"\n', ""))
    assert "needs driver" in str(e)
    e = refused(tmp_path, drive(), '\n[[devices]]\nname = "x"\nclass = "motor"\nrole = "x"\ndriver = "cia402"\n')
    assert "needs a [devices.canopen] table" in str(e)
    e = refused(tmp_path, drive().replace('role = "rod:rod11"', 'role = "rod:rod11"\nheartbeat_period_s = 0.1'))
    assert "heartbeat_producer_ms" in str(e)


def test_a_limit_the_drive_object_cannot_hold_is_refused_at_load(tmp_path):
    e = refused(tmp_path, drive().replace("counts_per_m = 2048000.0", "counts_per_m = 1e12"))
    assert "0x6065:0 Following error window cannot hold 5000000000" in str(e)
    assert e.line == line_of(tmp_path / "bench.toml", "node_id = 1")
