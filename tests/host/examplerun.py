"""Shared helper of the example tests: run an example through the CLI on the embedded simulator and
check its frames.blf with python-can + cantools against the reported count."""
from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path

import can
import cantools

from protocol.spec import DBC_PATH

ROOT = Path(__file__).resolve().parents[2]


def run_example(name: str, out: Path, *extra: str) -> dict:
    from host.cli.main import main

    code = main(["run", str(ROOT / "examples" / f"{name}.toml"), "--out", str(out), "--quiet", *extra])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0, summary["reason"]
    return summary


@lru_cache(maxsize=1)
def _plain_cantools_db():
    return cantools.database.load_file(str(DBC_PATH))


def blf_frame_count(out: Path) -> int:
    db = _plain_cantools_db()
    n = 0
    for msg in can.BLFReader(str(out / "frames.blf")):
        db.decode_message(msg.arbitration_id, msg.data)
        n += 1
    return n
