"""Load and validate a sequence file against its bench: every step and field checked, with
``path:line: step N (type 'name'): field: problem`` errors, before anything is sent.  Never executed."""
from __future__ import annotations

import math
import re
from pathlib import Path

import host.sequence.registry as registry
from host.sequence.registry import StepType
from host.sequence.schema import COMMON, REQUIRED, F, Ref, Sequence, Step
from protocol.bench_file import Bench, load_bench
from protocol.toml_table import Key, check_unknown, check_value
from protocol.tomlfile import FileError, TomlFile

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_SEQUENCE_KEYS = {"name", "bench", "description"}


def device_param(bench: Bench, entry, name: str) -> float:
    """The configured value of a device parameter: bench initial config, else the spec default."""
    if name in entry.params:
        return float(entry.params[name])
    from protocol.spec import load_spec
    p = load_spec().classes[entry.device_class].params[name]
    return float(p.default)


def find_device(bench: Bench, key: str):
    """A bench device by role, else by name (None if neither)."""
    for d in bench.devices:
        if d.role == key:
            return d
    for d in bench.devices:
        if d.name == key:
            return d
    return None


def role_suffix(entry) -> str:
    return entry.role.split(":", 1)[1] if ":" in entry.role else entry.role


def paired_motor(bench: Bench, loadcell):
    """The motor whose role has the same suffix as the load cell's (``tension:2`` <-> ``tendon:2``)."""
    suffix = role_suffix(loadcell)
    for d in bench.of_class("motor"):
        if role_suffix(d) == suffix:
            return d
    return None


def paired_loadcell(bench: Bench, motor):
    suffix = role_suffix(motor)
    for d in bench.of_class("loadcell"):
        if role_suffix(d) == suffix:
            return d
    return None


