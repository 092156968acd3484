"""The sequence language as data: how a step type declares its fields (kind, unit, default, limits, help).

A sequence file (TOML, never executed as code)::

    [sequence]
    name = "yang-sma-stiffening"
    bench = "../benches/yang-sma.toml"          # relative to this file; `vsbench run --bench` overrides

    [[steps]]
    type = "move"
    name = "conf-1.1"
    setpoints = { "rod:1:1" = 0.004, "rod:1:2" = -0.002, ... }   # motor role -> slider position, m

    [[steps]]
    type = "sweep"
    variable = "current"
    values = [0.0, 0.5, 1.0, 2.0]
      [[steps.steps]]
      type = "stiffen"
      method = "sma"
      current_a = "$current"                    # a sweep variable, checked for every value of the list

Roles name devices by what they do (``rod:1:2``, ``sma:1``, ``pam:c1``; a device name works too).
Numbers are SI with the unit in the field name's suffix (``_s``, ``_a``, ``_n``, ``_m``, ``_pa``, ``_c``).

Each step type (``host.sequence.registry``; the built-in ones in ``host.run.steps``) declares its fields as a
frozen dataclass deriving from :class:`StepFields`, one :func:`spec` per field.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

REQUIRED = object()


@dataclass(frozen=True)
class F:
    """One field.  kind: number, int, text, bool, vec3, numbers, roles, role_table, signal, steps."""

    kind: str
    default: object = REQUIRED
    unit: str = ""
    lo: float = -math.inf
    hi: float = math.inf
    choices: tuple = ()
    classes: tuple = ()          # roles / role_table: device classes allowed
    limit: str | None = None     # role_table: name of a device-limit rule (validate._Validator.limits)
    help: str = ""


COMMON = {"type": F("text"), "name": F("text", default=None, help="label used in events and summary")}
NESTED = F("steps")              # the nested [[steps.steps]] of a step type with a body (sweep, repeat)


def spec(kind: str, default: object = REQUIRED, unit: str = "", lo: float = -math.inf, hi: float = math.inf, *,
         choices: tuple = (), classes: tuple = (), limit: str | None = None, help: str = ""):
    """A field of a step's :class:`StepFields` dataclass, read from the file: its :class:`F` in the metadata."""
    f = F(kind, default, unit, lo, hi, choices, classes, limit, help)
    if default is REQUIRED:
        return field(metadata={"spec": f})
    return field(default=default, metadata={"spec": f})


def derived(help: str = ""):
    """A field that is not in the file: set by the step's cross-checks against the bench (e.g. the setpoints
    a model inverse found for a tip target); None until then."""
    return field(default=None, metadata={"derived": True, "help": help})


@dataclass(frozen=True)
class Ref:
    """A reference to a sweep/repeat variable (``"$name"`` in the file)."""

    name: str


def _resolve(value, bindings: dict):
    if isinstance(value, Ref):
        return float(bindings[value.name])
    if isinstance(value, list):
        return [_resolve(v, bindings) for v in value]
    if isinstance(value, dict):
        return {k: _resolve(v, bindings) for k, v in value.items()}
    return value


def _has_ref(value) -> bool:
    if isinstance(value, Ref):
        return True
    if isinstance(value, list):
        return any(_has_ref(v) for v in value)
    if isinstance(value, dict):
        return any(_has_ref(v) for v in value.values())
    return False


@dataclass(frozen=True, kw_only=True)
class StepFields:
    """The validated fields of one step (defaults filled; numbers may be :class:`Ref` until run time).

    Subclasses are frozen dataclasses whose fields are :func:`spec` (read from the file) or :func:`derived`
    (set by cross-checks).  ``fields["name"]`` reads a field like ``fields.name``."""

    def __getitem__(self, name: str):
        if name not in self.__dataclass_fields__:
            raise KeyError(name)
        return getattr(self, name)

    @classmethod
    def specs(cls) -> dict[str, F]:
        """The fields read from the file, in declaration order."""
        return {f.name: f.metadata["spec"] for f in dataclasses.fields(cls) if "spec" in f.metadata}

    def resolved(self, bindings: dict) -> StepFields:
        """These fields with every ``$variable`` replaced by its value in ``bindings``."""
        changes = {f.name: _resolve(getattr(self, f.name), bindings) for f in dataclasses.fields(self)
                   if _has_ref(getattr(self, f.name))}
        return dataclasses.replace(self, **changes) if changes else self


@dataclass
class Step:
    """A validated step.  ``fields`` holds every field (a :class:`StepFields`; numbers may be :class:`Ref`),
    ``where`` is ``path:line`` of its table, ``label`` its position (``"3"``, ``"3.2"``)."""

    type: str
    name: str
    fields: StepFields
    where: str
    label: str
    keypath: tuple
    children: list = field(default_factory=list)

    def describe(self) -> str:
        return f"step {self.label} ({self.type} {self.name!r})"


@dataclass
class Sequence:
    name: str
    description: str
    bench_path: str | None
    steps: list
    path: str


def _field_line(fname: str, f: F) -> str:
    unit = f" ({f.unit})" if f.unit else ""
    if f.default is REQUIRED:
        default = " [required]"
    elif f.default is None:
        default = " [optional]"
    else:
        default = f" [{f.default!r}]"
    rng = f" in [{f.lo:g}, {f.hi:g}]" if f.kind in ("number", "int", "vec3") and \
        (math.isfinite(f.lo) or math.isfinite(f.hi)) else ""
    choices = f" one of {', '.join(f.choices)}" if f.choices else ""
    help_text = f" - {f.help}" if f.help else ""
    return f"    {fname}{unit}{default}{rng}{choices}{help_text}"


def reference() -> str:
    """The step reference as text (``vsbench run --steps``), generated from the step registry."""
    import host.sequence.registry as registry

    lines = ["Sequence steps ([[steps]] tables; type = one of these).  Fields: name (unit) [default] - help.", ""]
    for step_type in registry.registered():
        key = registry.key_of(step_type)
        lines.append(key.replace(".", "  method = ") if "." in key else key)
        for fname, f in step_type.specs().items():
            if fname != "method":
                lines.append(_field_line(fname, f))
        lines.append("")
    lines.append("Numbers may be \"$name\" of an enclosing sweep/repeat variable (checked for every value).")
    return "\n".join(lines) + "\n"


def fields_of(step_type: str, method: str | None = None) -> dict[str, F]:
    """Every field of a step type (stiffen: of its method), the common ones first; KeyError if unknown."""
    import host.sequence.registry as registry

    return {**COMMON, **registry.lookup(step_type, method).specs()}


def __getattr__(name: str):
    """``STEPS`` ({"move": fields, "stiffen.sma": fields, ...}), ``STEP_TYPES`` and ``STIFFEN_METHODS``,
    generated from the step registry on first use."""
    import host.sequence.registry as registry

    if name == "STEPS":
        return {registry.key_of(t): t.specs() for t in registry.registered()}
    if name == "STEP_TYPES":
        return registry.types()
    if name == "STIFFEN_METHODS":
        return registry.methods("stiffen")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
