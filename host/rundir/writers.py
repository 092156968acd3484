"""Run-directory writers: frames.blf, signals.csv, events.jsonl, summary.json.

Every writer flushes as it goes (events line by line, signals every ``flush_every`` rows) and
``RunDir.close()`` flushes and closes everything, so a run stopped by SIGINT/SIGTERM/an exception keeps
every byte up to the stop.

signals.csv: first column ``t_s`` (clock seconds since the run started), then one column per decoded
signal, a single header row of ``<device>.<signal>[<unit>]`` names (e.g. ``rod11.position[m]``,
``sma1.temperature[degC]``, ``tracker.m0.x[m]``, ``rod11.state``), sample-and-hold at the control rate; empty before a
first value.
"""
from __future__ import annotations

import csv
import json
import math
from datetime import datetime
from itertools import repeat
from pathlib import Path

from protocol.trafficlog import FrameLog

RECORD_FILES = ("summary.json", "events.jsonl", "signals.csv", "frames.blf")
"""The files that make a directory a recorded run: any one of them present means data would be lost."""


class RunDirExistsError(FileExistsError):
    """``path`` already holds a recorded run (``files`` of it) and overwriting was not asked for."""

    def __init__(self, path: Path, files: list[str]) -> None:
        self.path = Path(path)
        self.files = files
        super().__init__(f"{self.path} already holds a recorded run ({', '.join(files)}); "
                         f"choose another --out, or give --force to replace it")


def recorded_files(path: str | Path) -> list[str]:
    """The run files (``RECORD_FILES``) already present in ``path``; empty if it is absent or holds none."""
    p = Path(path)
    if not p.is_dir():
        return []
    return [name for name in RECORD_FILES if (p / name).exists()]


