"""The step registry: every step type a sequence file may use, looked up by ``type`` (and ``method``).

A step type is a class deriving from :class:`StepType`, registered with :func:`register`::

    @dataclass(frozen=True, kw_only=True)
    class HoldFields(StepFields):
        duration_s: float = spec("number", unit="s", lo=0.0, hi=36000.0)

    class Hold(StepType):
        type = "hold"
        Fields = HoldFields

        def run(self, ctx, step, f, bindings):      # a generator: yield once per control cycle
            yield from ctx.wait(f.duration_s)
            return {"duration_s": f.duration_s}

    register(Hold)

The validator (``host.sequence.validate``) reads each field of ``Fields`` from the file (file:line errors),
then calls ``check`` for the rules against the bench; the runner (``host.run.runner``) calls ``run`` with a
``host.run.steps.context.StepContext``; ``vsbench run --steps`` lists every registered type's fields.  The
built-in types live in ``host.run.steps`` (one module per family) and are loaded on first lookup.
"""
from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from typing import ClassVar

from host.sequence.schema import NESTED, F, StepFields


class StepType(ABC):
    """One step type: its ``type`` (and ``method``: a stiffening method), its fields, its checks, its run."""

    type: ClassVar[str]
    method: ClassVar[str | None] = None         # stiffen: one class per method
    method_kind: ClassVar[str] = "method"       # how an unknown method is named in errors
    Fields: ClassVar[type[StepFields]]
    nested: ClassVar[bool] = False              # has a body of [[steps.steps]] (sweep, repeat)
    variable: ClassVar[str | None] = None       # nested: the field naming the variable bound in the body

    @classmethod
    def specs(cls) -> dict[str, F]:
        """The fields read from the file, in order (a nested type's ``steps`` last)."""
        return {**cls.Fields.specs(), **({"steps": NESTED} if cls.nested else {})}

    def check(self, f: StepFields, c) -> StepFields | None:
        """Rules across fields and against the bench (``c``: ``host.sequence.validate.StepCheck``: its bench,
        ``c.error(detail, *keys)`` for a file:line error); the fields with derived values set, or None."""
        return None

    def body_scope(self, f: StepFields) -> dict[str, list[float]]:
        """Nested: the variables bound in the body and every value each takes (checked against its fields)."""
        return {}

    def iterations(self, f: StepFields) -> int:
        """Nested: how many times the body runs."""
        return 1

    def prepare(self, ctx) -> None:
        """Heavy set-up before arming when the sequence holds a step of this type (imports, model solves)."""

    @abstractmethod
    def run(self, ctx, step, f: StepFields, bindings: dict):
        """A generator that yields once per control cycle and returns the step's result (a dict)."""


_REGISTRY: dict[tuple[str, str | None], StepType] = {}
_BUILTINS_LOADED = False


def key_of(step_type: StepType) -> str:
    """``move``, or ``stiffen.sma`` for a type with a method."""
    return step_type.type if step_type.method is None else f"{step_type.type}.{step_type.method}"


def register(step_class: type[StepType]) -> type[StepType]:
    """Add a step type (usable as a class decorator).  Its ``Fields`` must be a frozen :class:`StepFields`
    dataclass; a second type with the same ``type`` and ``method`` is refused."""
    fields = getattr(step_class, "Fields", None)
    if not (isinstance(fields, type) and issubclass(fields, StepFields) and dataclasses.is_dataclass(fields)
            and fields.__dataclass_params__.frozen):
        raise TypeError(f"{step_class.__name__}.Fields must be a frozen dataclass deriving from StepFields")
    key = (step_class.type, step_class.method)
    if key in _REGISTRY:
        raise ValueError(f"step type {key_of(step_class)!r} is already registered")
    if step_class.method is None and any(t == step_class.type for t, _ in _REGISTRY):
        raise ValueError(f"step type {step_class.type!r} is already registered with methods")
    if step_class.method is not None and (step_class.type, None) in _REGISTRY:
        raise ValueError(f"step type {step_class.type!r} is already registered without methods")
    _REGISTRY[key] = step_class()
    return step_class


def unregister(step_class: type[StepType]) -> None:
    """Remove a step type added by :func:`register` (a test's own type)."""
    _REGISTRY.pop((step_class.type, step_class.method), None)


def _load_builtins() -> None:
    global _BUILTINS_LOADED
    if not _BUILTINS_LOADED:
        _BUILTINS_LOADED = True
        import host.run.steps  # noqa: F401  (registers the built-in step types)


def registered() -> list[StepType]:
    """Every registered step type, in registration order."""
    _load_builtins()
    return list(_REGISTRY.values())


def types() -> tuple[str, ...]:
    """The step type names, in registration order."""
    _load_builtins()
    return tuple(dict.fromkeys(t for t, _ in _REGISTRY))


def methods(step_type: str) -> tuple[str, ...]:
    """The methods of a step type (stiffen: sma, erem_lock, pam_cocontraction); () for a type without."""
    _load_builtins()
    return tuple(m for t, m in _REGISTRY if t == step_type and m is not None)


def lookup(step_type: str, method: str | None = None) -> StepType:
    """The registered step type (with its method when it has methods); KeyError if there is none."""
    _load_builtins()
    if not methods(step_type):
        method = None
    return _REGISTRY[(step_type, method)]


def of(step) -> StepType:
    """The step type of a validated ``host.sequence.schema.Step``."""
    return lookup(step.type, getattr(step.fields, "method", None))
