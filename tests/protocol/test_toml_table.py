"""The TOML table validator: declared keys checked with ``path:line: <table>.<key>: message`` errors."""
from __future__ import annotations

import math

import pytest

from protocol.toml_table import REQUIRED, Key, Table, check_table
from protocol.tomlfile import FileError, TomlFile

TEXT = """\
name = "rig"
length = 0.3

[rod]
n_steps = 50
model = "cosserat"
gravity = [0.0, 0.0, -9.81]
stiff = true

[[tendons]]
offset = 0.006

[[tendons]]
offset = 0.007
"""

TENDON = {"offset": Key("number", unit="m", lo=0.0, hi=0.05), "angle": Key("number", 0.0)}
ROD = {
    "n_steps": Key("int", 100, lo=1, hi=1000),
    "model": Key("text", "cosserat", choices=("cosserat", "kirchhoff")),
    "gravity": Key("numbers", (0.0, 0.0, 0.0), unit="m/s^2", length=3),
    "stiff": Key("bool", False),
}
SCHEMA = {
    "name": Key("text"),
    "length": Key("number", unit="m", lo=0.0, lo_open=True),
    "rod": Key("table", keys=ROD),
    "tendons": Key("tables", keys=TENDON),
    "note": Key("text", default=None),
}


def check(text: str, schema=SCHEMA) -> dict:
    doc = TomlFile.parse(text, "r.toml")
    return check_table(doc, (), doc.data, schema)


def line_of(text: str, fragment: str) -> int:
    return next(i for i, ln in enumerate(text.splitlines(), start=1) if fragment in ln)


def test_good_table_gives_converted_values_and_defaults():
    v = check(TEXT)
    assert v["name"] == "rig" and v["length"] == 0.3 and v["note"] is None
    assert v["rod"] == {"n_steps": 50, "model": "cosserat", "gravity": (0.0, 0.0, -9.81), "stiff": True}
    assert isinstance(v["rod"]["n_steps"], int) and isinstance(v["rod"]["gravity"], tuple)
    assert v["tendons"] == [{"offset": 0.006, "angle": 0.0}, {"offset": 0.007, "angle": 0.0}]


@pytest.mark.parametrize("old, new, fragment, words", [
    ("n_steps = 50", "n_steps = 50\ncolour = 3", "colour = 3",
     "r.toml:{line}: rod: unknown key 'colour' (known: n_steps, model, gravity, stiff)"),
    ("n_steps = 50", "n_steps = 5000", "n_steps", "r.toml:{line}: rod.n_steps: 5000 outside [1, 1000]"),
    ("n_steps = 50", "n_steps = 50.0", "n_steps", "r.toml:{line}: rod.n_steps: expected an integer, got 50.0"),
    ("n_steps = 50", "n_steps = true", "n_steps", "rod.n_steps: expected an integer, got True"),
    ('model = "cosserat"', 'model = "euler"', "model", "rod.model: 'euler' is not one of cosserat, kirchhoff"),
    ('model = "cosserat"', 'model = ""', "model", "rod.model: expected a non-empty string, got ''"),
    ("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, -9.81]", "gravity",
     "rod.gravity: expected 3 numbers (m/s^2), got [0.0, -9.81]"),
    ("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, nan, -9.81]", "gravity", "rod.gravity: expected 3 numbers"),
    ("stiff = true", 'stiff = "yes"', "stiff", "rod.stiff: expected true or false, got 'yes'"),
    ("length = 0.3", "length = 0", "length", "r.toml:{line}: length: 0 m must be > 0 m"),
    ("length = 0.3", "length = inf", "length", "r.toml:{line}: length: expected a number (m), got inf"),
    ("length = 0.3", "length = nan", "length", "length: expected a number (m), got nan"),
    ("length = 0.3", 'length = "long"', "length", "length: expected a number (m), got 'long'"),
    ("offset = 0.007", "offset = 0.07", "offset = 0.07",
     "r.toml:{line}: tendons[1].offset: 0.07 m outside [0, 0.05] m"),
    ("offset = 0.007", "offset = -0.001", "offset = -0.001", "tendons[1].offset: -0.001 m outside [0, 0.05] m"),
    ("offset = 0.007", "offsett = 0.007", "offsett", "tendons[1]: unknown key 'offsett' (known: offset, angle)"),
    ('name = "rig"', 'name = "rig"\nspeed = 1', "speed", "r.toml:{line}: unknown key 'speed' (known: name, length"),
    (TEXT[TEXT.index("[rod]"):TEXT.index("[[tendons]]")], "", "rod = 3", "r.toml:{line}: rod: expected a table, got 3"),
])
def test_each_bad_value_names_file_line_table_and_key(old, new, fragment, words):
    text = TEXT.replace(old, new, 1)
    if fragment == "rod = 3":
        text = text.replace("length = 0.3\n", "length = 0.3\nrod = 3\n")
    assert text != TEXT
    with pytest.raises(FileError) as exc:
        check(text)
    line = line_of(text, fragment)
    assert exc.value.line == line, str(exc.value)
    assert words.format(line=line) in str(exc.value)


