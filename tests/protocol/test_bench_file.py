"""Bench files: validated against the device spec with file:line errors."""
from __future__ import annotations

import pytest

from protocol.bench_file import parse_bench
from protocol.tomlfile import FileError, TomlFile

GOOD = """\
[bench]
name = "t"
robot = "rod-driven"
preset = "yang-sma"

[[devices]]
name = "rod11"
class = "motor"
node = 0
role = "rod:1:1"
[devices.params]
max_velocity = 0.01

[[devices]]
name = "sma1"
class = "sma"
node = 0
watchdog_timeout_s = 0.2
"""


def parse(text):
    return parse_bench(TomlFile.parse(text, "b.toml"))


def test_good_bench_parses_with_spec_defaults():
    b = parse(GOOD)
    m = b.device("rod11")
    assert (m.device_class, m.node, m.role, m.status_period_s, m.watchdog_timeout_s) == (
        "motor",
        0,
        "rod:1:1",
        0.01,
        0.1,
    )
    assert m.params == {"max_velocity": 0.01}
    assert b.by_role("rod:1:1") is m and b.device("sma1").watchdog_timeout_s == 0.2


@pytest.mark.parametrize("change, line, words", [
    (("node = 0\nrole", "node = 16\nrole"), 9, "node 16"),
    (('class = "sma"', 'class = "servo"'), 16, "class 'servo'"),
    (("max_velocity = 0.01", "max_velocity = 5.0"), 12, "max_velocity"),
    (("max_velocity = 0.01", "top_speed = 1"), 12, "unknown motor parameter 'top_speed'"),
    (("watchdog_timeout_s = 0.2", "watchdog_timeout_s = 0.01"), 18, "must exceed the host heartbeat"),
    (('name = "sma1"', 'name = "rod11"'), 15, "used twice"),
    (('role = "rod:1:1"', 'role = "rod:1:1"\ncolour = 3'), 11, "unknown key 'colour'"),
    (('robot = "rod-driven"', 'robot = "rod-driven"\nrobto = 1'), 4, "bench: unknown key 'robto' (known: name,"),
    (('preset = "yang-sma"', 'preset = "yang-sma"\n[host]\ncontrol_rate = 50'), 6,
     "host: unknown key 'control_rate' (known: heartbeat_period_s, control_rate_hz"),
    (('preset = "yang-sma"', 'preset = "yang-sma"\n[host]\ncontrol_rate_hz = nan'), 6,
     "host.control_rate_hz: expected a number, got nan"),
    (('name = "t"\n', ''), 1, "bench: missing required key 'name'"),
])
def test_bad_bench_errors_name_file_line_and_field(change, line, words):
    with pytest.raises(FileError) as exc:
        parse(GOOD.replace(*change))
    assert str(exc.value).startswith(f"b.toml:{line}:"), str(exc.value)
    assert words in str(exc.value)


def test_duplicate_node_and_syntax_error():
    with pytest.raises(FileError, match="motor node 0 already used by rod11"):
        parse(GOOD + '\n[[devices]]\nname = "rod12"\nclass = "motor"\nnode = 0\n')
    with pytest.raises(FileError, match=r"^b.toml:3: TOML syntax error"):
        parse("[bench]\nname = 'x'\nrobot = \n")


def test_missing_file_is_named(tmp_path):
    from protocol.bench_file import load_bench

    with pytest.raises(FileError, match="nope.toml:\\?: file not found"):
        load_bench(tmp_path / "nope.toml")
