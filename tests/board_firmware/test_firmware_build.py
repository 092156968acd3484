"""The firmware builds: generated wire code and tables current, host build with no warnings, the cross builds
of paper 002's board within the Uno's 32 kB flash / 2 kB RAM, and the CLI's refusals of bad input."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from firmware.tools import build, generate  # noqa: E402 (needs ROOT on sys.path, inserted just above)


def _vsbench(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "host.cli.main", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, check=False)


def test_generated_files_are_current():
    stale = generate.stale_files()
    assert not stale, f"stale: {', '.join(map(str, stale))}: run python firmware/tools/generate.py"


def test_stale_check_names_a_changed_or_missing_file(tmp_path):
    for p in generate.OUT_DIR.iterdir():
        shutil.copy(p, tmp_path / p.name)
    assert generate.stale_files(tmp_path) == []
    tables = tmp_path / "fw_tables.c"
    tables.write_text(
        tables.read_text().replace("0x3DCCCCCDul", "0x3DCCCCCEul", 1)
    )  # watchdog default 0.1 s, 1 ulp off
    (tmp_path / "bench_wire.h").unlink()
    assert sorted(p.name for p in generate.stale_files(tmp_path)) == ["bench_wire.h", "fw_tables.c"]


def test_generated_ranges_are_the_simulators_comparisons():
    """min/max become the float32 bounds at which a float32 value passes exactly when the simulator's
    double-precision ``min <= value <= max`` passes."""
    import numpy as np

    for bound in (0.01, 0.001, 0.05, 1.1696e-6, 10.0, 600.0, -0.05):
        lo = np.frombuffer(np.uint32(generate.f32_at_least(bound)).tobytes(), np.float32)[0]
        hi = np.frombuffer(np.uint32(generate.f32_at_most(bound)).tobytes(), np.float32)[0]
        assert float(lo) >= bound and float(np.nextafter(lo, np.float32(-np.inf))) < bound
        assert float(hi) <= bound and float(np.nextafter(hi, np.float32(np.inf))) > bound


def test_vsbench_firmware_build_succeeds_with_no_warnings(tmp_path):
    if build.system_compiler() is None:
        pytest.skip("no system C compiler")
    r = _vsbench("firmware", "build", "--force", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "(no warnings)" in r.stdout
    assert (
        "board tables: isbister-endoscope, yang-sma-drivers, sun-erem-locks (system compiler, no warnings)" in r.stdout
    )
    binary = tmp_path / "host" / build.HOST_BINARY
    assert binary.exists()
    built = binary.stat().st_mtime_ns
    again = _vsbench("firmware", "build", "--out", str(tmp_path))         # nothing changed: no rebuild
    assert again.returncode == 0 and binary.stat().st_mtime_ns == built


@pytest.mark.parametrize("target", list(build.TARGETS))
def test_cross_build_of_paper_002_board_fits(target, tmp_path):
    ok, why = build.cross_available(target)
    if not ok:
        pytest.skip(why)
    board = next(b for b in build.lab_boards() if b.name == "isbister-endoscope")
    assert [d.entry.name for d in board.devices] == ["tendon1", "tendon2", "tendon3", "tendon4",
                                                      "lc1", "lc2", "lc3", "lc4"]
    r = build.cross_build(target, board, tmp_path)
    t = build.TARGETS[target]
    assert 4000 < r.flash <= t.flash_bytes and 0 < r.ram <= t.ram_bytes, r


def test_firmware_run_refuses_bad_input(tmp_path):
    r = _vsbench("firmware", "run", "--bench", str(tmp_path / "none.toml"))
    assert r.returncode == 2 and "none.toml" in r.stderr and "Traceback" not in r.stderr
    r = _vsbench("firmware", "run", "--bench", str(ROOT / "benches" / "isbister-endoscope.toml"), "--devices",
                 "tendon1,nosuch")
    assert r.returncode == 2 and "nosuch" in r.stderr and "Traceback" not in r.stderr
    r = _vsbench("firmware", "run", "--bench", str(ROOT / "benches" / "yang-sma.toml"), "--devices", "rod11")
    assert r.returncode == 2 and "yang-sma.toml:" in r.stderr and "stepper" in r.stderr, r.stderr
    r = _vsbench("firmware", "run", "--bench", str(ROOT / "benches" / "yang-sma.toml"), "--devices", "daq")
    assert r.returncode == 2 and "class daq has no firmware" in r.stderr, r.stderr
