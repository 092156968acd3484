"""The five benches load, fit the bus budget, run, and bad simulator tables fail with file:line."""
from __future__ import annotations

from pathlib import Path

import pytest

from firmware_sim.testing import EmbeddedRig
from protocol.bench_file import load_bench
from protocol.tomlfile import FileError

ROOT = Path(__file__).resolve().parents[2]
BENCHES = {"yang-sma": "rod-driven", "sun-erem": "erem", "isbister-endoscope": "tendon",
           "twin-pivot": "twin-pivot", "pam-manipulator": "pam"}
ROLES = {
    "yang-sma": [f"rod:{m}:{j}" for m in (1, 2) for j in (1, 2, 3)] + [f"rodforce:{m}:{j}" for m in (1, 2)
                                                                      for j in (1, 2, 3)]
    + ["sma:1", "sma:2", "daq", "tracker"],
    "sun-erem": [f"{k}:{i}" for k in ("pressure", "linear", "lock") for i in (1, 2, 3)] + ["daq", "tracker"],
    "isbister-endoscope": [f"tendon:{i}" for i in range(1, 5)] + [f"tension:{i}" for i in range(1, 5)] + ["tracker"],
    "twin-pivot": [f"cable:{i}" for i in (1, 2, 3)] + [f"cabletension:{i}" for i in (1, 2, 3)] + ["tracker"],
    "pam-manipulator": ["pam:e", "pam:c1", "pam:c2", "pam:c3", "daq", "tracker"],
}


@pytest.mark.parametrize("name", sorted(BENCHES))
def test_bench_loads_runs_and_every_device_streams(name):
    bench = load_bench(ROOT / "benches" / f"{name}.toml")
    assert bench.preset == name and bench.robot == BENCHES[name]
    assert sorted(d.role for d in bench.devices) == sorted(ROLES[name])
    bench.budget().check()
    with EmbeddedRig(bench, seed=0) as rig:
        rig.start()
        rig.run(0.4)
        assert not rig.errors
        for d in bench.devices:
            hb = rig.last(d.device_class, "HEARTBEAT", d.node)
            assert hb is not None and hb["state"] == 2, d.name
            assert rig.of(d.device_class, "STATUS", d.node), d.name
        truth = rig.sim.plant.truth()
        assert truth["tip_position"].shape == (3,) and truth["shape"].shape[1] == 3


def edited(tmp_path, name, old, new):
    text = (ROOT / "benches" / f"{name}.toml").read_text()
    assert old in text
    bad = text.replace(old, new, 1)
    path = tmp_path / f"{name}.toml"
    path.write_text(bad)
    return path, bad.splitlines()


def test_unknown_model_key_names_its_line(tmp_path):
    path, lines = edited(tmp_path, "yang-sma", 'lead_m_per_rev = 0.001', 'lead_m_per_rev = 0.001\nkt_typo = 3.0')
    with pytest.raises(FileError) as err:
        EmbeddedRig(load_bench(path))
    line = next(i for i, ln in enumerate(lines, 1) if ln.startswith("kt_typo = 3.0"))
    assert f"yang-sma.toml:{line}:" in str(err.value) and "kt_typo" in str(err.value)


def test_out_of_range_plant_value_names_its_line(tmp_path):
    path, lines = edited(tmp_path, "isbister-endoscope", "offset_m = 0.008", "offset_m = -1.0")
    with pytest.raises(FileError) as err:
        EmbeddedRig(load_bench(path))
    line = next(i for i, ln in enumerate(lines, 1) if ln.startswith("offset_m = -1.0"))
    assert f"isbister-endoscope.toml:{line}:" in str(err.value) and "offset_m" in str(err.value)


def test_wrong_model_type_and_missing_role(tmp_path):
    path, lines = edited(tmp_path, "sun-erem", 'type = "stepper"', 'type = "servo"')
    with pytest.raises(FileError, match=r"sun-erem.toml:\d+: .*'servo' is not one of dc, stepper"):
        EmbeddedRig(load_bench(path))
    path, _ = edited(tmp_path, "pam-manipulator", 'role = "pam:c3"', 'role = "pam:c4"')
    with pytest.raises(FileError, match=r"role 'pam:c3'"):
        EmbeddedRig(load_bench(path))
    path, _ = edited(tmp_path, "twin-pivot", 'robot = "twin-pivot"', 'robot = "hexapod"')
    with pytest.raises(FileError, match=r"twin-pivot.toml:\d+: bench.robot: 'hexapod' has no simulator plant"):
        EmbeddedRig(load_bench(path))
