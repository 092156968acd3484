"""Budget with CANopen traffic and the slcan line (hand calculations), the SDO dry run, and log decode
naming CANopen frames."""
from __future__ import annotations

import struct

import can
import pytest
from benchfiles import drive, write

from protocol.bench_file import load_bench, parse_bench
from protocol.tomlfile import TomlFile
from protocol.trafficlog import FrameLog

SERIAL = """[bench]
name = "line"
robot = "pam"
[bus]
interface = "slcan"
channel = "/dev/null"
[host]
heartbeat_period_s = 0.02
control_rate_hz = 50
[[devices]]
name = "r0"
class = "regulator"
node = 0
status_period_s = 0.02
"""


def test_slcan_line_bytes_against_a_hand_calculation():
    # line bytes per frame = 6 + 2 n.  STATUS 6 B at 50 Hz: 18 x 50 = 900; HEARTBEAT 4 B at 10 Hz: 14 x 10 = 140;
    # COMMAND 4 B at 50 Hz: 14 x 50 = 700; HOST_HEARTBEAT 2 B at 50 Hz: 10 x 50 = 500.  2240 B/s x 10 bit
    # = 22 400 bit/s = 19.44 % of 115 200 baud.
    budget = parse_bench(TomlFile.parse(SERIAL, "line.toml")).budget()
    assert budget.line_bytes_per_s == pytest.approx(2240)
    assert budget.line_load(115_200) == pytest.approx(22_400 / 115_200)


def test_canopen_streams_against_a_hand_calculation(tmp_path):
    # one csp drive at 100 Hz: SYNC 0 B (55 bit) + RPDO1, TPDO1, TPDO2 of 6 B (115 bit each) every cycle,
    # its heartbeat 1 B (65 bit) at 10 Hz, the host's CiA 301 heartbeat 1 B at 50 Hz, HOST_HEARTBEAT 2 B (75 bit)
    # at 50 Hz: 5 500 + 34 500 + 650 + 3 250 + 3 750 = 47 650 bit/s
    budget = load_bench(write(tmp_path, drive())).budget()
    assert budget.bits_per_s == pytest.approx(47_650)
    assert {s.name for s in budget.streams} == {"HOST_HEARTBEAT", "HOST_CIA301_HEARTBEAT", "SYNC", "node1.HEARTBEAT",
                                                 "rod11.RPDO1", "rod11.TPDO1", "rod11.TPDO2"}


def test_budget_cli_line_baud_and_sdo_dry_run(tmp_path, capsys):
    from host.cli.main import main

    assert main(["budget", "--bench", "benches/pam-manipulator.toml"]) == 1      # a 115 200 line is too slow
    out, err = capsys.readouterr()
    assert "slcan line 105.4 % of 115200 baud" in out and "serial line refused" in err
    assert main(["budget", "--bench", "benches/pam-manipulator.toml", "--baud", "921600"]) == 0
    assert main(["budget", "--bench", "benches/pam-manipulator.toml", "--baud", "0"]) == 2
    capsys.readouterr()
    assert main(["budget", "--bench", str(write(tmp_path, drive())), "--sdo"]) == 0
    out = capsys.readouterr().out
    assert "arming: 34 SDO writes to 1 CANopen nodes" in out
    assert "0x6060:0  = 8" in out and "0x1800:2  = 1" in out and "on 0x601" in out


def test_log_decode_names_canopen_frames(tmp_path, capsys):
    from host.cli.main import main

    bench = write(tmp_path, drive())
    frames = [(0x000, bytes([1, 0])), (0x080, b""), (0x701, b"\x05"), (0x77F, b"\x05"),
              (0x601, struct.pack("<BHBi", 0x2F, 0x6060, 0, 8)), (0x581, struct.pack("<BHBI", 0x80, 0x6060, 0,
                                                                                     0x06090030)),
              (0x181, struct.pack("<Hi", 0x0237, 20480)), (0x081, struct.pack("<HB5s", 0x8611, 1, bytes(5)))]
    with FrameLog(tmp_path / "frames.blf") as log:
        for i, (cid, data) in enumerate(frames):
            log.write(can.Message(timestamp=1.0 + i * 0.01, arbitration_id=cid, data=data, is_extended_id=False))
    assert main(["log", "decode", str(tmp_path / "frames.blf"), "--bench", str(bench)]) == 0
    out, err = capsys.readouterr()
    lines = out.splitlines()
    assert "NMT command=START node_id=all" in lines[0] and "SYNC" in lines[1]
    assert "CANOPEN1_HEARTBEAT state=OPERATIONAL" in lines[2] and "HOST_CIA301_HEARTBEAT" in lines[3]
    assert "CANOPEN1_SDO_RX object=0x6060:0 name='Modes of operation' command=download value=8" in lines[4]
    assert "command=abort" in lines[5] and "Value range of parameter exceeded" in lines[5]
    assert "CANOPEN1_TPDO1 Statusword=567 Position_actual_value=20480" in lines[6]
    assert "CANOPEN1_EMCY code=0x8611" in lines[7]
    assert "8 frames, 0 not decodable" in err
