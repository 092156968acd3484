"""`vsbench hil SEQUENCE` (host/cli/cmd_hil.py): one HIL run from the command line, and its usage errors."""
from __future__ import annotations

import argparse

import pytest

from hil.conftest import need_bench, need_runner, need_simulator
from hil.scenario import SEQUENCES

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)


def parse(*argv: str) -> argparse.Namespace:
    from host.cli import cmd_hil

    parser = argparse.ArgumentParser(prog="vsbench hil")
    cmd_hil.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_vsbench_hil_runs_a_sequence_against_the_simulator_process(capsys, tmp_path):
    from host.cli import cmd_hil

    need_simulator()
    need_runner()
    need_bench("pam-manipulator")
    rc = cmd_hil.run(parse(str(SEQUENCES / "pam-pressure-hold.toml"), "--out", str(tmp_path)))
    out = capsys.readouterr().out
    assert rc == 0, out
    assert out.startswith("completed: pam-pressure-hold.toml on pam-manipulator.toml over udp_multicast")
    assert "kernel socket drops: simulator" in out and "independent listener:" in out
    assert "simulator plant: 0 failed model solves\n" in out            # its plant report, merged
    assert (tmp_path / "run" / "summary.json").exists()


def test_vsbench_hil_usage_errors_name_the_file_and_exit_2(capsys, tmp_path):
    from host.cli import cmd_hil

    assert cmd_hil.run(parse(str(tmp_path / "missing.toml"))) == 2
    assert "missing.toml not found" in capsys.readouterr().err
    seq = tmp_path / "s.toml"
    seq.write_text("[sequence]\nname = 'x'\n")
    assert cmd_hil.run(parse(str(seq))) == 2
    assert "no [sequence] bench" in capsys.readouterr().err
    assert cmd_hil.run(parse(str(SEQUENCES / "pam-pressure-hold.toml"), "--faults", str(tmp_path / "f.toml"))) == 2
    assert "faults file" in capsys.readouterr().err
