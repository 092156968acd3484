"""Sequence files are validated against the bench before anything is sent: file:line errors naming the
step and field; the CLI refuses them with exit 2 and sends nothing on the bus."""
from __future__ import annotations

import textwrap

import can
import hostfake
import pytest

from host.sequence import Ref, load_sequence
from protocol.tomlfile import FileError

HEAD = """\
[sequence]
name = "t"
bench = "fake-bench.toml"
"""


def write(tmp_path, body: str):
    hostfake.write_bench(tmp_path)
    p = tmp_path / "seq.toml"
    p.write_text(HEAD + textwrap.dedent(body))
    return p


def line_of(path, needle: str) -> int:
    return next(i for i, ln in enumerate(path.read_text().splitlines(), 1) if needle in ln)


def refused(path) -> FileError:
    with pytest.raises(FileError) as info:
        load_sequence(path)
    return info.value


def test_valid_sequence_fills_defaults_and_binds_sweep_variables(tmp_path):
    p = write(tmp_path, """
        [[steps]]
        type = "sweep"
        variable = "i"
        values = [0.0, 1.0]
          [[steps.steps]]
          type = "stiffen"
          method = "sma"
          current_a = "$i"
        [[steps]]
        type = "hold"
        duration_s = 1.5
        """)
    seq, bench = load_sequence(p)
    sweep, hold = seq.steps
    assert sweep.children[0].fields["current_a"] == Ref("i")
    assert sweep.children[0].fields["roles"] == ["sma:1", "sma:2"]      # default: every SMA driver
    assert sweep.children[0].fields["settle_s"] == 5.0
    assert hold.fields["duration_s"] == 1.5 and hold.label == "2"
    assert sweep.children[0].label == "1.1"
    stiffen_line = line_of(p, 'type = "stiffen"') - 1
    assert sweep.children[0].where == f"{p}:{stiffen_line}"


def test_unknown_step_type_names_line_and_step(tmp_path):
    p = write(tmp_path, """
        [[steps]]
        type = "hold"
        duration_s = 1.0
        [[steps]]
        type = "levitate"
        name = "up"
        """)
    e = refused(p)
    assert e.line == line_of(p, '"levitate"')
    assert "step 2" in str(e) and "unknown step type 'levitate'" in str(e)
    assert str(e).startswith(f"{p}:{e.line}:")


def test_missing_field_names_step_and_field(tmp_path):
    p = write(tmp_path, """
        [[steps]]
        type = "hold"
        name = "wait"
        """)
    e = refused(p)
    assert "step 1 (hold 'wait')" in str(e) and "missing field 'duration_s'" in str(e)
    assert e.line == line_of(p, "[[steps]]")


def test_out_of_range_value_against_device_limits(tmp_path):
    # sma1 is configured max_current = 2.5 A on the bench, sma2 has the spec default 2.5 A
    p = write(tmp_path, """
        [[steps]]
        type = "stiffen"
        method = "sma"
        current_a = 3.0
        """)
    e = refused(p)
    assert e.line == line_of(p, "current_a") and "field current_a" in str(e) and "outside [0, 2.5]" in str(e)
    p = write(tmp_path, """
        [[steps]]
        type = "move"
        [steps.setpoints]
        "rod:1:1" = 0.2
        """)
    e = refused(p)
    assert e.line == line_of(p, '"rod:1:1"') and "outside [-0.05, 0.05]" in str(e)


def test_out_of_range_sweep_value_is_found_in_a_nested_step(tmp_path):
    p = write(tmp_path, """
        [[steps]]
        type = "sweep"
        variable = "a"
        values = [1.0]
          [[steps.steps]]
          type = "hold"
          duration_s = 1.0
        [[steps]]
        type = "sweep"
        variable = "p"
        values = [100000.0, 400000.0]
          [[steps.steps]]
          type = "hold"
          duration_s = 1.0
          [[steps.steps]]
          type = "set_pressures"
          pressures = { "pam:c1" = "$p" }
        """)
    e = refused(p)
    assert "step 2.2 (set_pressures)" in str(e) and "400000" in str(e) and "[0, 300000]" in str(e)
    assert e.line == line_of(p, '"pam:c1" = "$p"')     # nested arrays counted per parent


def test_unknown_field_role_and_unbound_variable(tmp_path):
    e = refused(write(tmp_path, """
        [[steps]]
        type = "hold"
        duration_s = 1.0
        speed = 3
        """))
    assert "unknown field 'speed'" in str(e)
    e = refused(write(tmp_path, """
        [[steps]]
        type = "set_pressures"
        pressures = { "pam:c9" = 1000.0 }
        """))
    assert "no device with role or name 'pam:c9'" in str(e) and "pam:c1" in str(e)
    e = refused(write(tmp_path, """
        [[steps]]
        type = "hold"
        duration_s = "$t"
        """))
    assert "'$t' names no enclosing sweep/repeat variable" in str(e)
    e = refused(write(tmp_path, """
        [[steps]]
        type = "wait_until"
        signal = "sma:1.colour"
        op = "<"
        value = 1.0
        """))
    assert "no status signal 'colour'" in str(e) and "temperature" in str(e)


