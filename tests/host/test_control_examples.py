"""Issue 8 acceptance on the embedded simulator: the control examples' summary.json metrics (tension step
through the two-stage switching PID, eREM length targets by mode switching, SMA boost-hold against a
constant-current baseline, feedforward plus feedback against feedback alone)."""
from __future__ import annotations

import json
import re

import pytest
from examplerun import run_example

pytest.importorskip("firmware_sim.simulator")


def _events(out):
    return [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]


def _rise_from_signals(out, column: str, step_name: str) -> float:
    """10-90 % rise time (s) of ``column`` in signals.csv during the step ``step_name`` (linear
    interpolation between the recorded rows), from its recorded start value to its target."""
    import csv

    summary = json.loads((out / "summary.json").read_text())
    step = next(s for s in summary["steps"] if s["name"] == step_name)
    response = step["result"]["step_response"]["tension:1"]
    start, target = response["start_n"], response["target_n"]
    with (out / "signals.csv").open() as f:
        trace = [(float(r["t_s"]), float(r[column])) for r in csv.DictReader(f)
                 if step["t_start_s"] <= float(r["t_s"]) <= step["t_end_s"] and r[column] != ""]

    def crossing(fraction: float) -> float:
        level = start + fraction * (target - start)
        for (t0, y0), (t1, y1) in zip(trace, trace[1:]):
            if y0 < level <= y1:
                return t0 + (level - y0) / (y1 - y0) * (t1 - t0)
        raise AssertionError(f"{column} never crossed {level:.3f} N in step {step_name}")

    return crossing(0.9) - crossing(0.1)


def test_tension_step_switches_gains_at_the_threshold_and_settles_within_the_noise(tmp_path):
    out = tmp_path / "run"
    m = run_example("tension-step", out, "--no-plots")["metrics"]
    assert m["target_n"] == 3.0 and abs(m["start_n"]) < 0.01
    # the rise time against an independent reading of the recorded trace: the 10 % and 90 % crossings of
    # signals.csv's raw load-cell force within the step (the metric reads the filtered force the PID sees)
    assert m["rise_time_s"] == pytest.approx(_rise_from_signals(out, "lc1.force[N]", "step-3N"), abs=0.05)
    assert m["overshoot_pct"] >= 0.0
    assert m["gain_switches"] >= 1
    switches = [e for e in _events(out) if e["type"] == "gain_switch"]
    assert len(switches) == m["gain_switches"]
    for e in switches:                       # logged at the paper's 0.2 N band, with its time and error
        assert e["threshold_n"] == 0.2 and 0.15 < abs(e["error_n"]) <= 0.2 and e["t"] > 0
    # steady state: |mean error| within 2 sigma of the raw load-cell noise (std about its trend, same window)
    assert m["loadcell_noise_std_n"] > 0
    assert abs(m["steady_state_error_n"]) <= 2 * m["loadcell_noise_std_n"]


def test_paper_002_comparison_zn_fitted_to_70_s_and_the_two_stage_rise_predicted(tmp_path):
    """examples/isbister-pid-comparison.toml (the stepper output read as a step rate, one scale fitted on
    the ZN run): the ZN rise is the fitted 70 s; the two-stage rise is a prediction, and it must be what the
    reduced loop dT/dt = K u (host.control.step_rate_plant, an independent re-implementation of the loop
    with the output at its limit) predicts at the K of the simulator's own ZN rise, which misses the paper's
    25 s by more than the acceptance's 20 % (docs/validation/control.md explains why).  The validation
    page's simulator rows must print these numbers."""
    from host.control.step_rate_plant import OUTPUT_LIMIT, PAPER_TWO_STAGE_RISE_S, PAPER_ZN_RISE_S, STEP_N, simulate

    out = tmp_path / "run"
    m = run_example("isbister-pid-comparison", out, "--no-plots")["metrics"]
    assert m["zn_output"] == m["two_stage_output"] == "velocity"
    zn, two = m["zn_rise_time_s"], m["two_stage_rise_time_s"]
    assert zn == pytest.approx(PAPER_ZN_RISE_S, rel=0.10)                      # fitted (in-sample)
    k = 0.8 * STEP_N / (OUTPUT_LIMIT * zn)                 # the reduced loop's K for the simulator's ZN rise
    reduced_zn = simulate("zn", k, duration_s=200.0, rate_hz=20.0).rise_time_s
    reduced_two = simulate("two_stage", k, duration_s=200.0, rate_hz=20.0).rise_time_s
    assert reduced_zn == pytest.approx(zn, rel=0.02)                           # the reduced loop is this loop
    assert two == pytest.approx(reduced_two, rel=0.05)                         # predicted, as the reduction says
    miss = (two - PAPER_TWO_STAGE_RISE_S) / PAPER_TWO_STAGE_RISE_S
    assert miss == pytest.approx((reduced_two - PAPER_TWO_STAGE_RISE_S) / PAPER_TWO_STAGE_RISE_S, abs=0.1)
    assert abs(miss) > 0.2                                 # not reproduced: the page and control.md say so
    # each law ran: the two-stage step switched to stage 2 once, inside the paper's 0.2 N band; ZN never did
    steps = {s["name"]: s["result"]["step_response"]["tension:1"] for s in json.loads(
        (out / "summary.json").read_text())["steps"] if s["type"] == "set_tensions"}
    assert steps["zn-step-3N"]["gain_switches"] == 0 and steps["two-stage-step-3N"]["gain_switches"] == 1
    # the fitted-or-predicted table of docs/validation/isbister-endoscope.md prints this run's numbers
    import importlib.util
    import sys

    from examplerun import ROOT

    spec = importlib.util.spec_from_file_location("fidelity_tables", ROOT / "docs/validation/fidelity_tables.py")
    ft = sys.modules.setdefault("fidelity_tables", importlib.util.module_from_spec(spec))
    if not hasattr(ft, "parse_block"):
        spec.loader.exec_module(ft)
    control = (ROOT / "docs/validation/control.md").read_text()           # and control.md's table
    for metric, value in (("zn_rise_time_s", zn), ("two_stage_rise_time_s", two)):
        assert re.search(rf"\| `{metric}` \| \d+ s \| {value:.2f} s \|", control), f"control.md: {metric}"
    page = {r["quantity"]: r for r in ft.parse_block((ROOT / "docs/validation/isbister-endoscope.md").read_text(),
                                                     "isbister-endoscope")}
    for row in ft.isbister_run_rows(m):
        assert page[row.quantity]["ours"] == row.ours_text() and page[row.quantity]["error"] == row.error_text()
        assert page[row.quantity]["fitted / predicted"] == f"**{row.status}**"


