"""One validator for TOML tables: a declarative description of a table's keys, checked with ``path:line`` errors.

    ROBOT = {
        "length": Key("number", unit="m", lo=0.0, lo_open=True, help="rod length"),
        "n_steps": Key("int", 100, lo=1, hi=100_000),
        "rod_model": Key("text", "cosserat", choices=("cosserat", "kirchhoff")),
        "gravity": Key("numbers", length=3, unit="m/s^2"),
        "tendons": Key("tables", keys={"offset": Key("number", unit="m", lo=0.0), ...}),
    }
    values = check_table(doc, (), doc.data, ROBOT)     # {"length": 0.3, "n_steps": 100, ...}

Every error is a :class:`protocol.tomlfile.FileError` reading ``path:line: <table>.<key>: message``: an
unknown key (listing the known ones), a missing required key (at the table's line), a wrong type, a number
outside its range (NaN and infinities are never numbers here), a text outside its choices.

Files read key by key (the simulator's ``[devices.model]``, ``[plant]``, ``[faults]`` tables, a tracker's
``[devices.tracker]``) use :class:`Table`, the same checks one call at a time, with :meth:`Table.done`
refusing any key that was not read.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from protocol.tomlfile import FileError, TomlFile

REQUIRED = object()
"""``Key(default=REQUIRED)``: the key must be given."""

KINDS = ("number", "int", "text", "bool", "numbers", "table", "tables", "any")


@dataclass(frozen=True)
class Key:
    """One key of a table.

    kind: ``number`` (finite int or float, returned as float), ``int`` (a TOML integer), ``text`` (a
    non-empty string), ``bool``, ``numbers`` (a list of finite numbers, returned as a tuple of floats),
    ``table`` (a subtable, checked against ``keys`` when given), ``tables`` (an array of tables, each
    checked against ``keys``), ``any`` (taken as it is).  ``default`` is returned when the key is absent;
    ``REQUIRED`` makes it an error.  ``lo``/``hi`` bound a number, an int or every item of ``numbers``
    (inclusive, or exclusive with ``lo_open``/``hi_open``); ``choices`` restricts a text; ``length`` fixes
    the item count of ``numbers`` (else one or more).  ``unit`` is shown in messages; ``help`` documents.
    """

    kind: str = "number"
    default: object = REQUIRED
    unit: str = ""
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()
    length: int | None = None
    keys: Mapping[str, Key] | None = None
    help: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"Key kind {self.kind!r} is not one of {', '.join(KINDS)}")


def _fmt(v) -> str:
    return str(v) if isinstance(v, int) else f"{v:g}"


def _is_number(v) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)


def fail(doc: TomlFile | None, at: tuple, detail: str) -> FileError:
    """The FileError for the key at ``at`` of ``doc`` (the file's first line for the top-level table; a table
    built in code, without a file, is named ``<table>``)."""
    if doc is None:
        return FileError("<table>", None, detail)
    return FileError(doc.path, doc.line_of(at) or (1 if not at else None), detail)


def _range_error(value, key: Key) -> str | None:
    """Why ``value`` is outside the key's range, or None."""
    below = value <= key.lo if key.lo_open else value < key.lo
    above = value >= key.hi if key.hi_open else value > key.hi
    if not (below or above):
        return None
    unit = f" {key.unit}" if key.unit else ""
    if math.isinf(key.hi):
        return f"{_fmt(value)}{unit} must be {'>' if key.lo_open else '>='} {_fmt(key.lo)}{unit}"
    if math.isinf(key.lo):
        return f"{_fmt(value)}{unit} must be {'<' if key.hi_open else '<='} {_fmt(key.hi)}{unit}"
    return (f"{_fmt(value)}{unit} outside {'(' if key.lo_open else '['}{_fmt(key.lo)}, {_fmt(key.hi)}"
            f"{')' if key.hi_open else ']'}{unit}")


