"""Campaigns on a 2-worker Dask LocalCluster (loopback only): a 2-axis x 4-seed grid over a shortened
tension-step, its rerun, a killed worker, a killed client, and the fit that recovers a known modulus."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.realtime

ROOT = Path(__file__).resolve().parents[2]
SHORT = ROOT / "tests" / "campaign" / "data" / "tension-step-short.toml"
TENSION = "sequence.steps.step.tensions.tension:1"
MODULUS = "preset.youngs_modulus"
RUN_FILES = ("summary.json", "signals.csv", "events.jsonl", "frames.blf", "campaign_row.json", "campaign_bench.toml")


@pytest.fixture(scope="module")
def client():
    from distributed import Client

    from host.campaign.execute import local_cluster

    cluster = local_cluster(2)
    c = Client(cluster)
    try:
        info = c.scheduler_info()
        assert c.scheduler.address.startswith("tcp://127.0.0.1:")
        assert len(info["workers"]) == 2
        assert all(a.startswith("tcp://127.0.0.1:") for a in info["workers"])
        assert cluster.dashboard_link.startswith("http://127.0.0.1:")
        yield c
    finally:
        c.close()
        cluster.close()


def campaign_file(tmp_path: Path, name: str, seeds, vary: str) -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(f'[campaign]\nname = "{name}"\nsequence = "{SHORT}"\nseeds = {list(seeds)}\n{vary}', encoding="utf-8")
    return p


GRID = f'''
[[campaign.vary]]
target = "{TENSION}"
values = [1.0, 2.0]

[[campaign.vary]]
target = "{MODULUS}"
values = [1.5e11, 1.9e11]
'''


def assert_complete(out: Path, camp, rows) -> None:
    """One row per point, exactly once, every run directory complete, the table as the rows."""
    from host.campaign.results import read_rows

    keys = [p.key for p in camp.points]
    assert sorted(r["key"] for r in rows) == sorted(keys)
    table = read_rows(out)
    assert sorted(r["key"] for r in table) == sorted(keys)          # exactly once each
    for key in keys:
        for f in RUN_FILES:
            assert (out / "runs" / key / f).is_file(), f"{key}: {f} missing"
    csv_lines = (out / "results.csv").read_text(encoding="utf-8").splitlines()
    assert len(csv_lines) == len(keys) + 1


@pytest.fixture(scope="module")
def grid(tmp_path_factory, client):
    """The 2 x 2 x 4 campaign, run once for the tests below."""
    from host.campaign.execute import execute
    from host.campaign.spec import load_campaign

    tmp = tmp_path_factory.mktemp("grid")
    camp = load_campaign(campaign_file(tmp, "grid", [0, 1, 2, 3], GRID), version="test-grid")
    out = tmp / "out"
    first = execute(camp, out, client=client, progress=False, plots=False)
    return camp, out, first


def test_grid_campaign_rows_axis_values_and_rerun(grid, client):
    from host.campaign.execute import execute
    from host.campaign.results import read_rows

    camp, out, first = grid
    assert len(camp.points) == 16 and first.ran == 16 and first.lost == 0
    assert_complete(out, camp, first.rows)
    table = {r["key"]: r for r in read_rows(out)}
    for p in camp.points:
        row = table[p.key]
        assert row["status"] == "completed", row["reason"]
        assert (row[TENSION], row[MODULUS], row["seed"]) == (p.axes[TENSION], p.axes[MODULUS], p.seed)
        assert row["target_n"] == p.axes[TENSION]                   # the run stepped to its axis value
        summary = json.loads((out / "runs" / p.key / "summary.json").read_text())
        assert summary["metrics"]["target_n"] == p.axes[TENSION]
    combos = {(r[TENSION], r[MODULUS]) for r in table.values()}
    assert combos == {(1.0, 1.5e11), (1.0, 1.9e11), (2.0, 1.5e11), (2.0, 1.9e11)}
    # the stiffer rod deflects less under the same tension (a preset value reached the plant)
    def mean_y(t, e):
        return sum(r["tip_m_by_step[tip].y"] for r in table.values() if (r[TENSION], r[MODULUS]) == (t, e)) / 4
    assert abs(mean_y(2.0, 1.9e11)) < abs(mean_y(2.0, 1.5e11))
    again = execute(camp, out, client=client, progress=False, plots=False)
    assert again.ran == 0 and again.skipped == 16
    assert again.wall_s < 0.2 * first.wall_s
    assert_complete(out, camp, again.rows)


def test_fit_recovers_the_modulus_from_8_recorded_runs(grid, client, tmp_path):
    from host.campaign.fit import fit, load_fit

    _, out, _ = grid
    for truth in (1.5e11, 1.9e11):
        f = tmp_path / f"fit-{truth:g}.toml"
        f.write_text(f'''[fit]
name = "modulus"
campaign = "{out}"
where = {{ "{MODULUS}" = {truth!r} }}
[[fit.parameter]]
target = "{MODULUS}"
initial = 2.4e11
lower = 0.8e11
upper = 3.0e11
''', encoding="utf-8")
        spec = load_fit(f)
        assert len(spec.runs) == 8
        result = fit(spec, client)
        p = result["parameters"][0]
        assert p["value"] == pytest.approx(truth, rel=0.02), result
        assert 0 < p["std"] < 0.02 * truth
        assert abs(p["value"] - truth) < 5 * p["std"] + 0.01 * truth


def _wait_for_runs(out: Path, n: int, timeout_s: float) -> None:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        runs = out / "runs"
        if runs.is_dir() and len([d for d in runs.iterdir() if (d / "campaign_row.json").exists()]) >= n:
            return
        time.sleep(0.05)
    raise AssertionError(f"no {n} finished runs in {out} within {timeout_s} s")


def test_killed_worker_then_rerun_completes_every_row_once(tmp_path, client):
    from host.campaign.execute import execute
    from host.campaign.spec import load_campaign

    camp = load_campaign(campaign_file(tmp_path, "kw", [10, 11, 12],
                                       f'[[campaign.vary]]\ntarget = "{TENSION}"\nvalues = [1.5]\n'), version="test-kw")
    out = tmp_path / "out"
    box = {}
    th = threading.Thread(target=lambda: box.setdefault("o", execute(camp, out, client=client, progress=False,
                                                                          plots=False)))
    th.start()
    _wait_for_runs(out, 1, 120)
    pids = client.run(os.getpid)
    os.kill(next(iter(pids.values())), signal.SIGKILL)      # a worker dies mid-campaign; its nanny restarts it
    th.join(240)
    assert not th.is_alive()
    first = box["o"]
    rerun = execute(camp, out, client=client, progress=False, plots=False)
    assert rerun.ran == first.lost            # only what could not finish runs again
    assert_complete(out, camp, rerun.rows)
    assert all(r["status"] == "completed" for r in rerun.rows)
    client.wait_for_workers(2, timeout=60)


def test_killed_client_then_rerun_completes_every_row_once(tmp_path, client):
    from host.campaign.execute import execute
    from host.campaign.spec import load_campaign

    path = campaign_file(tmp_path, "kc", [20, 21, 22],
                         f'[[campaign.vary]]\ntarget = "{TENSION}"\nvalues = [1.2]\n')
    out = tmp_path / "out"
    env = {**os.environ, "VSBENCH_CODE_VERSION": "test-kc"}
    proc = subprocess.Popen([sys.executable, "-m", "host.cli.main", "campaign", str(path), "--out", str(out),
                             "--scheduler", client.scheduler.address, "--quiet", "--no-plots"],
                            cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _wait_for_runs(out, 1, 120)
    finally:
        proc.send_signal(signal.SIGKILL)          # the client dies mid-campaign
        proc.wait(30)
    camp = load_campaign(path, version="test-kc")
    done_before = len([d for d in (out / "runs").iterdir()])
    assert done_before < len(camp.points), "the client finished before it was killed; nothing to resume"
    rerun = execute(camp, out, client=client, progress=False, plots=False)
    assert_complete(out, camp, rerun.rows)
    assert rerun.skipped >= 1 and rerun.ran + rerun.skipped == len(camp.points)
    assert all(r["status"] == "completed" for r in rerun.rows)