class _Validator:
    def __init__(self, doc: TomlFile, lines: TomlFile, bench: Bench) -> None:
        self.doc, self.lines, self.bench = doc, lines, bench
        from protocol.codec import get_codec
        self.codec = get_codec()

    def fail(self, keypath: tuple, detail: str) -> FileError:
        return FileError(self.doc.path, self.lines.line_of(keypath), detail)

    # -- steps -------------------------------------------------------------------------------
    def steps(self, raw, keypath: tuple, scope: dict, prefix: str) -> list[Step]:
        if not isinstance(raw, list) or not raw:
            raise self.fail(keypath, f"{'/'.join(map(str, keypath))}: expected one or more [[steps]] tables")
        return [self.step(s, (*keypath, i), scope, f"{prefix}{i + 1}") for i, s in enumerate(raw)]

    def step(self, raw, kp: tuple, scope: dict, label: str) -> Step:
        if not isinstance(raw, dict):
            raise self.fail(kp, f"step {label}: expected a table")
        stype = raw.get("type")
        name = raw.get("name") if isinstance(raw.get("name"), str) else None
        what = f"step {label}" + (f" ({stype} {name!r})" if name else f" ({stype})" if isinstance(stype, str) else "")
        step_type = self.step_type(raw, kp, what)
        spec = {**COMMON, **step_type.specs()}
        for key in raw:
            if key not in spec:
                raise self.fail((*kp, key), f"{what}: unknown field {key!r} (fields of {stype}: "
                                            f"{', '.join(k for k in spec if k != 'type')})")
        if step_type.variable is not None:
            var = raw.get(step_type.variable)
            if var is not None and (not isinstance(var, str) or not _IDENT.match(var)):
                raise self.fail((*kp, step_type.variable), f"{what}: field {step_type.variable}: {var!r} is not a "
                                                           f"name (letters, digits, _)")
        for key, f in COMMON.items():
            self.field(raw, kp, key, f, what, scope)
        values = {key: self.field(raw, kp, key, f, what, scope) for key, f in step_type.Fields.specs().items()}
        fields = step_type.Fields(**values)
        fields = step_type.check(fields, StepCheck(self, kp, what, scope, raw)) or fields
        children = []
        if step_type.nested:
            if "steps" not in raw:
                raise self.fail(kp, f"{what}: missing field 'steps' (nested [[steps.steps]] tables)")
            inner_scope = {**scope, **step_type.body_scope(fields)}
            children = self.steps(raw["steps"], (*kp, "steps"), inner_scope, f"{label}.")
        return Step(stype, name or f"{stype}{label}", fields, self.lines.where(kp), label, kp, children)

    def step_type(self, raw: dict, kp: tuple, what: str) -> StepType:
        """The registered type of a step table (and its method), or a file:line error naming the known ones."""
        stype, known = raw.get("type"), registry.types()
        if stype is None:
            raise self.fail(kp, f"{what}: missing field 'type' (one of {', '.join(known)})")
        if stype not in known:
            raise self.fail((*kp, "type"), f"{what}: unknown step type {stype!r} (known: {', '.join(known)})")
        methods = registry.methods(stype)
        if not methods:
            return registry.lookup(stype)
        method = raw.get("method")
        if method is None:
            raise self.fail(kp, f"{what}: missing field 'method' (one of {', '.join(methods)})")
        if method not in methods:
            kind = registry.lookup(stype, methods[0]).method_kind
            raise self.fail((*kp, "method"), f"{what}: field method: unknown {kind} {method!r} "
                                             f"(known: {', '.join(methods)})")
        return registry.lookup(stype, method)

    # -- fields ------------------------------------------------------------------------------
    def _scalar_field(self, value, at: tuple, label: str, f: F):
        """A text, bool or int field's value, checked by the shared table validator (``protocol.toml_table``)."""
        if f.kind == "int":
            return check_value(self.doc, at, label, value, Key("int", lo=f.lo, hi=f.hi))
        return check_value(self.doc, at, label, value, Key(f.kind, choices=f.choices))

    def field(self, raw: dict, kp: tuple, key: str, f: F, what: str, scope: dict):
        at = (*kp, key)
        if key not in raw:
            if f.default is REQUIRED:
                raise self.fail(kp, f"{what}: missing field {key!r}" + (f" ({f.unit})" if f.unit else ""))
            return f.default
        value = raw[key]
        label = f"{what}: field {key}"
        k = f.kind
        if k in ("text", "bool", "int"):
            return self._scalar_field(value, at, label, f)
        if k == "number":
            return self.number(value, at, label, f, scope)
        if k == "vec3":
            if not isinstance(value, list) or len(value) != 3:
                raise self.fail(at, f"{label}: expected [x, y, z] ({f.unit}), got {value!r}")
            return [self.number(v, at, f"{label}[{i}]", f, scope) for i, v in enumerate(value)]
        if k == "numbers":
            if not isinstance(value, list) or not value:
                raise self.fail(at, f"{label}: expected a non-empty list of numbers, got {value!r}")
            return [self.number(v, at, f"{label}[{i}]", F("number"), {}) for i, v in enumerate(value)]
        if k == "roles":
            if not isinstance(value, list) or not value:
                raise self.fail(at, f"{label}: expected a non-empty list of device roles, got {value!r}")
            return [self.device(v, at, label, f.classes).role for v in value]
        if k == "role_table":
            if not isinstance(value, dict) or not value:
                raise self.fail(at, f"{label}: expected a table of role = value ({f.unit}), got {value!r}")
            out = {}
            for role, v in value.items():
                entry = self.device(role, (*at, role), label, f.classes)
                lo, hi = self.limits(f.limit, entry, (*at, role), label)
                out[entry.role] = self.number(v, (*at, role), f"{label}.{role}",
                                              F("number", unit=f.unit, lo=lo, hi=hi), scope)
            return out
        if k == "signal":
            return self.signal(value, at, label)
        raise AssertionError(k)

    def number(self, value, at: tuple, label: str, f: F, scope: dict):
        lo, hi = f.lo, f.hi
        if isinstance(value, str) and value.startswith("$"):
            var = value[1:]
            if var not in scope:
                raise self.fail(at, f"{label}: {value!r} names no enclosing sweep/repeat variable"
                                    + (f" (in scope: {', '.join('$' + v for v in scope)})" if scope else ""))
            for v in scope[var]:
                if not lo <= v <= hi:
                    raise self.fail(at, f"{label}: {value} takes the value {v:g} {f.unit} outside "
                                        f"[{lo:g}, {hi:g}] {f.unit}".rstrip())
            return Ref(var)
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(at, f"{label}: {value} is not finite")
        if isinstance(value, int) and not isinstance(value, bool):
            value = float(value)          # numbers are SI floats (and shown with :g in messages)
        if math.isinf(lo) == math.isinf(hi):
            return check_value(self.doc, at, label, value, Key("number", unit=f.unit, lo=lo, hi=hi))
        # a half-open range is named as the step reference lists it, "outside [0, inf] A"
        value = check_value(self.doc, at, label, value, Key("number", unit=f.unit))
        if not lo <= value <= hi:
            unit = f" {f.unit}" if f.unit else ""
            raise self.fail(at, f"{label}: {value:g}{unit} outside [{lo:g}, {hi:g}]{unit}")
        return value

    def device(self, key, at: tuple, label: str, classes: tuple):
        if not isinstance(key, str):
            raise self.fail(at, f"{label}: expected a device role, got {key!r}")
        entry = find_device(self.bench, key)
        if entry is None:
            known = ", ".join(d.role for d in self.bench.devices if not classes or d.device_class in classes)
            raise self.fail(at, f"{label}: no device with role or name {key!r} on bench {self.bench.name} "
                                f"(known: {known})")
        if classes and entry.device_class not in classes:
            raise self.fail(at, f"{label}: {key!r} is a {entry.device_class}, expected {' or '.join(classes)}")
        return entry

    def limits(self, rule: str | None, entry, at: tuple, label: str) -> tuple[float, float]:
        b = self.bench
        if rule == "motor_position":
            return device_param(b, entry, "position_min"), device_param(b, entry, "position_max")
        if rule == "erem_length":
            suffix = role_suffix(entry)
            for cls, prefix in (("motor", "linear"), ("lock", "lock")):
                if find_device(b, f"{prefix}:{suffix}") is None:
                    raise self.fail(at, f"{label}: eREM {suffix} has no {cls} with role {prefix}:{suffix}")
            if not b.of_class("daq"):
                raise self.fail(at, f"{label}: the eREM lengths are read on a DAQ; bench {b.name} has none")
            return 0.01, 2.0
        if rule == "pressure":
            return 0.0, device_param(b, entry, "max_pressure")
        if rule == "tension":
            loadcell = entry if entry.device_class == "loadcell" else paired_loadcell(b, entry)
            motor = entry if entry.device_class == "motor" else paired_motor(b, entry)
            if loadcell is None or motor is None:
                raise self.fail(at, f"{label}: {entry.role!r} has no paired motor and load cell "
                                    f"(roles with the same suffix, e.g. tendon:1 and tension:1)")
            return 0.0, self.codec.limits("loadcell", "STATUS", "force")[1]
        return -math.inf, math.inf

    def signal(self, value, at: tuple, label: str) -> str:
        if not isinstance(value, str) or "." not in value:
            raise self.fail(at, f"{label}: expected 'role.signal' (e.g. sma:1.temperature), got {value!r}")
        role, sig = value.split(".", 1)
        entry = self.device(role, at, label, ())
        if sig == "state":
            raise self.fail(at, f"{label}: 'state' is not a number; wait on a status signal")
        if entry.device_class == "tracker":
            if re.fullmatch(r"(m\d{1,2}\.)?[xyz]", sig):
                return f"{entry.role}.{sig if sig.startswith('m') else 'm0.' + sig}"
            raise self.fail(at, f"{label}: tracker signal {sig!r}: use x, y, z or m<marker>.x")
        names = set(self.codec.signal_names(entry.device_class, "STATUS"))
        if entry.device_class in ("motor", "daq"):
            names |= set(self.codec.signal_names(entry.device_class, "STATUS2"))
        names.discard("mode")
        if sig not in names:
            raise self.fail(at, f"{label}: {entry.device_class} {entry.role} has no status signal {sig!r} "
                                f"(known: {', '.join(sorted(names))})")
        return f"{entry.role}.{sig}"