def check_value(doc: TomlFile | None, at: tuple, label: str, value, key: Key):
    """``value`` (present in the file at ``at``) checked against ``key`` and converted; FileError named ``label``."""
    unit = f" ({key.unit})" if key.unit else ""
    kind = key.kind
    if kind in ("number", "int"):
        if kind == "int" and (isinstance(value, bool) or not isinstance(value, int)):
            raise fail(doc, at, f"{label}: expected an integer{unit}, got {value!r}")
        if not _is_number(value):
            raise fail(doc, at, f"{label}: expected a number{unit}, got {value!r}")
        why = _range_error(value, key)
        if why:
            raise fail(doc, at, f"{label}: {why}")
        return float(value) if kind == "number" else value
    if kind == "text":
        if not isinstance(value, str) or not value:
            raise fail(doc, at, f"{label}: expected a non-empty string, got {value!r}")
        if key.choices and value not in key.choices:
            raise fail(doc, at, f"{label}: {value!r} is not one of {', '.join(map(str, key.choices))}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise fail(doc, at, f"{label}: expected true or false, got {value!r}")
        return value
    if kind == "numbers":
        return _check_numbers(doc, at, label, value, key)
    if kind == "table":
        if not isinstance(value, dict):
            raise fail(doc, at, f"{label}: expected a table, got {value!r}")
        return check_table(doc, at, value, key.keys, label) if key.keys is not None else value
    if kind == "tables":
        if not isinstance(value, list) or any(not isinstance(x, dict) for x in value):
            raise fail(doc, at, f"{label}: expected an array of tables ([[{label}]])")
        if key.keys is None:
            return value
        return [check_table(doc, (*at, i), x, key.keys, f"{label}[{i}]") for i, x in enumerate(value)]
    return value


def _check_numbers(doc, at: tuple, label: str, value, key: Key) -> tuple[float, ...]:
    unit = f" ({key.unit})" if key.unit else ""
    count = f"{key.length} numbers" if key.length is not None else "a non-empty list of numbers"
    if (not isinstance(value, list) or not value or (key.length is not None and len(value) != key.length)
            or not all(_is_number(x) for x in value)):
        raise fail(doc, at, f"{label}: expected {count}{unit}, got {value!r}")
    for i, x in enumerate(value):
        why = _range_error(x, key)
        if why:
            raise fail(doc, at, f"{label}[{i}]: {why}")
    return tuple(float(x) for x in value)


def key_label(table_label: str, key: str) -> str:
    """``table.key`` (just ``key`` in the top-level table)."""
    return f"{table_label}.{key}" if table_label else key


def check_unknown(doc: TomlFile | None, keypath: tuple, raw: dict, known, label: str) -> None:
    """FileError at the first key of ``raw`` not in ``known``, listing the known ones."""
    for k in raw:
        if k not in known:
            where = f"{label}: unknown key" if label else "unknown key"
            raise fail(doc, (*keypath, k), f"{where} {k!r} (known: {', '.join(known) or 'none'})")


def check_table(doc: TomlFile | None, keypath: tuple, raw, keys: Mapping[str, Key], label: str | None = None) -> dict:
    """Every key of ``keys`` checked in ``raw`` (the table at ``keypath`` of ``doc``): its values, defaults
    filled in, in the order of ``keys``.  ``label`` names the table in messages (default: its dotted path)."""
    label = table_label(keypath) if label is None else label
    if not isinstance(raw, dict):
        raise fail(doc, keypath, f"{label or 'file'}: expected a table, got {raw!r}")
    check_unknown(doc, keypath, raw, tuple(keys), label)
    out = {}
    for name, key in keys.items():
        if name in raw:
            out[name] = check_value(doc, (*keypath, name), key_label(label, name), raw[name], key)
        elif key.default is REQUIRED:
            where = f"{label}: missing" if label else "missing"
            raise fail(doc, keypath, f"{where} required key {name!r}" + (f" ({key.help})" if key.help else ""))
        else:
            out[name] = key.default
    return out


def table_label(keypath: tuple) -> str:
    """``devices[3].model`` for the keypath ``("devices", 3, "model")``."""
    return "".join(f"[{k}]" if isinstance(k, int) else f".{k}" for k in keypath).lstrip(".")


class Table:
    """One raw TOML table read key by key with the checks of :func:`check_value`; every error names
    ``path:line``.  :meth:`done` refuses the keys that were never read.

        t = Table(bench.source, ("devices", 3, "model"), entry.model)
        kt = t.number("torque_constant_nm_a", 0.0234, lo=0.0, hi=10.0)
        kind = t.choice("type", "dc", ("dc", "stepper"))
        t.done()        # any key not read: "unknown key ... (known: ...)"
    """

    def __init__(self, doc: TomlFile | None, keypath: tuple, raw: dict | None) -> None:
        self.doc = doc
        self.keypath = tuple(keypath)
        self.raw = raw if raw is not None else {}
        self.read: set[str] = set()
        if not isinstance(self.raw, dict):
            raise self.error((), f"{self.label}: expected a table, got {type(self.raw).__name__}")

    @property
    def label(self) -> str:
        return table_label(self.keypath)

    def error(self, key: tuple | str, detail: str) -> FileError:
        keys = (key,) if isinstance(key, str) else tuple(key)
        return fail(self.doc, (*self.keypath, *keys), detail)

    def get(self, key: str, default):
        """The raw value (unchecked), marked as read."""
        self.read.add(key)
        return self.raw.get(key, default)

    def value(self, name: str, key: Key):
        """The value of ``name`` checked against ``key`` (its default when absent)."""
        self.read.add(name)
        if name not in self.raw:
            if key.default is REQUIRED:
                raise self.error((), f"{self.label}: missing required key {name!r}")
            return key.default
        return check_value(self.doc, (*self.keypath, name), key_label(self.label, name), self.raw[name], key)

    def check(self, keys: Mapping[str, Key]) -> dict:
        """Several keys at once: ``{name: value}`` in the order of ``keys``."""
        return {name: self.value(name, key) for name, key in keys.items()}

    def number(self, key: str, default: float | None, lo: float = -math.inf, hi: float = math.inf) -> float:
        v = self.value(key, Key("number", REQUIRED if default is None else default, lo=lo, hi=hi))
        return float(v)

    def integer(self, key: str, default: int | None, lo: int, hi: int) -> int:
        """A number with an integral value (``3`` or ``3.0``) in [lo, hi]."""
        v = self.number(key, default, lo, hi)
        if v != int(v):
            raise self.error(key, f"{key_label(self.label, key)}: expected an integer, got {self.raw[key]!r}")
        return int(v)

    def text(self, key: str, default: str | None) -> str:
        return self.value(key, Key("text", REQUIRED if default is None else default))

    def choice(self, key: str, default: str | None, options: tuple[str, ...]) -> str:
        v = self.text(key, default)
        if v not in options:
            raise self.error(key, f"{key_label(self.label, key)}: {v!r} is not one of {', '.join(options)}")
        return v

    def flag(self, key: str, default: bool) -> bool:
        return self.value(key, Key("bool", default))

    def vector(self, key: str, default: tuple, length: int) -> tuple[float, ...]:
        return tuple(float(x) for x in self.value(key, Key("numbers", tuple(default), length=length)))

    def table(self, key: str) -> Table:
        self.read.add(key)
        return Table(self.doc, (*self.keypath, key), self.raw.get(key, {}))

    def tables(self, key: str) -> list[Table]:
        return [Table(self.doc, (*self.keypath, key, i), x)
                for i, x in enumerate(self.value(key, Key("tables", [])))]

    def done(self) -> None:
        check_unknown(self.doc, self.keypath, self.raw, tuple(sorted(self.read)), self.label)
