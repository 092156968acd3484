"""Campaign files, targets and points: validated with file:line before anything runs (no Dask here)."""
from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from host.campaign.spec import load_campaign, run_key
from host.campaign.tomlwrite import dumps
from host.cli.main import main
from protocol.tomlfile import FileError

ROOT = Path(__file__).resolve().parents[2]
SHORT = ROOT / "tests" / "campaign" / "data" / "tension-step-short.toml"


def write(tmp_path: Path, body: str, name: str = "c.toml") -> Path:
    p = tmp_path / name
    p.write_text(body, encoding="utf-8")
    return p


HEAD = f'''[campaign]
name = "t"
sequence = "{SHORT}"
seeds = [0, 1]
'''


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


@pytest.mark.parametrize("body, needle, message", [
    ('[[campaign.vary]]\ntarget = "sequence.steps.step.tensions.tension:9"\nvalues = [1.0]\n',
     'tension:9', (r"unknown target 'sequence\.steps\.step\.tensions\.tension:9' \(nearest: "
                   r"sequence\.steps\.step\.tensions\.tension:1")),
    ('[[campaign.vary]]\ntarget = "preset.youngs_modulus"\nvalues = []\n', "values = []", r"empty axis"),
    (('[[campaign.sample]]\ntarget = "preset.youngs_modulus"\ndistribution = "normal"\nmean = 1.6e11\n'
      'std = -1e9\nsamples = 4\nseed = 1\n'), "std = -1e9", r"std -1e\+09 must be positive"),
    (('[[campaign.sample]]\ntarget = "preset.diameter"\ndistribution = "lognormal"\nmu = -7.0\nsigma = 0.0\n'
      'samples = 4\nseed = 1\n'), "sigma = 0.0", r"sigma 0 must be positive"),
    ('[[campaign.vary]]\ntarget = "sequence.steps.step.tensions.tension:1"\nvalues = [1.0, 1e6]\n',
     "[[campaign.vary]]", r"tension:1 = 1000000\.0: the sequence refuses it: .*outside"),
    ('[[campaign.vary]]\ntarget = "bench.devices.lc1.params.sample_rate"\nvalues = [1e9]\n',
     "[[campaign.vary]]", r"the bench refuses it"),
])
def test_bad_campaign_refused_with_file_line(tmp_path, body, needle, message):
    text = HEAD + body
    path = write(tmp_path, text)
    with pytest.raises(FileError) as exc:
        load_campaign(path, version="test")
    assert exc.value.path == str(path)
    assert exc.value.line == line_of(text, needle), str(exc.value)
    assert re.search(message, exc.value.detail), exc.value.detail


def test_missing_sequence_refused_by_the_cli_with_exit_2_before_any_run(tmp_path, capsys):
    text = '[campaign]\nname = "t"\nsequence = "no-such-sequence.toml"\nseeds = [0]\n'
    path = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{path}:3: campaign.sequence:" in err and "not found" in err
    assert not out.exists()          # nothing ran, nothing was written


