"""The robot model's parameters as campaign targets (``preset.<parameter>``), and a robot with some of them
changed, handed to the simulator's plant as a preset of its own.

A plant builds its robot from a named preset of its model package (``[plant] model_preset``, looked up in
that package's ``PRESETS``).  The parameters of a preset are the keyword arguments of its factory when it
takes any (the tendon robot: ``youngs_modulus``, ``diameter``, ...), else the numeric fields of the
dataclass it returns, nested ones dotted (the rod-driven robot: ``modulus_scale``,
``sma_thermal.h_w_m2k``).  :func:`register_override` adds ``<base>+campaign-<hash>`` to ``PRESETS`` in the
running process; the run's bench names it in ``[plant] model_preset``.
"""
from __future__ import annotations

import dataclasses
import hashlib
import importlib
import inspect
import json
import math

# robot ([bench] robot) -> (model package holding PRESETS, the plant's default model_preset).  The defaults
# are those of firmware_sim.plant.* (read there as t.text("model_preset", ...)).
ROBOT_PRESETS = {
    "rod-driven": ("models.rod_driven.presets", "yang-sma"),
    "tendon": ("models.tendon.presets", "isbister-endoscope"),
    "twin-pivot": ("models.twin_pivot.presets", "twin-pivot-one-section"),
    "pam": ("models.pam.presets", "pam-manipulator"),
}

# units of parameters whose name carries none (the tendon preset's keyword arguments)
_NAMED_UNITS = {"youngs_modulus": "Pa", "diameter": "m", "density": "kg/m^3", "poisson": "", "disc_mass": "kg",
                "n_steps": ""}
_SUFFIX_UNITS = (("_kg_m3", "kg/m^3"), ("_m_s2", "m/s^2"), ("_w_m2k", "W/(m^2 K)"), ("_nm2_per_pa", "N m^2/Pa"),
                 ("_nm2", "N m^2"), ("_m4", "m^4"), ("_pa", "Pa"), ("_kg", "kg"), ("_rad", "rad"), ("_c", "degC"),
                 ("_n", "N"), ("_s", "s"), ("_m", "m"), ("_a", "A"), ("_v", "V"), ("_j_kgk", "J/(kg K)"),
                 ("_kg_m", "kg/m"))


class PresetError(ValueError):
    """A preset parameter that does not exist or a value it refuses; the text says which."""


def unit_of(name: str) -> str:
    leaf = name.rsplit(".", 1)[-1]
    if leaf in _NAMED_UNITS:
        return _NAMED_UNITS[leaf]
    for suffix, unit in _SUFFIX_UNITS:
        if leaf.endswith(suffix):
            return unit
    return ""


def base_preset(bench) -> tuple[str, str] | None:
    """(model package, preset name) the bench's plant builds its robot from; None if it has no preset."""
    entry = ROBOT_PRESETS.get(bench.robot)
    if entry is None or bench.plant.get("solver", "model") != "model":
        return None
    return entry[0], str(bench.plant.get("model_preset", entry[1]))


def _factory(module: str, name: str):
    presets = importlib.import_module(module).PRESETS
    if name not in presets:
        raise PresetError(f"unknown preset {name!r} (known: {', '.join(sorted(presets))})")
    return presets[name]


def _keyword_params(factory) -> dict:
    out = {}
    for p in inspect.signature(factory).parameters.values():
        keyword = p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
        if keyword and isinstance(p.default, (int, float)) and not isinstance(p.default, bool):
            out[p.name] = p.default
    return out


def _fields(obj, prefix: str = "") -> dict:
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            out.update(_fields(v, f"{prefix}{f.name}."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[f"{prefix}{f.name}"] = v
    return out


def parameters(module: str, name: str) -> dict:
    """Parameter name -> current value of a preset (numbers only)."""
    factory = _factory(module, name)
    kw = _keyword_params(factory)
    return kw if kw else _fields(factory())


def _replace_nested(obj, values: dict):
    top, nested = {}, {}
    for k, v in values.items():
        if "." in k:
            outer, inner = k.split(".", 1)
            nested.setdefault(outer, {})[inner] = v
        else:
            top[k] = v
    for outer, inner in nested.items():
        top[outer] = _replace_nested(getattr(obj, outer), inner)
    return dataclasses.replace(obj, **top)


def build(module: str, name: str, overrides: dict):
    """The robot of preset ``name`` with ``overrides`` (parameter -> value); PresetError if refused."""
    factory = _factory(module, name)
    known = parameters(module, name)
    for k, v in overrides.items():
        if k not in known:
            raise PresetError(f"preset {name!r} has no parameter {k!r}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise PresetError(f"preset.{k}: expected a finite number, got {v!r}")
        if isinstance(known[k], int) and v != int(v):
            raise PresetError(f"preset.{k}: expected an integer, got {v!r}")
    values = {k: (int(v) if isinstance(known[k], int) else float(v)) for k, v in overrides.items()}
    try:
        if _keyword_params(factory):
            return factory(**values)
        return _replace_nested(factory(), values)
    except (TypeError, ValueError) as exc:
        raise PresetError(f"preset {name!r} refuses {values}: {exc}") from None


def register_override(module: str, name: str, overrides: dict) -> str:
    """Register ``<name>+campaign-<hash>`` (the preset with ``overrides``) in the package's ``PRESETS`` of this
    process and return its name; building it once here checks the values."""
    build(module, name, overrides)
    digest = hashlib.sha256(json.dumps(overrides, sort_keys=True).encode()).hexdigest()[:12]
    derived = f"{name}+campaign-{digest}"
    presets = importlib.import_module(module).PRESETS
    if derived not in presets:
        frozen = dict(overrides)
        presets[derived] = lambda **kw: build(module, name, {**frozen, **kw})
    return derived
