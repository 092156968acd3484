"""The paper-002 example: tension combinations up from neutral on the embedded simulator, through the
two-stage switching PID; frames.blf decodes and matches the reported count."""
from __future__ import annotations

import pytest
from examplerun import blf_frame_count, run_example

pytest.importorskip("firmware_sim.simulator")


def test_tension_combinations_up_from_zero(tmp_path):
    s = run_example("isbister-tension-combinations", tmp_path / "run", "--no-plots")
    assert blf_frame_count(tmp_path / "run") == s["frames"]
    ups = [st for st in s["steps"] if st["name"] == "up-from-zero"]
    assert len(ups) == 3 * 2 + 2 + 2
    for st in ups:                   # every commanded tendon reached its setpoint (tolerance 0.05 N)
        b = st["bindings"]
        want = {"tension:2": b["t2"]} if "t2" in b else {"tension:4": b["t4"]} if "t4" in b else \
            {"tension:1": b["t1"], "tension:2": 3.0}
        for role, target in want.items():
            assert st["result"]["tensions_n"][role] == pytest.approx(target, abs=0.06)
    neutral = [st for st in s["steps"] if st["name"] == "neutral"]
    assert all(abs(p) < 3e-5 for st in neutral for p in st["result"]["positions_m"].values())
    tips = s["metrics"]["tip_m_by_step"]
    # model frame (paper 002 preset): tendon 2 on top lifts the tip to +x, tendon 4 lowers it to -x
    y2 = [tips[f"tip t2={t} trial=0"][0] for t in (1.5, 3)]
    y4 = [tips[f"tip t4={t}"][0] for t in (1.5, 3)]
    assert 0 < y2[0] < y2[1] and 0 > y4[0] > y4[1]       # tendons 2 and 4 bend the tip opposite ways, more with T
    events = (tmp_path / "run" / "events.jsonl").read_text()
    assert '"gain_switch"' in events                      # the two-stage PID switched its gains