def check_not_recorded(path: str | Path, *, force: bool = False) -> None:
    """Raise ``RunDirExistsError`` if ``path`` holds a recorded run, unless ``force``.  ``path`` existing as
    something other than a directory is refused even with ``force`` (it is not a run directory)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise RunDirExistsError(p, ["it is a file, not a directory"])
    files = recorded_files(p)
    if files and not force:
        raise RunDirExistsError(p, files)


def new_run_dir(base: str | Path = "runs", name: str = "run") -> Path:
    """``base/<name>-YYYYmmdd-HHMMSS`` (a numeric suffix if it exists)."""
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    p = Path(base) / f"{name}-{stamp}"
    k = 1
    while p.exists():
        p = Path(base) / f"{name}-{stamp}-{k}"
        k += 1
    return p


def column_name(name: str, unit: str) -> str:
    return f"{name}[{unit}]" if unit else name


class EventLog:
    def __init__(self, path: Path) -> None:
        self._fh = open(path, "w", encoding="utf-8")
        self.count = 0

    def write(self, record: dict) -> None:
        self._fh.write(json.dumps(record, default=_jsonable) + "\n")
        self._fh.flush()
        self.count += 1

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()


REPR_CACHE_SIZE = 100_000     # cells kept per value type by a signals writer


def _csv_quoted(cell: str) -> str:
    """``cell`` as the csv module writes it: quoted (inner quotes doubled) when it holds a comma, a quote or
    a line break, unchanged otherwise."""
    if "," in cell or '"' in cell or "\n" in cell or "\r" in cell:
        return '"' + cell.replace('"', '""') + '"'
    return cell


def _other_cell(v) -> str:
    """The cell of a value that is not exactly a float, an int, a str or None (a float or str subclass such
    as numpy.float64, a bool, numpy.int64, ...)."""
    if isinstance(v, float):
        return _csv_quoted(repr(v) if math.isfinite(v) else "")
    return _csv_quoted(str(v))


class SignalWriter:
    """CSV with a fixed header: ``set_columns`` once, then ``write(t, values)`` (dict by signal name)."""

    def __init__(self, path: Path, flush_every: int = 50) -> None:
        self.path = path
        self._fh = open(path, "w", encoding="utf-8", newline="")
        self._csv = csv.writer(self._fh)
        self.columns: list[str] | None = None
        self.rows = 0
        # the cells of recurring values, one cache per exact type (1, 1.0 and True are one dict key)
        self._float_cells: dict[float, str] = {}
        self._int_cells: dict[int, str] = {}
        self._str_cells: dict[str, str] = {}
        self.flush_every = flush_every

    def set_columns(self, columns: list[tuple[str, str]]) -> None:
        self.columns = [c for c, _ in columns]
        self._csv.writerow(["t_s", *[column_name(c, u) for c, u in columns]])
        self._fh.flush()

    def _bound_caches(self) -> None:
        """Empty any cell cache grown past ``REPR_CACHE_SIZE`` (a signal that never repeats its values)."""
        for cache in (self._float_cells, self._int_cells, self._str_cells):
            if len(cache) > REPR_CACHE_SIZE:
                cache.clear()

    def write(self, t: float, values: dict) -> None:
        """One row: a float's cell is its repr ("" if not finite), anything else as the csv module writes it
        (None empty, str otherwise, quoted when it holds a comma, a quote or a line break).  The row is
        joined here rather than by the csv module, and the cells of recurring floats, ints and strings are
        kept: the same bytes, in a fraction of the time (a bench's row has ~150 cells, one row per control
        cycle)."""
        floats, ints, strs = self._float_cells, self._int_cells, self._str_cells
        cells = [f"{t:.6f}"]
        add = cells.append
        for v in map(values.get, self.columns, repeat("")):
            cls = v.__class__
            if cls is float:
                cell = floats.get(v)
                if cell is None:
                    cell = repr(v) if -math.inf < v < math.inf else ""
                    if v:                      # 0.0 and -0.0 are one key but two reprs
                        floats[v] = cell
            elif cls is int:
                cell = ints.get(v)
                if cell is None:
                    cell = ints[v] = str(v)    # digits and a sign: never quoted
            elif cls is str:
                cell = strs.get(v)
                if cell is None:
                    cell = strs[v] = _csv_quoted(v)
            elif v is None:
                cell = ""
            else:
                cell = _other_cell(v)
            add(cell)
        self._fh.write(",".join(cells) + "\r\n")
        self.rows += 1
        if self.rows % self.flush_every == 0:
            self._fh.flush()
            self._bound_caches()

    def close(self) -> None:
        if not self._fh.closed:
            if self.columns is None:
                self._csv.writerow(["t_s"])
            self._fh.flush()
            self._fh.close()


class RunDir:
    """Creates ``path`` and ``path/plots`` and opens frames.blf, signals.csv and events.jsonl.  Refuses
    (``RunDirExistsError``, nothing opened) a ``path`` that already holds a recorded run unless
    ``overwrite``: a recorded run is never replaced by accident."""

    def __init__(self, path: str | Path, *, overwrite: bool = False) -> None:
        self.path = Path(path)
        check_not_recorded(self.path, force=overwrite)
        self.path.mkdir(parents=True, exist_ok=True)
        (self.path / "plots").mkdir(exist_ok=True)
        if overwrite:  # the replaced run's summary and plots must not pass for this run's if it stops early
            for stale in [
                self.path / "summary.json",
                self.path / "tracker.csv",
                self.path / "tracker_registration.json",
                *(self.path / "plots").glob("*.png"),
            ]:
                stale.unlink(missing_ok=True)
        self.frames = FrameLog(self.path / "frames.blf")
        self.signals = SignalWriter(self.path / "signals.csv")
        self.events = EventLog(self.path / "events.jsonl")
        self.closed = False

    def write_summary(self, summary: dict) -> Path:
        p = self.path / "summary.json"
        tmp = p.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(summary, indent=2, default=_jsonable) + "\n", encoding="utf-8")
        tmp.replace(p)
        return p

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for w in (self.signals, self.events, self.frames):
            try:
                w.close()
            except Exception:
                pass


def _jsonable(o):
    if hasattr(o, "tolist"):
        return o.tolist()
    if isinstance(o, float) and not math.isfinite(o):
        return None
    if hasattr(o, "__dict__"):
        return {k: v for k, v in vars(o).items() if not k.startswith("_")}
    return str(o)
