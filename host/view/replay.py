"""A run directory at any time of the run (``vsbench view --run DIR``).

    replay = RunReplay.open("runs/yang-sma")        # ReplayError naming the file when it is not a run dir
    replay.state(12.5)                               # the snapshot at t = 12.5 s (clamped to the run)

The state at ``t`` is the last ``signals.csv`` row with ``t_s <= t`` (values exactly as recorded; the
device states from its ``<device>.state`` columns), the events up to ``t`` from ``events.jsonl`` (faults,
heartbeat losses, the step then running, the stiffness results measured so far), the tracker's markers from
its columns, and the backbone from the model solved at the recorded actuator values and the tip load then
applied (``load`` events).  The bench is ``--bench``, else the run's sequence file, else ``benches/<bench>.toml``
of this installation.
"""
from __future__ import annotations

import bisect
import csv
import json
import re
from pathlib import Path

from host.view import layout
from host.view.shape import ModelShape
from host.view.snapshot import EVENT_HISTORY, RESULT_EVENTS, device_alarm, plain

SERIES_POINTS = 1500          # points per plotted column sent to the page (the whole run, decimated)
_UNIT = re.compile(r"^(.*)\[[^\]]*\]$")


class ReplayError(ValueError):
    """A directory that cannot be replayed; the text names the file and what is wrong."""


def _number(text: str):
    if text == "":
        return None
    try:
        return float(text)
    except ValueError:
        return text


