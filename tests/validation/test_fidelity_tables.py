"""The fitted-or-predicted tables of docs/validation/*.md against a recomputation from the models: every
row's "ours" must be what the model gives now (so a page cannot drift from the code), every row must say
whether the paper's number is a measurement, the paper's own simulation or a closed form, and whether ours
is fitted (with the data) or predicted.  The twin-pivot page's convergence-sweep sentence is recomputed too.
The isbister rows measured by the simulator run are checked by tests/host/test_control_examples.py."""
from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
VALIDATION = ROOT / "docs" / "validation"


def _load(name: str):
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, VALIDATION / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


ft = _load("fidelity_tables")


def _page_rows(robot: str) -> list[dict]:
    return ft.parse_block((VALIDATION / ft.PAGES[robot]).read_text(), robot)


@pytest.mark.parametrize("robot", list(ft.PAGES))
def test_every_row_is_marked_fitted_or_predicted_with_its_source_kind(robot):
    rows = _page_rows(robot)
    assert rows, f"{ft.PAGES[robot]}: empty fidelity table"
    for r in rows:
        where = f"{ft.PAGES[robot]}: row {r['quantity']!r}"
        kinds = [k for k in ft.SOURCE_KINDS if r["paper source"].startswith(k + " (")]
        assert len(kinds) == 1, f"{where}: paper source {r['paper source']!r} names no single source kind"
        assert r["fitted / predicted"] in ("**fitted**", "**predicted**"), where
        assert r["fitted to (data)"] and r["fitted to (data)"] != "-", f"{where}: fitted to which data?"
        assert r["paper value"] and r["ours"], where


@pytest.mark.parametrize("robot", list(ft.PAGES))
def test_the_page_prints_what_the_model_computes(robot):
    rows_of, _ = ft.ROWS[robot]
    computed = rows_of()
    page = [r for r in _page_rows(robot) if "simulator" not in r["quantity"]]
    assert [r["quantity"] for r in page] == [c.quantity for c in computed], \
        f"{ft.PAGES[robot]}: rows differ from the computation (regenerate: python docs/validation/fidelity_tables.py)"
    for p, c in zip(page, computed):
        where = f"{ft.PAGES[robot]}: {c.quantity!r}"
        assert p["ours"] == c.ours_text(), f"{where}: page says {p['ours']}, the model gives {c.ours_text()}"
        assert p["fitted / predicted"] == f"**{c.status}**", where
        assert p["paper source"].startswith(c.source + " ("), where
        assert p["error"] == c.error_text(), f"{where}: page error {p['error']}, computed {c.error_text()}"


def test_isbister_simulator_rows_are_on_the_page():
    rows = [r for r in _page_rows("isbister-endoscope") if "simulator" in r["quantity"]]
    assert [r["fitted / predicted"] for r in rows] == ["**fitted**", "**predicted**"]


def test_a_paper_simulation_is_never_counted_as_a_measurement():
    """Numbers taken from the papers' own models (paper 001 case a, paper 004 Fig. 16, paper 000 Table 3's
    simulation column) must say so."""
    by_quantity = {r["quantity"]: r for r in _page_rows("sun-erem")}
    assert by_quantity["case a: eps_1"]["paper source"].startswith("paper simulation")
    assert all(r["paper source"].startswith("paper simulation") for r in _page_rows("pam-manipulator"))
    conf0 = [r for r in _page_rows("yang-sma") if r["quantity"].startswith("Table 3 tip, Conf 0 ")]
    assert [r["paper value"] for r in conf0 if r["paper source"].startswith("paper simulation")] == \
        ["(-58.9, 1.5, 891.5) mm"]


def test_twin_pivot_sweep_sentence_is_the_computed_sweep():
    pytest.importorskip("matplotlib")
    report = _load("twin_pivot_report")
    from models.twin_pivot.presets import preset

    sweep = report.convergence_sweep(preset("twin-pivot"))
    assert sum(sweep["cases"].values()) == report.SWEEP_CASES
    text = (VALIDATION / "twin-pivot.md").read_text()
    m = re.search(r"random sweep of (\d+) cold solves \(seed (\d+);.*?the non-converged cases were: "
                  r"none (\d+) of (\d+), loading (\d+) of (\d+), unloading (\d+) of (\d+)\.", text)
    assert m, "twin-pivot.md: the convergence-sweep sentence is missing"
    printed = [int(v) for v in m.groups()]
    assert printed[:2] == [report.SWEEP_CASES, report.SWEEP_SEED]
    assert printed[2:] == [v for mode in report.SWEEP_MODES for v in (sweep["failed"][mode], sweep["cases"][mode])]
