"""A NatNet stream that stops mid-run (fault plan: the tracker's sensor mode "stop"): detected within 3 of its
periods, named in events.jsonl, and handled as the entry's on_lost says (abort, or hold and carry on)."""
from __future__ import annotations

import pytest
from trackerrun import bench_variant, read_csv, run_embedded, write_sequence

PERIOD_S = 0.01          # the bench's tracker status_period_s (100 Hz)
LATENCY_S = 0.004        # its simulated Motive latency: the last frame arrives this long after its exposure
POLL_S = 0.002           # HostNode.spin_until services the bus (and the tracker) at least this often
STOP_AT_S = 1.0
HOLD = '[[steps]]\ntype = "hold"\nname = "wait"\nduration_s = 2.0\n'


def _stop(end_s: float | None = None) -> dict:
    fault = {"device": "tracker", "mode": "stop", "start_s": STOP_AT_S}
    if end_s is not None:
        fault["end_s"] = end_s
    return {"sensor": [fault]}


def _lost(events):
    return [e for e in events if e["type"] == "tracker_lost"]


def test_a_stopped_stream_aborts_the_run_within_three_periods(tmp_path):
    seq = write_sequence(tmp_path, bench_variant(tmp_path), HOLD)
    result, _, summary, events = run_embedded(seq, tmp_path / "run", faults=_stop())
    assert not result.ok and "tracker stream lost: tracker" in result.reason
    lost = _lost(events)
    assert len(lost) == 1 and lost[0]["device"] == "tracker" and lost[0]["action"] == "abort"
    # lost once 3 periods pass without a frame, seen at the node's next poll (every 2 ms at most)
    assert lost[0]["limit_s"] == pytest.approx(3 * PERIOD_S)
    assert 3 * PERIOD_S < lost[0]["silent_for_s"] <= 3 * PERIOD_S + POLL_S
    assert STOP_AT_S < lost[0]["t"] <= STOP_AT_S + LATENCY_S + 3 * PERIOD_S + POLL_S
    assert summary["aborted_step"]["name"] == "wait"
    # the tracker log (same clock as frames.blf) ends at the stop: no frame exposed after it
    rows = read_csv(tmp_path / "run" / "tracker.csv")
    assert max(float(r["t_run_s"]) for r in rows) < STOP_AT_S


def test_hold_rides_out_a_short_gap_and_aborts_after_hold_timeout(tmp_path):
    bench = bench_variant(tmp_path)
    bench.write_text(bench.read_text().replace('on_lost = "abort"', 'on_lost = "hold"')
                     .replace("hold_timeout_s = 2.0", "hold_timeout_s = 0.5"))
    seq = write_sequence(tmp_path, bench, HOLD)
    result, _, _, events = run_embedded(seq, tmp_path / "gap", faults=_stop(end_s=STOP_AT_S + 0.2))
    assert result.ok, result.reason
    lost, back = _lost(events), [e for e in events if e["type"] == "tracker_back"]
    assert len(lost) == 1 and lost[0]["action"] == "hold"
    assert lost[0]["t"] <= STOP_AT_S + LATENCY_S + 3 * PERIOD_S + POLL_S
    assert len(back) == 1 and back[0]["t"] == pytest.approx(STOP_AT_S + 0.2, abs=3 * PERIOD_S)
    rows = read_csv(tmp_path / "gap" / "signals.csv")
    gap = [r for r in rows if STOP_AT_S + 0.05 < float(r["t_s"]) < STOP_AT_S + 0.15]
    assert gap and all(r["tracker.m0.x[m]"] == "" for r in gap)        # no stale pose recorded as fresh
    result, _, _, events = run_embedded(seq, tmp_path / "long", faults=_stop())
    assert not result.ok and "tracker stream lost" in result.reason
    lost = _lost(events)
    assert [e["action"] for e in lost] == ["hold", "abort"]
    assert lost[1]["t"] - lost[0]["t"] == pytest.approx(0.5, abs=0.02)
