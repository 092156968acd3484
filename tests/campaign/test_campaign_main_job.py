"""In CI (about 95 s on 2 workers on an idle machine): the Monte Carlo of the main job
(examples/campaigns/yang-sma-monte-carlo.toml, VSBENCH_CAMPAIGN_SAMPLES draws, default 4) over the rod-driven
robot's friction coefficient and modulus on a 2-worker LocalCluster gives a 0 A -> 2 A stiffness ratio per
draw, its histogram plotted, and the ratio moves with the draws."""
from __future__ import annotations

import math
import os
from pathlib import Path

import pytest

pytestmark = pytest.mark.realtime

ROOT = Path(__file__).resolve().parents[2]
RATIO = "stiffness_ratio_by_current[2]"


def test_main_job_monte_carlo_gives_the_stiffness_ratio_distribution(tmp_path):
    from host.campaign.execute import execute
    from host.campaign.plots import make_campaign_plots
    from host.campaign.spec import load_campaign

    n = int(os.environ.get("VSBENCH_CAMPAIGN_SAMPLES", "4"))
    src = (ROOT / "examples" / "campaigns" / "yang-sma-monte-carlo.toml").read_text(encoding="utf-8")
    src = src.replace("samples = 32", f"samples = {n}").replace(
        '"../yang-sma-stiffening.toml"', f'"{ROOT / "examples" / "yang-sma-stiffening.toml"}"')
    (tmp_path / "mc.toml").write_text(src, encoding="utf-8")
    camp = load_campaign(tmp_path / "mc.toml", version="test-main")
    out = tmp_path / "out"
    outcome = execute(camp, out, workers=2, progress=False, plots=False)
    assert len(outcome.rows) == n and outcome.lost == 0
    ratios = []
    for r in outcome.rows:
        assert r["status"] in ("completed", "plant_fallback"), r["reason"]
        assert math.isfinite(r[RATIO]) and r[RATIO] > 1.0          # heating the SMA locks stiffen the robot
        assert r[RATIO] == pytest.approx(r["stiffness_n_per_m_by_current[2]"] / r["stiffness_n_per_m_by_current[0]"])
        ratios.append(r[RATIO])
    assert max(ratios) > min(ratios)                               # the draws change the ratio
    made = make_campaign_plots(out, camp.spec_dict())
    assert out / "plots" / "hist__stiffness_ratio_by_current_2.png" in made


def test_fit_recovers_friction_and_modulus_from_8_recorded_main_job_runs(tmp_path):
    """examples/campaigns/yang-sma-known.toml (8 runs at friction 0.85, modulus factor 0.56), then
    yang-sma-fit.toml from the preset's values: within 2 % of the known ones."""
    from distributed import Client

    from host.campaign.execute import execute, local_cluster
    from host.campaign.fit import fit, load_fit
    from host.campaign.spec import load_campaign

    camp = load_campaign(ROOT / "examples" / "campaigns" / "yang-sma-known.toml", version="test-known")
    out = tmp_path / "campaigns" / "yang-sma-known"
    cluster = local_cluster(2)
    client = Client(cluster)
    try:
        outcome = execute(camp, out, client=client, progress=False, plots=False)
        assert len(outcome.rows) == 8 and outcome.failed == 0
        src = (ROOT / "examples" / "campaigns" / "yang-sma-fit.toml").read_text(encoding="utf-8")
        (tmp_path / "fit.toml").write_text(src.replace('"../../campaigns/yang-sma-known"', f'"{out}"'),
                                           encoding="utf-8")
        result = fit(load_fit(tmp_path / "fit.toml"), client)
    finally:
        client.close()
        cluster.close()
    values = {p["target"]: p for p in result["parameters"]}
    assert values["preset.friction_coefficient"]["value"] == pytest.approx(0.85, rel=0.02), result["parameters"]
    assert values["preset.modulus_scale"]["value"] == pytest.approx(0.56, rel=0.02), result["parameters"]