def test_toml_syntax_error_and_code_is_never_executed(tmp_path):
    e = refused(write(tmp_path, """
        [[steps]]
        type = "hold"
        duration_s = __import__("os").system("echo hi")
        """))
    assert "TOML syntax error" in str(e) and e.line == 7


def test_cli_refuses_bad_sequence_and_sends_nothing(tmp_path, capsys):
    from host.cli.main import main

    p = write(tmp_path, """
        [[steps]]
        type = "stiffen"
        method = "sma"
        current_a = -1.0
        """)
    channel = f"seqval-{id(tmp_path)}"
    listener = can.Bus(interface="virtual", channel=channel)
    try:
        code = main(["run", str(p), "--interface", "virtual", "--channel", channel, "--out", str(tmp_path / "run")])
        assert code == 2
        err = capsys.readouterr().err
        assert f"{p}:{line_of(p, 'current_a')}:" in err and "field current_a" in err
        assert listener.recv(timeout=0.3) is None            # nothing was sent
        assert not (tmp_path / "run").exists()
    finally:
        listener.shutdown()


@pytest.mark.parametrize("value", ["0", "-1", "601", "nan"])
def test_cli_refuses_a_bad_device_wait_and_sends_nothing(tmp_path, capsys, value):
    from host.cli.main import main

    p = write(tmp_path, """
        [[steps]]
        type = "hold"
        duration_s = 0.1
        """)
    channel = f"seqwait-{id(tmp_path)}"
    listener = can.Bus(interface="virtual", channel=channel)
    try:
        code = main(["run", str(p), "--interface", "virtual", "--channel", channel, "--wait-devices", value,
                     "--out", str(tmp_path / "run")])
        assert code == 2
        assert f"--wait-devices {value}: must be in (0, 600] s" in capsys.readouterr().err
        assert listener.recv(timeout=0.3) is None
        assert not (tmp_path / "run").exists()
    finally:
        listener.shutdown()


def test_tip_target_solved_by_the_model_inverse_before_the_run(tmp_path):
    from protocol.bench_file import load_bench

    root = __import__("pathlib").Path(__file__).resolve().parents[2]
    bench = load_bench(root / "benches" / "yang-sma.toml")
    p = tmp_path / "tip.toml"
    p.write_text(HEAD + '[[steps]]\ntype = "move"\nname = "reach"\ntip = [-0.18, 0.0, 0.855]\n'
                        '[[steps]]\ntype = "move"\nname = "far"\ntip = [-0.6, 0.0, 0.3]\n')
    e = refused_with(p, bench)
    assert e.line == line_of(p, "tip = [-0.6") and "step 2 (move 'far'): field tip" in str(e)
    p.write_text(HEAD + '[[steps]]\ntype = "move"\nname = "reach"\ntip = [-0.18, 0.0, 0.855]\n')
    seq, _ = load_sequence(p, bench=bench)
    sp = seq.steps[0].fields["tip_setpoints"]
    assert sorted(sp) == [f"rod:{m}:{j}" for m in (1, 2) for j in (1, 2, 3)]
    for m in (1, 2):        # Eq. (6): the displacements of a module sum to zero
        assert abs(sum(sp[f"rod:{m}:{j}"] for j in (1, 2, 3))) < 1e-9
    from models.rod_driven import RodDrivenInputs, preset, solve
    tip = solve(preset("yang-sma"), RodDrivenInputs(displacements_m=tuple(sp.values()))).tip_position
    assert abs(tip[0] + 0.18) < 1e-5 and abs(tip[2] - 0.855) < 1e-5


def test_tip_target_refused_without_an_inverse(tmp_path):
    e = refused(write(tmp_path, '\n[[steps]]\ntype = "move"\ntip = [0.0, 0.0, 0.8]\n'))
    assert "field tip" in str(e) and "unknown rod-driven preset 'fake'" in str(e)


def refused_with(path, bench) -> FileError:
    with pytest.raises(FileError) as info:
        load_sequence(path, bench=bench)
    return info.value


def test_step_reference_lists_every_step(capsys):
    from host.cli.main import main
    from host.sequence import STEP_TYPES

    assert main(["run", "--steps"]) == 0
    text = capsys.readouterr().out
    for t in STEP_TYPES:
        assert f"\n{t}" in text
    assert "current_a (A) [required]" in text
