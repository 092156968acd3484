"""A recorded run is never replaced by accident: ``vsbench run --out DIR`` and ``vsbench hil --out DIR`` into
a directory that already holds a run exit 2 naming it and leave every file byte for byte as it was;
``--force`` replaces it."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from host.rundir import RECORD_FILES, RunDir, RunDirExistsError

ROOT = Path(__file__).resolve().parents[2]


def digest_tree(path: Path) -> dict[str, str]:
    """sha256 of every file under ``path``, by relative path (also catches files added or removed)."""
    return {str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(path.rglob("*")) if p.is_file()}


def hold_sequence(tmp_path: Path, name: str = "hold") -> Path:
    bench = (ROOT / "benches" / "isbister-endoscope.toml").as_posix()
    p = tmp_path / f"{name}.toml"
    p.write_text(f'[sequence]\nname = "{name}"\nbench = "{bench}"\n\n[[steps]]\ntype = "hold"\nduration_s = 0.2\n')
    return p


def test_a_second_run_into_a_recorded_run_exits_2_and_changes_no_byte(tmp_path, capsys):
    from host.cli.main import main

    seq = hold_sequence(tmp_path)
    out = tmp_path / "run"
    assert main(["run", str(seq), "--out", str(out), "--quiet", "--no-plots"]) == 0
    first = digest_tree(out)
    assert set(RECORD_FILES) <= set(first)
    first_summary = json.loads((out / "summary.json").read_text())
    capsys.readouterr()

    assert main(["run", str(seq), "--out", str(out), "--quiet", "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert str(out) in err and "already holds a recorded run" in err and "--force" in err
    assert digest_tree(out) == first

    # --force replaces it (another seed, so other sensor noise: other signals)
    assert main(["run", str(seq), "--out", str(out), "--quiet", "--no-plots", "--force", "--seed", "1"]) == 0
    second = digest_tree(out)
    assert set(RECORD_FILES) <= set(second)
    assert second["signals.csv"] != first["signals.csv"]
    assert json.loads((out / "summary.json").read_text())["completed"] is first_summary["completed"] is True


def test_one_record_file_is_enough_to_refuse(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "events.jsonl").write_text('{"kind": "x"}\n')
    before = digest_tree(out)
    with pytest.raises(RunDirExistsError) as info:
        RunDir(out)
    assert info.value.files == ["events.jsonl"]
    assert digest_tree(out) == before
    RunDir(tmp_path / "empty-is-fine").close()            # an empty or absent directory is not a run
    (tmp_path / "e").mkdir()
    RunDir(tmp_path / "e").close()


def test_vsbench_hil_refuses_a_recorded_run_before_starting_anything(tmp_path, capsys):
    import argparse

    from host.cli import cmd_hil

    seq = hold_sequence(tmp_path)
    run = tmp_path / "hil" / "run"
    run.mkdir(parents=True)
    (run / "summary.json").write_text('{"ok": true}\n')
    before = digest_tree(tmp_path / "hil")
    parser = argparse.ArgumentParser()
    cmd_hil.add_arguments(parser)
    assert cmd_hil.run(parser.parse_args([str(seq), "--out", str(tmp_path / "hil")])) == 2
    err = capsys.readouterr().err
    assert str(run) in err and "already holds a recorded run" in err
    assert digest_tree(tmp_path / "hil") == before