class RunReplay:
    box = None          # nothing is streamed: the page asks for the state at its timeline's time

    def __init__(self, path: Path, bench, summary: dict, events: list[dict], times: list[float],
                 columns: list[str], rows: list[list]) -> None:
        self.path, self.bench, self.summary, self.events = path, bench, summary, events
        self.times, self.columns, self.rows = times, columns, rows
        self.index = {c: i for i, c in enumerate(columns)}
        self.event_times = [float(e.get("t", 0.0)) for e in events]
        self.model = ModelShape(bench)
        self.stop = None          # a replay commands nothing

    # -- loading -------------------------------------------------------------------------------
    @classmethod
    def open(cls, path, bench_path: str | None = None) -> RunReplay:
        path = Path(path)
        if not path.is_dir():
            raise ReplayError(f"{path}: not a directory")
        sig_path = path / "signals.csv"
        if not sig_path.exists():
            raise ReplayError(f"{sig_path}: missing (not a run directory)")
        summary: dict = {}
        sp = path / "summary.json"
        if sp.exists():
            try:
                summary = json.loads(sp.read_text(encoding="utf-8"))
            except json.JSONDecodeError as exc:
                raise ReplayError(f"{sp}:{exc.lineno}: not valid JSON: {exc.msg}") from None
        events = []
        ep = path / "events.jsonl"
        if ep.exists():
            for k, line in enumerate(ep.read_text(encoding="utf-8").splitlines(), 1):
                if not line.strip():
                    continue
                try:
                    events.append(json.loads(line))
                except json.JSONDecodeError as exc:
                    raise ReplayError(f"{ep}:{k}: not valid JSON: {exc.msg}") from None
        times, columns, rows = _read_signals(sig_path)
        bench = _find_bench(path, summary, events, bench_path)
        return cls(path, bench, summary, events, times, columns, rows)

    # -- source interface ----------------------------------------------------------------------
    def meta(self) -> dict:
        groups = layout.plot_groups(self.bench)
        n = len(self.times)
        stride = max(1, -(-n // SERIES_POINTS))
        picks = list(range(0, n, stride))
        if n and picks[-1] != n - 1:
            picks.append(n - 1)
        wanted = [c for g in groups for c in g["columns"] if c in self.index]
        series = {"t": [self.times[i] for i in picks],
                  "columns": {c: [_num_or_none(self.rows[i][self.index[c]]) for i in picks] for c in wanted}}
        return layout.meta(self.bench, "replay", sequence=self.summary.get("sequence"), run_dir=str(self.path),
                           replay={"t0": self.times[0] if n else 0.0, "t1": self.times[-1] if n else 0.0,
                                   "rows": n, "completed": self.summary.get("completed"),
                                   "reason": self.summary.get("reason")},
                           series=plain(series))

    def row_at(self, t: float) -> int:
        """Index of the last signals.csv row with t_s <= t (the first row before it)."""
        return max(0, bisect.bisect_right(self.times, t) - 1)

    def signals_at(self, t: float) -> dict:
        if not self.rows:
            return {}
        row = self.rows[self.row_at(t)]
        return {c: row[i] for c, i in self.index.items() if row[i] is not None}

    def state(self, t: float | None = None) -> dict:
        if not self.times:
            t = 0.0
        elif t is None:
            t = self.times[-1]
        else:
            t = min(max(t, self.times[0]), self.times[-1])
        i = self.row_at(t)
        row_t = self.times[i] if self.times else 0.0
        signals = self.signals_at(t)
        k = bisect.bisect_right(self.event_times, t)
        past = self.events[:k]
        faults, lost, load, stack, done = {}, {}, [0.0, 0.0, 0.0], [], 0
        for e in past:
            kind, dev = e.get("type"), e.get("device")
            if kind == "state_change" and dev:
                faults[dev] = e.get("fault")
            elif kind == "heartbeat_lost" and dev:
                lost[dev] = True
            elif kind == "heartbeat_back" and dev:
                lost[dev] = False
            elif kind == "load" and isinstance(e.get("force_n"), list):
                load = [float(v) for v in e["force_n"]]
            elif kind == "step_start":
                stack.append(e)
            elif kind == "step_end":
                if stack:
                    stack.pop()
                if e.get("step_type") not in ("sweep", "repeat"):
                    done += 1
        devices = []
        for d in self.bench.devices:
            state = signals.get(f"{d.name}.state")
            state = state if isinstance(state, str) else None
            devices.append({"name": d.name, "class": d.device_class, "node": d.node, "role": d.role,
                            "state": state, "fault": faults.get(d.name), "status_age_s": None,
                            "heartbeat_age_s": None, "lost": lost.get(d.name, False),
                            "alarm": device_alarm(state, faults.get(d.name), lost.get(d.name, False))})
        step = None
        if stack:
            s = stack[-1]
            step = {"label": s.get("step"), "name": s.get("name"), "bindings": s.get("bindings") or {}, "done": done,
                    "total": len(self.summary.get("steps", [])) if self.summary.get("completed") else None,
                    "t_in_step_s": round(t - float(s.get("t", 0.0)), 3)}
        marks = {}
        trackers = self.bench.of_class("tracker")
        if trackers:
            name = trackers[0].name
            for m in range(16):
                xyz = [signals.get(f"{name}.m{m}.{a}") for a in "xyz"]
                if all(isinstance(v, float) for v in xyz):
                    marks[str(m)] = xyz
        shape = self.model.shape(signals, load)
        end = next((e for e in reversed(past) if e.get("type") in ("safe_stop", "run_end")), None)
        return plain({"source": "replay", "seq": i, "t": row_t, "row": i, "requested_t": t,
                      "bench": self.bench.name, "robot": self.bench.robot,
                      "sequence": self.summary.get("sequence"), "devices": devices,
                      "signals": {c: v for c, v in signals.items()},
                      "shape_m": shape, "shape_source": "model" if shape is not None else None,
                      "markers_m": marks, "load_n": load, "step": step, "events": past[-EVENT_HISTORY:],
                      "results": [e for e in past if e.get("type") in RESULT_EVENTS],
                      "finished": i == len(self.times) - 1, "reason": None if end is None else end.get("reason")})


def _num_or_none(v):
    return v if isinstance(v, float) else None


def _read_signals(path: Path) -> tuple[list[float], list[str], list[list]]:
    with open(path, encoding="utf-8", newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if not header or header[0] != "t_s":
            raise ReplayError(f"{path}:1: header must start with t_s")
        columns = [(_UNIT.match(h).group(1) if _UNIT.match(h) else h) for h in header[1:]]
        times, rows = [], []
        for k, rec in enumerate(reader, 2):
            if not rec:
                continue
            if len(rec) != len(header):
                if k > 2 and len(rec) < len(header):      # the last row of a killed run, cut short
                    break
                raise ReplayError(f"{path}:{k}: {len(rec)} fields, the header has {len(header)}")
            try:
                t = float(rec[0])
            except ValueError:
                raise ReplayError(f"{path}:{k}: t_s {rec[0]!r} is not a number") from None
            times.append(t)
            rows.append([_number(v) for v in rec[1:]])
    return times, columns, rows


def _find_bench(path: Path, summary: dict, events: list[dict], bench_path: str | None):
    from protocol.bench_file import load_bench
    from protocol.tomlfile import FileError

    if bench_path:
        try:
            return load_bench(bench_path)
        except FileError as exc:
            raise ReplayError(str(exc)) from None
    seq_file = summary.get("sequence_file")
    if seq_file and Path(seq_file).exists():
        from host.sequence import load_sequence

        try:
            return load_sequence(seq_file)[1]
        except FileError:
            pass
    name = summary.get("bench") or next((e.get("bench") for e in events if e.get("type") == "run_start"), None)
    if name:
        candidate = Path(__file__).resolve().parents[2] / "benches" / f"{name}.toml"
        if candidate.exists():
            return load_bench(candidate)
    raise ReplayError(f"{path}: cannot find the bench of this run (bench {name!r}); pass --bench FILE")