class StepCheck:
    """What a step type's cross-checks (``StepType.check``) see: the bench, the step's table as written
    (``raw``) and the enclosing sweep/repeat variables (``scope``); errors name the file, line and step."""

    def __init__(self, validator: _Validator, kp: tuple, what: str, scope: dict, raw: dict) -> None:
        self._v, self.kp, self.what, self.scope, self.raw = validator, kp, what, scope, raw
        self.bench = validator.bench

    def error(self, detail: str, *keys) -> FileError:
        """``path:line: step N (type 'name'): detail`` at the line of ``keys`` in the step (else the step's)."""
        return self._v.fail((*self.kp, *keys), f"{self.what}: {detail}")

    def device(self, key, label: str, classes: tuple, *keys):
        """The bench entry of a role (or name) of one of ``classes``, else an error labelled ``label``."""
        return self._v.device(key, (*self.kp, *keys), label, classes)

    def limits(self, rule: str, entry, label: str, *keys) -> tuple[float, float]:
        """(lo, hi) of a device-limit rule (``motor_position``, ``pressure``, ...) for ``entry``."""
        return self._v.limits(rule, entry, (*self.kp, *keys), label)

    def number(self, value, label: str, f: F, *keys):
        """``value`` checked as a number field ``f`` (a ``$variable`` for every value it takes)."""
        return self._v.number(value, (*self.kp, *keys), label, f, self.scope)