def test_missing_required_key_is_reported_at_its_table():
    text = TEXT.replace('name = "rig"\n', "")
    with pytest.raises(FileError, match=r"^r.toml:1: missing required key 'name'$"):
        check(text)
    text = TEXT.replace("offset = 0.007\n", "")
    with pytest.raises(FileError) as exc:
        check(text)
    assert exc.value.line == 13 and "tendons[1]: missing required key 'offset'" in str(exc.value)


def test_ranges_open_and_closed_bounds():
    doc = TomlFile.parse("a = 1.0\nb = 2.0\n", "x.toml")
    closed = {"a": Key(lo=1.0, hi=2.0), "b": Key(lo=1.0, hi=2.0)}
    assert check_table(doc, (), doc.data, closed) == {"a": 1.0, "b": 2.0}
    with pytest.raises(FileError, match=r"x.toml:1: a: 1 outside \(1, 2\]"):
        check_table(doc, (), doc.data, {"a": Key(lo=1.0, hi=2.0, lo_open=True), "b": Key()})
    with pytest.raises(FileError, match=r"x.toml:2: b: 2 must be < 2"):
        check_table(doc, (), doc.data, {"a": Key(), "b": Key(hi=2.0, hi_open=True)})
    with pytest.raises(FileError, match=r"^x.toml:2: b: expected a non-empty list of numbers, got 2.0$"):
        check_table(doc, (), doc.data, {"a": Key(), "b": Key("numbers")})


def test_required_sentinel_and_kinds():
    assert Key().default is REQUIRED
    with pytest.raises(ValueError, match="kind 'float'"):
        Key("float")
    doc = TomlFile.parse("v = [1, 2.5]\n", "x.toml")
    assert check_table(doc, (), doc.data, {"v": Key("numbers", lo=0.0)}) == {"v": (1.0, 2.5)}
    with pytest.raises(FileError, match=r"x.toml:1: v\[1\]: 2.5 outside \[0, 2\]"):
        check_table(doc, (), doc.data, {"v": Key("numbers", lo=0.0, hi=2.0)})
    assert math.isinf(Key().hi)


def test_reader_table_checks_key_by_key_and_refuses_unread_keys():
    text = "[devices.model]\nkt = 0.5\ntype = \"dc\"\nsteps = 3.0\nextra = 1\n"
    doc = TomlFile.parse(text, "b.toml")
    t = Table(doc, ("devices", "model"), doc.data["devices"]["model"])
    assert t.number("kt", 0.1, lo=0.0, hi=1.0) == 0.5
    assert t.choice("type", "dc", ("dc", "stepper")) == "dc"
    assert t.integer("steps", 1, 0, 10) == 3            # an integral float is an integer here
    assert t.number("absent", 7.0) == 7.0 and t.flag("on", True) is True
    with pytest.raises(FileError, match=r"^b.toml:2: devices.model.kt: 0.5 outside \[0, 0.1\]$"):
        t.number("kt", 0.1, lo=0.0, hi=0.1)
    with pytest.raises(FileError, match=r"^b.toml:1: devices.model: missing required key 'k2'"):
        t.number("k2", None)
    with pytest.raises(FileError, match=r"^b.toml:5: devices.model: unknown key 'extra' \(known: absent, k2, kt"):
        t.done()


def test_reader_table_without_a_file_and_wrong_container():
    t = Table(None, ("faults",), {"rate": 2.0})
    with pytest.raises(FileError, match=r"faults.rate: 2 outside \[0, 1\]"):
        t.number("rate", 0.0, 0.0, 1.0)
    with pytest.raises(FileError, match="expected a table"):
        Table(None, ("faults",), [1, 2])
    doc = TomlFile.parse("[[p.q]]\na = 1\n[[p.q]]\na = 2\n", "y.toml")
    rows = Table(doc, ("p",), doc.data["p"]).tables("q")
    with pytest.raises(FileError, match=r"^y.toml:4: p.q\[1\].a: 2 outside \[0, 1\]"):
        [r.number("a", None, 0, 1) for r in rows]