def test_erem_targets_within_the_potentiometer_resolution_with_one_lock_each(tmp_path):
    out = tmp_path / "run"
    m = run_example("erem-targets", out, "--no-plots")["metrics"]
    assert len(m["length_targets"]) == 9 and m["all_converged"]
    assert m["max_final_error_mm"] <= 0.2
    assert m["max_lock_cycles_per_target"] <= 1
    assert min(r["lock_cycles"] for r in m["length_targets"]) == 1          # each target locked to get there
    modes = [e for e in _events(out) if e["type"] == "mode_switch" and e.get("what") == "erem"]
    assert {e["device"] for e in modes} == {"pressure:1", "pressure:2", "pressure:3"}


def test_sma_boost_hold_locks_faster_than_the_safe_constant_current_without_overheating(tmp_path):
    """sma-lock.toml with one change for speed: the baseline's configured maximum is 160 degC (its safe
    constant current then locks in ~60 s instead of ~148 s of simulated time) and its final cool-down wait
    is dropped; the boost-hold run is the example's own (maximum 100 degC).  The full example's numbers
    are in docs/validation/control.md."""
    from examplerun import ROOT

    from host.cli.main import main

    text = (ROOT / "examples" / "sma-lock.toml").read_text()
    text = text.replace('"../benches/yang-sma.toml"', repr(str(ROOT / "benches" / "yang-sma.toml")).replace("'", '"'))
    head, sep, rest = text.partition('schedule = "safe_constant"')
    rest = rest.replace("max_temperature_c = 100.0", "max_temperature_c = 160.0", 1)
    text = head + sep + rest
    text = text[:text.rindex("[[steps]]")]                      # no wait for the baseline to cool
    seq = tmp_path / "sma-lock-fast.toml"
    seq.write_text(text)
    out = tmp_path / "run"
    code = main(["run", str(seq), "--out", str(out), "--quiet", "--no-plots"])
    s = json.loads((out / "summary.json").read_text())
    assert code == 0, s["reason"]
    m = s["metrics"]
    boost, base = (next(r for r in m["sma_runs"] if r["schedule"] == k) for k in ("boost_hold", "safe_constant"))
    assert boost["max_temperature_limit_c"] == 100.0
    assert boost["max_temperature_c"] <= 100.0 and boost["max_estimated_temperature_c"] <= 100.0
    assert base["max_temperature_c"] <= 160.0
    assert boost["max_temperature_c"] >= boost["lock_temperature_c"]           # it did lock
    assert m["time_to_lock_s"] is not None and m["baseline_time_to_lock_s"] is not None
    assert m["time_to_lock_s"] <= m["baseline_time_to_lock_s"]
    # the thermal model's prediction at switch-off against the measured cool-down below 70 degC
    # (the two-node spring cools from the 85 degC hold below 70 degC in ~0.2 s: the measurement resolves it
    # to the 20 ms STATUS period plus a 10 ms control cycle, hence the absolute part of the tolerance)
    assert m["time_until_unlocked_s"] == pytest.approx(m["predicted_time_until_unlocked_s"], rel=0.05, abs=0.04)
    events = _events(out)
    assert any(e["type"] == "sma_locked" and e["device"] == "sma:2" for e in events)
    assert any(e["type"] == "sma_unlocked" and e["device"] == "sma:2" for e in events)


def test_feedforward_plus_feedback_beats_feedback_alone_on_the_rod_driven_rig(tmp_path):
    out = tmp_path / "run"
    m = run_example("yang-sma-feedforward", out, "--no-plots")["metrics"]
    ff, fb = m["tip_error_ff_fb_mm"], m["tip_error_fb_only_mm"]
    assert ff < fb
    runs = {r["feedforward"]: r for r in m["tip_tracking"]}
    assert ff == pytest.approx(runs[True]["tip_error_mm"]) and fb == pytest.approx(runs[False]["tip_error_mm"])
    # the trim alone has not got there in 6 s; with the model inverse the tip is within a few tracker sigmas
    assert ff < 2.0 and fb > 2 * ff
    assert any(v != 0.0 for v in runs[True]["feedforward_m"]) and all(v == 0.0 for v in runs[False]["feedforward_m"])


def test_track_tip_is_refused_on_a_robot_without_tip_tracking(tmp_path):
    from examplerun import ROOT

    from host.sequence import load_sequence
    from protocol.tomlfile import FileError

    seq = tmp_path / "bad.toml"
    seq.write_text(f'[sequence]\nname = "x"\nbench = "{ROOT / "benches" / "sun-erem.toml"}"\n\n'
                   '[[steps]]\ntype = "track_tip"\ntip = [0.0, 0.0, 0.3]\n')
    with pytest.raises(FileError, match=r"bad.toml:\d+: .*tip tracking is wired for robot\(s\) rod-driven only"):
        load_sequence(seq)
