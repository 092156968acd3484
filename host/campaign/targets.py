"""Campaign targets: every value of a bench, a sequence, the robot's preset and a fault plan that a campaign
may vary, by dotted path, with its current value and unit.

    bench.devices.<device name>.params.<parameter>      (every writable parameter of the device's class)
    bench.devices.<device name>.model.<key>              (keys present in the bench file)
    bench.devices.<device name>.<period key>             (heartbeat_period_s, status_period_s, watchdog_timeout_s)
    bench.plant.<key>, bench.host.<key>                  (keys present in the bench file)
    sequence.steps.<step name>.<field>                   (every field of the step type; role tables by role:
                                                          sequence.steps.<step name>.<field>.<role>)
    preset.<parameter>                                   (see host.campaign.presets)
    faults.<key>, faults.<kind>.<index>.<key>            (the campaign's fault plan, else the bench's)

:class:`Catalog` lists them (``vsbench campaign --targets``) and :meth:`Catalog.apply` writes values into
copies of the raw bench, sequence and fault tables.
"""
from __future__ import annotations

import copy
import difflib
from dataclasses import dataclass, field

from host.campaign import presets as preset_params

_PERIOD_KEYS = {"heartbeat_period_s": "s", "status_period_s": "s", "watchdog_timeout_s": "s"}
_FAULT_SCALARS = {"drop_rate": ("", 0.0), "delay_s": ("s", 0.0), "jitter_s": ("s", 0.0),
                  "time_base": ("", "simulator")}


@dataclass(frozen=True)
class Target:
    path: str          # the dotted name
    value: object      # current value (None: unset)
    unit: str
    section: str       # "bench" | "sequence" | "preset" | "faults"
    keypaths: tuple    # where it lives in its section's raw data (sequence: one per step of that name)


@dataclass
class Catalog:
    targets: dict = field(default_factory=dict)     # path -> Target
    preset_base: tuple | None = None                # (model package, preset name) or None

    def add(self, t: Target) -> None:
        old = self.targets.get(t.path)
        if old is not None:     # two steps of one name: the target sets both
            t = Target(t.path, old.value, old.unit, old.section, old.keypaths + t.keypaths)
        self.targets[t.path] = t

    def nearest(self, path: str, n: int = 3) -> list[str]:
        names = list(self.targets)
        close = difflib.get_close_matches(path, names, n=n, cutoff=0.5)
        if not close:     # a wrong last part: suggest from the same prefix
            head = path.rsplit(".", 1)[0]
            close = [p for p in names if p.startswith(head + ".")][:n]
        return close

    def lines(self) -> list[str]:
        """``path = value unit`` per target, sorted within each section (bench, sequence, preset, faults)."""
        order = {"bench": 0, "sequence": 1, "preset": 2, "faults": 3}
        rows = sorted(self.targets.values(), key=lambda t: (order[t.section], t.path))
        width = max((len(t.path) for t in rows), default=0)
        return [f"{t.path:<{width}}  {_show(t.value)}" + (f" {t.unit}" if t.unit else "") for t in rows]

    def apply(self, values: dict, bench_data: dict, sequence_data: dict, faults: dict) -> tuple[dict, dict, dict, dict]:
        """Copies of the raw bench, sequence and fault tables with ``values`` (target path -> value) written
        in, and the preset overrides (parameter -> value)."""
        bench_data, sequence_data, faults = (copy.deepcopy(bench_data), copy.deepcopy(sequence_data),
                                             copy.deepcopy(faults))
        overrides = {}
        for path, value in values.items():
            t = self.targets[path]
            if t.section == "preset":
                overrides[path[len("preset."):]] = value
                continue
            root = {"bench": bench_data, "sequence": sequence_data, "faults": faults}[t.section]
            for kp in t.keypaths:
                _set(root, kp, value)
        return bench_data, sequence_data, faults, overrides


def _show(v) -> str:
    if v is None:
        return "(unset)"
    if isinstance(v, float):
        return f"{v:g}"
    return repr(v) if isinstance(v, str) else str(v)


def _set(root, keypath: tuple, value) -> None:
    node = root
    for k in keypath[:-1]:
        if isinstance(node, dict) and k not in node:
            node[k] = {}
        node = node[k]
    node[keypath[-1]] = value


def build_catalog(bench, sequence_data: dict, faults: dict) -> Catalog:
    """Every target of a (validated) bench, the raw data of its sequence file and a raw fault plan."""
    cat = Catalog()
    _bench_targets(cat, bench)
    _step_targets(cat, sequence_data.get("steps") or [], ("steps",), "")
    _preset_targets(cat, bench)
    _fault_targets(cat, faults)
    return cat