def test_cli_refuses_unknown_target_with_exit_2(tmp_path, capsys):
    text = HEAD + '[[campaign.vary]]\ntarget = "preset.youngs_modulu"\nvalues = [1.5e11]\n'
    path = write(tmp_path, text)
    assert main(["campaign", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{path}:6:" in err and "nearest: preset.youngs_modulus" in err
    assert not (tmp_path / "out").exists()


def test_targets_list_values_and_units(tmp_path, capsys):
    path = write(tmp_path, HEAD)
    assert main(["campaign", "--targets", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    table = {ln.split()[0]: ln.split()[1:] for ln in lines if not ln.startswith("#")}
    assert table["sequence.steps.step.tensions.tension:1"] == ["1", "N"]
    assert table["sequence.steps.step.tolerance_n"] == ["0.02", "N"]
    assert table["bench.devices.lc1.model.noise_counts"] == ["40"]
    assert table["bench.devices.lc1.params.sample_rate"] == ["100", "Hz"]
    assert table["preset.youngs_modulus"] == ["1.68e+11", "Pa"]     # models.tendon isbister-endoscope
    assert table["faults.drop_rate"] == ["0"]


def test_points_grid_samples_seeds_and_keys(tmp_path):
    text = HEAD + '''
[[campaign.vary]]
target = "sequence.steps.step.tensions.tension:1"
values = [1.0, 2.0, 3.0]

[[campaign.sample]]
target = "preset.youngs_modulus"
distribution = "normal"
mean = 1.6e11
std = 1e10
samples = 5
seed = 7

[[campaign.sample]]
target = "bench.devices.lc1.model.noise_counts"
distribution = "uniform"
low = 10.0
high = 50.0
samples = 5
seed = 8
'''
    camp = load_campaign(write(tmp_path, text), version="v1")
    assert len(camp.points) == 3 * 5 * 2
    e = np.random.default_rng(7).normal(1.6e11, 1e10, 5)      # the draws, independently
    n = np.random.default_rng(8).uniform(10.0, 50.0, 5)
    for p in camp.points:
        assert p.axes["preset.youngs_modulus"] == pytest.approx(e[p.sample], rel=1e-15)
        assert p.axes["bench.devices.lc1.model.noise_counts"] == pytest.approx(n[p.sample], rel=1e-15)
        assert p.preset["overrides"] == {"youngs_modulus": p.axes["preset.youngs_modulus"]}
        seq = tomllib.loads(p.sequence_toml)
        step = next(s for s in seq["steps"] if s.get("name") == "step")
        assert step["tensions"]["tension:1"] == p.axes["sequence.steps.step.tensions.tension:1"]
        bench = tomllib.loads(p.bench_toml)
        lc1 = next(d for d in bench["devices"] if d["name"] == "lc1")
        assert lc1["model"]["noise_counts"] == p.axes["bench.devices.lc1.model.noise_counts"]
    assert len({p.key for p in camp.points}) == len(camp.points)
    again = load_campaign(write(tmp_path, text), version="v1")
    assert [p.key for p in again.points] == [p.key for p in camp.points]       # same inputs, same keys
    other = load_campaign(write(tmp_path, text), version="v2")
    assert not {p.key for p in other.points} & {p.key for p in camp.points}     # the code version counts
    p = camp.points[0]
    assert run_key(p.bench_toml, p.sequence_toml, p.preset, p.seed, "v1") == p.key


def test_sample_axes_must_share_their_count(tmp_path):
    text = HEAD + '''
[[campaign.sample]]
target = "preset.youngs_modulus"
distribution = "uniform"
low = 1.5e11
high = 1.8e11
samples = 4
seed = 1

[[campaign.sample]]
target = "preset.diameter"
distribution = "uniform"
low = 0.9e-3
high = 1.1e-3
samples = 5
seed = 2
'''
    with pytest.raises(FileError) as exc:
        load_campaign(write(tmp_path, text), version="t")
    assert exc.value.line == line_of(text, "samples = 5") and "drawn jointly" in exc.value.detail


def test_fault_times_as_axes(tmp_path):
    text = HEAD + '''
[[campaign.vary]]
target = "faults.sensor.0.start_s"
values = [0.5, 1.0]

[campaign.faults]
[[campaign.faults.sensor]]
device = "lc1"
mode = "noise"
start_s = 2.0
end_s = 2.2
noise_std = 0.1
'''
    camp = load_campaign(write(tmp_path, text), version="t")
    starts = sorted({tomllib.loads(p.bench_toml)["faults"]["sensor"][0]["start_s"] for p in camp.points})
    assert starts == [0.5, 1.0]
    bad = text.replace('device = "lc1"', 'device = "lc9"')
    with pytest.raises(FileError) as exc:
        load_campaign(write(tmp_path, bad, "bad.toml"), version="t")
    assert "fault plan refuses it" in exc.value.detail and "lc9" in exc.value.detail


def test_rod_driven_preset_parameters_reach_the_robot():
    from host.campaign import presets
    from models.rod_driven import preset

    name = presets.register_override("models.rod_driven.presets", "yang-sma",
                                     {"modulus_scale": 0.61, "friction_coefficient": 0.8})
    robot = preset(name)
    base = preset("yang-sma")
    assert (robot.modulus_scale, robot.friction_coefficient) == (0.61, 0.8)
    assert robot.sma_extension_m == base.sma_extension_m          # everything else as the preset
    with pytest.raises(presets.PresetError):
        presets.build("models.rod_driven.presets", "yang-sma", {"no_such_parameter": 1.0})


@pytest.mark.parametrize("path", sorted(str(p.relative_to(ROOT)) for p in
                                        [*ROOT.glob("benches/*.toml"), *ROOT.glob("examples/*.toml")]))
def test_toml_writer_round_trips_every_bench_and_example(path):
    data = tomllib.loads((ROOT / path).read_text(encoding="utf-8"))
    assert tomllib.loads(dumps(data)) == data


def test_toml_writer_special_values():
    data = {"a": math.inf, "b": -math.inf, "k.e y": "x\"y", "t": {"u": [1, 2.5, True]}, "arr": [{"x": 1}, {"x": 2}]}
    back = tomllib.loads(dumps(data))
    assert back == data


@pytest.mark.parametrize("name", ["tension-step-grid", "tension-pose-grid", "yang-sma-monte-carlo"])
def test_example_campaigns_validate(name):
    camp = load_campaign(ROOT / "examples" / "campaigns" / f"{name}.toml", version="t")
    sizes = {"tension-step-grid": 16, "tension-pose-grid": 8, "yang-sma-monte-carlo": 32}
    assert len(camp.points) == sizes[name]
    if name == "yang-sma-monte-carlo":
        mu = [p.axes["preset.friction_coefficient"] for p in camp.points]
        assert 0.8 < min(mu) < 1.0 < max(mu) < 1.25 and len(set(mu)) == 32


def test_an_aborted_run_is_a_row_with_its_status_and_counts_as_complete(tmp_path):
    from host.campaign.worker import completed_row, run_point

    text = HEAD.replace("seeds = [0, 1]", "seeds = [3]") + \
        '[[campaign.vary]]\ntarget = "sequence.steps.step.timeout_s"\nvalues = [0.3]\n'
    camp = load_campaign(write(tmp_path, text), version="t")
    (point,) = camp.points
    out = tmp_path / "out"
    row = run_point(point.payload(), str(out), None, False)
    assert row["status"] == "aborted" and "timeout" in row["reason"]
    assert row["sequence.steps.step.timeout_s"] == 0.3 and row["seed"] == 3
    assert completed_row(out, point.key) == row                   # a rerun skips it: its row is the result
    assert (out / "runs" / point.key / "summary.json").is_file()
    assert not list((out / "incomplete").iterdir())               # staged, then moved in one rename


def test_out_dir_never_takes_a_recorded_run_or_another_campaign(tmp_path):
    from host.campaign.execute import CampaignDirError, check_out_dir

    run = tmp_path / "run"
    run.mkdir()
    (run / "summary.json").write_text("{}")
    with pytest.raises(CampaignDirError, match="recorded run"):
        check_out_dir(run, "t")
    other = tmp_path / "other"
    other.mkdir()
    (other / "campaign.json").write_text('{"spec": {"name": "someone-else"}}')
    with pytest.raises(CampaignDirError, match="holds campaign 'someone-else'"):
        check_out_dir(other, "t")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(CampaignDirError, match="not empty"):
        check_out_dir(foreign, "t")
    check_out_dir(tmp_path / "new", "t")          # absent: fine


def test_campaign_plots_and_report_name_the_worst_runs(tmp_path):
    """Synthetic rows (no runs): the plots each metric gets, and the report's failed and worst runs."""
    import json

    from host.campaign.plots import make_campaign_plots
    from host.campaign.report import campaign_page
    from host.campaign.results import write_tables

    spec = {"name": "syn", "vary": [{"target": "sequence.steps.s.settle_s", "values": [1.0, 2.0]}],
            "sample": [{"target": "preset.modulus_scale", "distribution": "uniform", "low": 0.5, "high": 0.6,
                        "samples": 5, "seed": 1}], "metrics": ["k*"], "seeds": [0]}
    rows = []
    for i in range(10):
        rows.append({"index": i, "key": f"key{i:02d}", "seed": 0, "sample": i % 5, "status": "completed", "reason": "",
                     "sequence.steps.s.settle_s": 1.0 + (i // 5), "preset.modulus_scale": 0.5 + 0.02 * (i % 5),
                     "k_a": 10.0 + i * 0.1 + (50.0 if i == 7 else 0.0), "k_b": 3.0 - 0.01 * i, "other": 1.0})
    rows.append({"index": 10, "key": "key10", "seed": 0, "sample": 0, "status": "aborted", "reason": "timeout",
                 "sequence.steps.s.settle_s": 1.0, "preset.modulus_scale": 0.5})
    write_tables(tmp_path, rows, ["sequence.steps.s.settle_s", "preset.modulus_scale"])
    (tmp_path / "campaign.json").write_text(json.dumps({"spec": spec, "runs": [{}] * 11}))
    made = {p.name for p in make_campaign_plots(tmp_path, spec)}
    assert made == {"k_a__vs__sequence.steps.s.settle_s.png", "k_b__vs__sequence.steps.s.settle_s.png",
                    "hist__k_a.png", "hist__k_b.png", "k_a__vs__preset.modulus_scale.png",
                    "k_b__vs__preset.modulus_scale.png"}          # "other" is not chosen (k*), nor constant
    page = campaign_page(tmp_path)
    assert "| 10 | runs/key10 | aborted | timeout |" in page
    worst = page.split("## Worst runs")[1].splitlines()[3]
    assert worst.startswith("| k_a | 7 | runs/key07 | 60.7 |")       # the outlier, named first
