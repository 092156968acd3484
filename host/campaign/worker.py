"""What a Dask worker runs for one campaign point: stage a run directory under DIR/incomplete/, run it
embedded, write its row, and move it to DIR/runs/<key>/ in one rename.  A run directory under runs/ is
therefore always complete; a worker killed mid-run leaves its partial directory in incomplete/ (never
deleted: its frames are data), and the key is simply run again."""
from __future__ import annotations

import json
import os
import shutil
import time
import traceback
import uuid
from pathlib import Path

from host.campaign.results import ROW_FILE, run_metrics, select_metrics

BENCH_FILE = "campaign_bench.toml"
SEQUENCE_FILE = "campaign_sequence.toml"
POINT_FILE = "campaign_point.json"


def completed_row(out: Path, key: str) -> dict | None:
    p = Path(out) / "runs" / key / ROW_FILE
    if not p.is_file():
        return None
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None


def _load_inputs(stage: Path, payload: dict):
    from host.campaign import presets
    from host.sequence import load_sequence
    from protocol.bench_file import parse_bench
    from protocol.tomlfile import TomlFile

    doc = TomlFile.load(stage / BENCH_FILE)
    if payload.get("preset"):
        p = payload["preset"]
        derived = presets.register_override(p["module"], p["name"], p["overrides"])
        data = {**doc.data, "plant": {**doc.data.get("plant", {}), "model_preset": derived}}
        doc = TomlFile(doc.path, doc.text, data)
    bench = parse_bench(doc)
    sequence, _ = load_sequence(stage / SEQUENCE_FILE, bench=bench)
    return sequence, bench


def run_point(payload: dict, out_dir: str, metrics: list | None = None, plots: bool = True) -> dict:
    """Run one point (``RunPoint.payload()``) into ``out_dir``/runs/<key>/ and return its row."""
    from host.campaign.embedded import run_embedded

    out = Path(out_dir)
    key = payload["key"]
    done = completed_row(out, key)
    if done is not None:            # a previous attempt (a retried task, a rerun) finished it
        return done
    stage = out / "incomplete" / f"{key}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    stage.mkdir(parents=True)
    (stage / BENCH_FILE).write_text(payload["bench_toml"], encoding="utf-8")
    (stage / SEQUENCE_FILE).write_text(payload["sequence_toml"], encoding="utf-8")
    (stage / POINT_FILE).write_text(json.dumps({k: v for k, v in payload.items()
                                                if k not in ("bench_toml", "sequence_toml")}, indent=2) + "\n",
                                    encoding="utf-8")
    row = {"index": payload["index"], "key": key, "seed": payload["seed"], "sample": payload["sample"],
           **payload["axes"]}
    t0 = time.monotonic()
    try:
        sequence, bench = _load_inputs(stage, payload)
        ran = run_embedded(sequence, bench, stage, seed=int(payload["seed"]), plots=plots)
        summary = json.loads((stage / "summary.json").read_text(encoding="utf-8"))
        r = ran.result
        status = "completed" if r.ok else "aborted"
        if r.ok and ran.plant_model_failures:
            status = "plant_fallback"
        row.update(status=status, reason=str(r.reason) if not r.ok else
                   (ran.plant_last_error if ran.plant_model_failures else ""),
                   plant_model_failures=ran.plant_model_failures)
        row.update(select_metrics(run_metrics(summary), tuple(metrics) if metrics else None))
    except Exception as exc:  # noqa: BLE001 - a bad point or a bug: a row that says so, never a lost run
        row.update(status="error", reason=f"{type(exc).__name__}: {exc}", plant_model_failures=0)
        (stage / "campaign_error.txt").write_text(traceback.format_exc(), encoding="utf-8")
    row["wall_s"] = round(time.monotonic() - t0, 3)
    (stage / ROW_FILE).write_text(json.dumps(row, indent=2, default=str) + "\n", encoding="utf-8")
    final = out / "runs" / key
    final.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.rename(stage, final)
    except OSError:                 # another attempt of the same key got there first: keep that one
        existing = completed_row(out, key)
        if existing is None:
            raise
        shutil.rmtree(stage, ignore_errors=True)
        return existing
    return row