def _bench_targets(cat: Catalog, bench) -> None:
    """``bench.devices.<name>.*`` of every device, then ``bench.plant.<key>`` and ``bench.host.<key>``."""
    from protocol.spec import load_spec

    spec = load_spec()
    raw_devices = bench.source.data.get("devices", [])
    for i, d in enumerate(bench.devices):
        _device_targets(cat, i, d, spec.classes[d.device_class], raw_devices[i])
    for section in ("plant", "host"):
        for key, v in (bench.source.data.get(section) or {}).items():
            if not isinstance(v, (dict, list)):
                cat.add(Target(f"bench.{section}.{key}", v, preset_params.unit_of(key), "bench", ((section, key),)))


def _device_targets(cat: Catalog, i: int, d, cls, raw_device: dict) -> None:
    """Device ``i`` of the bench: its class's writable parameters, its periods, its scalar model keys."""
    base = f"bench.devices.{d.name}"
    for pname, p in cls.params.items():
        if f"{pname}_s" in _PERIOD_KEYS:      # set by the bench's own period keys (listed below)
            continue
        if p.writable:
            cat.add(Target(f"{base}.params.{pname}", d.params.get(pname, p.default), p.unit, "bench",
                           (("devices", i, "params", pname),)))
    for key, unit in _PERIOD_KEYS.items():
        cat.add(Target(f"{base}.{key}", getattr(d, key), unit, "bench", (("devices", i, key),)))
    for key, v in (raw_device.get("model") or {}).items():
        if not isinstance(v, (dict, list)):
            cat.add(Target(f"{base}.model.{key}", v, preset_params.unit_of(key), "bench",
                           (("devices", i, "model", key),)))


def _step_targets(cat: Catalog, raw: list, kp: tuple, label: str) -> None:
    """``sequence.steps.<step name>.<field>`` of the raw steps at keypath ``kp``, nested steps included (an
    unnamed step is named by its type and its 1-based position, ``label`` the positions of its parents)."""
    from host.sequence.schema import STEPS, fields_of

    for i, s in enumerate(raw):
        if not isinstance(s, dict) or s.get("type") not in STEPS and s.get("type") != "stiffen":
            continue
        lab = f"{label}{i + 1}"
        name = s.get("name") if isinstance(s.get("name"), str) else f"{s['type']}{lab}"
        try:
            fields = fields_of(s["type"], s.get("method"))
        except KeyError:
            continue
        _field_targets(cat, s, name, fields, (*kp, i))
        if isinstance(s.get("steps"), list):
            _step_targets(cat, s["steps"], (*kp, i, "steps"), f"{lab}.")


def _field_targets(cat: Catalog, s: dict, name: str, fields: dict, at_step: tuple) -> None:
    """The fields of one raw step ``s`` named ``name``; a role table gives one target per role present."""
    for fname, f in fields.items():
        if fname in ("type", "name", "method", "steps"):
            continue
        at = (*at_step, fname)
        if f.kind == "role_table" and isinstance(s.get(fname), dict):
            for role, v in s[fname].items():
                cat.add(Target(f"sequence.steps.{name}.{fname}.{role}", v, f.unit, "sequence", ((*at, role),)))
        elif f.kind in ("number", "int", "bool", "text", "vec3", "numbers"):
            v = s.get(fname, f.default if f.default is not None and not _required(f) else None)
            cat.add(Target(f"sequence.steps.{name}.{fname}", v, f.unit, "sequence", (at,)))


def _preset_targets(cat: Catalog, bench) -> None:
    """``preset.<parameter>`` of the bench's robot preset, when it has one (``cat.preset_base``)."""
    cat.preset_base = preset_params.base_preset(bench)
    if cat.preset_base is not None:
        module, name = cat.preset_base
        for pname, v in preset_params.parameters(module, name).items():
            cat.add(Target(f"preset.{pname}", v, preset_params.unit_of(pname), "preset", ((pname,),)))


def _fault_targets(cat: Catalog, faults: dict) -> None:
    """``faults.<key>`` of the plan's scalars (with their defaults), ``faults.<kind>.<index>.<key>`` of its lists."""
    for key, (unit, default) in _FAULT_SCALARS.items():
        cat.add(Target(f"faults.{key}", faults.get(key, default), unit, "faults", ((key,),)))
    for kind, items in faults.items():
        if isinstance(items, list):
            for j, item in enumerate(items):
                if isinstance(item, dict):
                    for key, v in item.items():
                        cat.add(Target(f"faults.{kind}.{j}.{key}", v, preset_params.unit_of(key), "faults",
                                       ((kind, j, key),)))


def _required(f) -> bool:
    from host.sequence.schema import REQUIRED
    return f.default is REQUIRED
