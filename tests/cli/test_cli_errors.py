"""Bad input to any command: one line ``vsbench <command>: error: ...`` on stderr naming what is wrong, exit 2,
nothing on stdout and no traceback (host/cli/errors.py)."""
from __future__ import annotations

import pytest

from host.cli.errors import CliError, fail, reports_errors
from host.cli.main import main


def test_fail_prints_one_line_and_returns_2(capsys):
    assert fail("stop", "--timeout must be > 0") == 2
    assert capsys.readouterr().err == "vsbench stop: error: --timeout must be > 0\n"


def test_a_cli_error_raised_deep_in_run_becomes_the_same_line(capsys):
    def helper():
        raise CliError("bench.toml:3: no such device")

    @reports_errors("firmware run")
    def run(args) -> int:
        helper()
        return 0

    assert run(None) == 2
    assert capsys.readouterr().err == "vsbench firmware run: error: bench.toml:3: no such device\n"


@pytest.mark.parametrize("argv, command, says", [
    (["stop", "--interface", "virtual", "--channel", "x", "--discover", "-1"], "stop", "--discover must be >= 0"),
    (["stop", "--interface", "virtual", "--channel", "x", "--log", "stop.txt"], "stop", "unsupported log format"),
    (["stop", "--interface", "virtual", "--channel", "x", "--bench", "nosuch.toml"], "stop", "nosuch.toml"),
    (["sim", "--bench", "benches/yang-sma.toml", "--duration", "0"], "sim", "--duration 0"),
    (["sim", "--bench", "benches/yang-sma.toml", "--substep", "1"], "sim", "--substep 1"),
    (["run"], "run", "a sequence file is needed"),
    (["run", "examples/yang-sma-stiffening.toml", "--interface", "virtual"], "run", "--interface needs --channel"),
    (["run", "nosuch.toml"], "run", "nosuch.toml"),
    (["hil", "nosuch.toml"], "hil", "sequence file nosuch.toml not found"),
    (["view", "--port", "70000"], "view", "--port 70000"),
    (["budget", "--bench", "benches/yang-sma.toml", "--baud", "1"], "budget", "--baud 1"),
    (["log", "decode", "nosuch.blf"], "log decode", "nosuch.blf"),
    (["monitor", "--interface", "udp_multicast", "--channel", "239.1.2.3"], "monitor", "ff11::/16"),
    (["report", "nosuch-dir"], "report", "nosuch-dir"),
    (["campaign", "a.toml", "b.toml"], "campaign", "expected one campaign file, got 2"),
])
def test_bad_input_is_one_error_line_and_exit_2(capsys, monkeypatch, tmp_path, argv, command, says):
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    monkeypatch.chdir(root)
    argv = [str(tmp_path / a) if a == "stop.txt" else a for a in argv]
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == "" and "Traceback" not in err
    assert err.startswith(f"vsbench {command}: error: ") and says in err and err.count("\n") == 1, err
