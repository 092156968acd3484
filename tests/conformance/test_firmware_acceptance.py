"""End to end on the C firmware: the real host (``vsbench run``) against ``vsbench firmware run`` over the
board's pseudo-terminal, with an independent witness on the line (line_tap.LineTap) that keeps listening
after the host is SIGKILLed.

Both run in CI: the SMA board going to 0 A when the host is SIGKILLed, and the paper-002 tension step on the
firmware board (the acceptance run, about 10 s on an idle machine).
"""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from line_tap import LineTap

pytestmark = pytest.mark.realtime

ROOT = Path(__file__).resolve().parents[2]
WATCHDOG_S = 0.3      # on this loaded 2-core machine a host can stall for more than the default 100 ms

SMA_BENCH = f"""
[bench]
name = "sma-board"
description = "two SMA current drivers on one serial board"
robot = "none"
[bus]
interface = "slcan"
channel = "/dev/null"
[[devices]]
name = "sma1"
class = "sma"
node = 0
role = "sma:1"
watchdog_timeout_s = {WATCHDOG_S}
[[devices]]
name = "sma2"
class = "sma"
node = 1
role = "sma:2"
watchdog_timeout_s = {WATCHDOG_S}
"""

SMA_SEQUENCE = """
[sequence]
name = "sma-hold"
bench = "sma-board.toml"
[[steps]]
type = "stiffen"
method = "sma"
current_a = 1.0
settle_s = 60.0
"""


def _firmware(bench: Path):
    proc = subprocess.Popen([sys.executable, "-m", "host.cli.main", "firmware", "run", "--bench", str(bench)],
                            cwd=ROOT, stdout=subprocess.PIPE, text=True)
    line = proc.stdout.readline().split()
    assert line[:1] == ["ready"] and line[2] == "on", f"vsbench firmware run did not start: {line}"
    return proc, line[3]


def _stop(proc) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def test_sma_board_goes_to_zero_amps_within_twice_the_watchdog_when_the_host_is_killed(tmp_path):
    bench = tmp_path / "sma-board.toml"
    bench.write_text(SMA_BENCH)
    seq = tmp_path / "seq.toml"
    seq.write_text(SMA_SEQUENCE)
    host = board = None
    try:
        with LineTap() as tap:
            # the host starts first and waits for the board (their start-ups overlap)
            host = subprocess.Popen([sys.executable, "-m", "host.cli.main", "run", str(seq), "--interface", "slcan",
                                     "--channel", tap.host_path, "--out", str(tmp_path / "run"), "--quiet",
                                     "--no-plots", "--wait-devices", "30"], cwd=ROOT, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.PIPE, text=True)
            board, board_tty = _firmware(bench)
            tap.attach(board_tty)
            for name in ("SMA0_STATUS", "SMA1_STATUS"):
                r = tap.wait_for("board", lambda r, n=name: r.name == n and r.signals["current"] > 0.9, 40.0)
                assert r is not None, (
                    f"{name}: the host never drove 1 A "
                    f"({host.poll()}: {host.stderr.read() if host.poll() is not None else ''})"
                )
            host.send_signal(signal.SIGKILL)
            host.wait(10)
            time.sleep(2 * WATCHDOG_S + 0.3)
            last_host = tap.last("host").t                  # the host's last frame on the line
            for dev in ("SMA0", "SMA1"):
                zero = tap.wait_for("board", lambda r, d=dev: r.name == f"{d}_STATUS" and r.signals["current"] == 0.0,
                                    0.1, since=last_host)
                assert zero is not None, f"{dev}: still driving current after the host died"
                assert zero.t - last_host <= 2 * WATCHDOG_S, f"{dev}: 0 A {zero.t - last_host:.3f} s after the host"
                print(f"{dev}: 0 A {zero.t - last_host:.3f} s after the host's last frame (watchdog {WATCHDOG_S} s)")
                emcy = tap.wait_for("board", lambda r, d=dev: r.name == f"{d}_EMCY" and r.signals["fault_code"] == 1,
                                    0.1, since=last_host)
                assert emcy is not None and emcy.signals["state"] == 3          # WATCHDOG, in FAULT
                driving = [r for r in tap.records("board", f"{dev}_STATUS", since=zero.t) if r.signals["current"] > 0]
                assert not driving                                               # and it stays off
    finally:
        if host is not None and host.poll() is None:
            host.kill()
            host.wait(5)
        if board is not None:
            _stop(board)


def test_tension_step_on_the_firmware_board(tmp_path):
    bench = ROOT / "benches" / "isbister-endoscope.toml"
    board, tty_path = _firmware(bench)
    try:
        r = subprocess.run([sys.executable, "-m", "host.cli.main", "run", str(ROOT / "examples" / "tension-step.toml"),
                            "--bench", str(bench), "--interface", "slcan", "--channel", tty_path, "--out",
                            str(tmp_path / "run"), "--quiet", "--no-plots"], cwd=ROOT, capture_output=True, text=True,
                           timeout=120, check=False)
    finally:
        _stop(board)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    m = s["metrics"]
    assert s["mode"] == f"bus:slcan:{tty_path}" and s["malformed_frames"] == 0
    assert m["gain_switches"] >= 1 and m["gain_switch_log"][0]["error_n"] == pytest.approx(0.2, abs=0.02)
    assert 0.2 < m["rise_time_s"] < 10.0 and abs(m["steady_state_error_n"]) < 0.01
