"""signals.csv cells as the run directory has always written them (an independent rendering: the repr of a
finite float, an empty cell for a non-finite one or a missing signal, str of anything else, csv quoting)."""
from __future__ import annotations

import csv
import io
import math

import numpy as np

from host.rundir.writers import SignalWriter


def reference_line(t: float, columns: list[str], values: dict) -> str:
    cells = [f"{t:.6f}"]
    for c in columns:
        v = values.get(c, "")
        cells.append((repr(v) if math.isfinite(v) else "") if isinstance(v, float) else v)
    out = io.StringIO()
    csv.writer(out).writerow(cells)
    return out.getvalue()


def test_rows_have_the_cells_of_the_reference_rendering(tmp_path):
    columns = ["a.x", "a.n", "a.state", "a.nan", "a.inf", "a.ninf", "a.missing", "a.np", "a.flag", "a.text",
               "a.tiny", "a.neg0"]
    rows = [
        (0.01, {"a.x": 0.1 + 0.2, "a.n": 7, "a.state": "OPERATIONAL", "a.nan": math.nan, "a.inf": math.inf,
                "a.ninf": -math.inf, "a.np": np.float64(2.5), "a.flag": True, "a.text": 'say "a, b"',
                "a.tiny": 5e-324, "a.neg0": -0.0}),
        (123.456789, {"a.x": -1e300, "a.np": np.float64("nan"), "a.state": ""}),
        (123.5, {"a.x": 0.1 + 0.2, "a.n": np.int64(-3), "a.state": None, "a.text": "line\nbreak", "a.flag": "x\ry",
                 "a.tiny": 0.0, "a.neg0": -0.0, "a.nan": math.nan, "a.np": np.float64(2.5)}),
        (124.0, {"a.x": -0.0, "a.tiny": 0.0, "a.neg0": 0.0, "a.inf": 1e-310, "a.text": "a,b", "a.state": '"'}),
    ]
    w = SignalWriter(tmp_path / "signals.csv")
    w.set_columns([(c, "") for c in columns])
    for t, values in rows:
        w.write(t, values)
    w.close()
    text = (tmp_path / "signals.csv").read_bytes().decode()
    body = text[text.index("\r\n") + 2:]                 # after the header
    assert body == "".join(reference_line(t, columns, v) for t, v in rows)
    assert w.rows == 4


def test_recurring_values_of_equal_hash_but_other_type_keep_their_own_cells(tmp_path):
    # 1, 1.0 and True are one dict key; 0.0 and -0.0 too: the writer's kept cells must not mix them up
    columns = ["a.v", "a.w", "a.s"]
    cycle = [1, 1.0, True, np.int64(1), np.float64(1.0), 0.0, -0.0, 0, False, "1", "a,1", None, 2 ** 70, -7]
    rows = [(0.01 * k, {"a.v": cycle[k % len(cycle)], "a.w": cycle[(3 * k) % len(cycle)],
                        "a.s": cycle[(5 * k + 1) % len(cycle)]}) for k in range(3 * len(cycle))]
    w = SignalWriter(tmp_path / "signals.csv")
    w.set_columns([(c, "") for c in columns])
    for t, values in rows:
        w.write(t, values)
    w.close()
    text = (tmp_path / "signals.csv").read_bytes().decode()
    assert text[text.index("\r\n") + 2:] == "".join(reference_line(t, columns, v) for t, v in rows)