def load_sequence(path: str | Path, bench: Bench | None = None, bench_path: str | Path | None = None
                  ) -> tuple[Sequence, Bench]:
    """Parse and validate ``path``; the bench is ``bench``, else ``bench_path``, else the file's
    ``sequence.bench`` (relative to the sequence file).  Raises :class:`FileError` ("path:line: ...")."""
    doc = TomlFile.load(path)
    lines = doc   # protocol.tomlfile locates keys, nested arrays of tables per parent
    data = doc.data
    for key in data:
        if key not in ("sequence", "steps"):
            raise FileError(doc.path, lines.line_of((key,)), f"unknown top-level key {key!r} (expected [sequence] "
                                                          f"and [[steps]])")
    head = data.get("sequence")
    if not isinstance(head, dict):
        raise FileError(doc.path, 1, "missing [sequence] table (name, bench)")
    check_unknown(doc, ("sequence",), head, sorted(_SEQUENCE_KEYS), "sequence")
    name = head.get("name")
    if not isinstance(name, str) or not name:
        raise FileError(doc.path, lines.line_of(("sequence",)), "sequence: missing name")
    file_bench = head.get("bench")
    if bench is None:
        if bench_path is None:
            if not isinstance(file_bench, str) or not file_bench:
                raise FileError(doc.path, lines.line_of(("sequence",)),
                                "sequence: missing bench (path of the bench file) and no --bench given")
            bench_path = Path(doc.path).parent / file_bench
            if not Path(bench_path).exists():
                raise FileError(doc.path, lines.line_of(("sequence", "bench")),
                                f"sequence: bench file {bench_path} not found")
        bench = load_bench(bench_path)
    v = _Validator(doc, lines, bench)
    if "steps" not in data:
        raise FileError(doc.path, None, "no [[steps]] in the sequence")
    steps = v.steps(data["steps"], ("steps",), {}, "")
    return Sequence(name, str(head.get("description", "")), str(bench_path) if bench_path else None, steps,
                    doc.path), bench
