"""Campaign files: one sequence run over grid axes x Monte Carlo samples x seeds, validated completely (file:line)
before anything runs.

    [campaign]
    name = "tension-step-grid"
    sequence = "../tension-step.toml"       # relative to this file
    bench = "../../benches/x.toml"           # optional: default the sequence's own bench
    seeds = [0, 1, 2, 3]                     # simulator seeds: every point runs once per seed
    metrics = ["rise_time_s"]                # optional: summary metrics to tabulate (default: all)

    [[campaign.vary]]                        # a grid axis
    target = "sequence.steps.step-3N.tensions.tension:1"
    values = [2.0, 3.0]

    [[campaign.sample]]                      # a Monte Carlo axis: every sample axis draws `samples` values
    target = "preset.modulus_scale"          # (the same count on every one), jointly: sample k uses draw k
    distribution = "normal"                  # of each axis.  uniform: low, high; normal: mean, std;
    mean = 0.53                              # lognormal: mu, sigma of the value's natural log
    std = 0.03
    samples = 20
    seed = 1                                 # the sampling seed: the same file draws the same values

    [campaign.faults]                        # optional fault plan (firmware_sim.faults format), replacing
    [[campaign.faults.sensor]]               # the bench's [faults]; its values are targets faults.<...>
    device = "lc1"
    mode = "noise"
    start_s = 2.0
    noise_std = 0.5

Every point of the product is resolved (values written into copies of the bench, sequence and fault plan,
the preset overrides built) and checked by the same loaders as ``vsbench run``; a point they refuse is
reported at the campaign line of the axes that made it.  A run's key is a hash of its resolved inputs and
the code version: the same inputs give the same key, in any campaign.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from host.campaign.targets import Catalog, build_catalog
from protocol.toml_table import Key, check_table, check_value
from protocol.tomlfile import FileError, TomlFile

MAX_POINTS = 100_000     # a bound on one campaign's runs (a typo such as samples = 1e6 is refused, not queued)
_SEED = Key("int", lo=0, hi=2 ** 63 - 1)
_CAMPAIGN_KEYS = {
    "name": Key("text", help="the campaign's name, without '/'"),
    "description": Key("any", ""),
    "sequence": Key("text", help="path of the sequence file, relative to this file"),
    "bench": Key("text", None, help="path of the bench file, relative to this file"),
    "seeds": Key("any", [0], help="simulator seeds, integers"),
    "metrics": Key("any", None, help="summary metrics to tabulate"),
    "vary": Key("tables", [], help="[[campaign.vary]] grid axes"),
    "sample": Key("tables", [], help="[[campaign.sample]] Monte Carlo axes"),
    "faults": Key("table", None, help="[campaign.faults]: the fault plan"),
}
_TARGET = Key("text", help="a dotted path; vsbench campaign --targets FILE lists them")
_VARY_KEYS = {"target": _TARGET, "values": Key("any", help="the axis' values")}
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("mu", "sigma")}
_SAMPLE_KEYS = {
    "target": _TARGET,
    "distribution": Key("text", choices=tuple(DISTRIBUTIONS)),
    "samples": Key("int", lo=1, hi=MAX_POINTS, help="how many values to draw"),
    "seed": Key("int", lo=_SEED.lo, hi=_SEED.hi, help="the sampling seed: the same file draws the same values"),
    **{p: Key("number", None) for params in DISTRIBUTIONS.values() for p in params},
}


@dataclass(frozen=True)
class Axis:
    target: str
    values: tuple
    where: str


@dataclass(frozen=True)
class SampleAxis:
    target: str
    distribution: str
    params: dict
    samples: int
    seed: int
    where: str

    def draw(self) -> list[float]:
        import numpy as np

        rng = np.random.default_rng(self.seed)
        p = self.params
        if self.distribution == "uniform":
            v = rng.uniform(p["low"], p["high"], self.samples)
        elif self.distribution == "normal":
            v = rng.normal(p["mean"], p["std"], self.samples)
        else:
            v = rng.lognormal(p["mu"], p["sigma"], self.samples)
        return [float(x) for x in v]


@dataclass
class RunPoint:
    """One run of a campaign: its axis values, seed, resolved inputs and key."""

    index: int
    key: str
    axes: dict              # target -> value (grid and sample axes)
    sample: int | None      # Monte Carlo draw index
    seed: int
    bench_toml: str         # the resolved bench file
    sequence_toml: str      # the resolved sequence file (its bench given separately)
    preset: dict | None     # {"module", "name", "overrides"} when preset parameters change

    def payload(self) -> dict:
        return {"index": self.index, "key": self.key, "axes": self.axes, "sample": self.sample, "seed": self.seed,
                "bench_toml": self.bench_toml, "sequence_toml": self.sequence_toml, "preset": self.preset}


@dataclass
class Campaign:
    name: str
    description: str
    path: str
    sequence_path: str
    bench_path: str
    seeds: tuple
    metrics: tuple | None
    vary: tuple
    sample: tuple
    faults: dict | None
    catalog: Catalog
    code_version: str
    points: list = field(default_factory=list)

    def spec_dict(self) -> dict:
        """The resolved spec as plain data (campaign.json)."""
        return {"name": self.name, "description": self.description, "file": self.path,
                "sequence": self.sequence_path, "bench": self.bench_path, "seeds": list(self.seeds),
                "metrics": list(self.metrics) if self.metrics else None,
                "vary": [{"target": a.target, "values": list(a.values)} for a in self.vary],
                "sample": [{"target": s.target, "distribution": s.distribution, **s.params, "samples": s.samples,
                            "seed": s.seed} for s in self.sample],
                "faults": self.faults, "code_version": self.code_version}


def code_version() -> str:
    """The code a run's key depends on: ``VSBENCH_CODE_VERSION`` if set, else the git commit of this work tree
    (``+modified`` when tracked files differ from it), else the installed package version."""
    import os
    import subprocess

    pinned = os.environ.get("VSBENCH_CODE_VERSION")
    if pinned:
        return pinned
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=False).stdout.strip()
        if head:
            return f"git:{head}"
    except (OSError, subprocess.SubprocessError):
        pass
    from importlib.metadata import PackageNotFoundError, version
    try:
        return f"vsbench {version('vsbench')}"
    except PackageNotFoundError:
        return "vsbench (unknown version)"


def load_campaign(path: str | Path, version: str | None = None) -> Campaign:
    """Parse and validate a campaign file and every point it makes; FileError ``path:line: ...``."""
    from host.sequence import load_sequence

    doc = TomlFile.load(path)
    c = _campaign_table(doc)
    seq_path, bench_path = _campaign_files(doc, c)
    seeds = _seeds(doc, c["seeds"])
    metrics = c["metrics"]
    if metrics is not None and (not isinstance(metrics, list) or not metrics or
                                not all(isinstance(m, str) and m for m in metrics)):
        raise doc.error(("campaign", "metrics"), f"campaign.metrics: expected a non-empty list of metric names, "
                                                 f"got {metrics!r}")
    # the base sequence and bench, as vsbench run would load them
    try:
        _, bench = load_sequence(seq_path, bench_path=bench_path)
    except FileError as exc:
        raise FileError(
            exc.path, exc.line, f"{exc.detail} (the sequence of campaign {doc.where(('campaign', 'sequence'))})"
        ) from None
    faults = c["faults"]
    seq_doc = TomlFile.load(seq_path)
    targets = _Targets(doc, build_catalog(bench, seq_doc.data, faults if faults is not None else bench.faults))
    vary = [_vary_axis(doc, i, a, targets) for i, a in enumerate(c["vary"])]
    sample: list[SampleAxis] = []
    for i, a in enumerate(c["sample"]):
        sample.append(_sample_axis(doc, i, a, targets, sample[0] if sample else None))
    total = math.prod(len(a.values) for a in vary) * (sample[0].samples if sample else 1) * len(seeds)
    if total > MAX_POINTS:
        raise doc.error(("campaign",), f"campaign: {total} runs exceed the {MAX_POINTS} a campaign may hold")
    camp = Campaign(name=c["name"], description=str(c["description"]), path=doc.path, sequence_path=str(seq_path),
                    bench_path=bench.source.path, seeds=tuple(seeds), metrics=tuple(metrics) if metrics else None,
                    vary=tuple(vary), sample=tuple(sample), faults=faults, catalog=targets.catalog,
                    code_version=version if version is not None else code_version())
    camp.points = _resolve_points(camp, doc, bench, seq_doc)
    return camp


def _campaign_table(doc: TomlFile) -> dict:
    """The checked ``[campaign]`` table (the file's only one)."""
    for k in doc.data:
        if k != "campaign":
            raise doc.error((k,), f"unknown section {k!r} (a campaign file holds one [campaign] table)")
    if not isinstance(doc.data.get("campaign"), dict):
        raise FileError(doc.path, 1, "missing [campaign] table (name, sequence, seeds)")
    c = check_table(doc, ("campaign",), doc.data["campaign"], _CAMPAIGN_KEYS)
    if "/" in c["name"]:
        raise doc.error(("campaign", "name"), f"campaign.name: expected a non-empty name without '/', "
                                              f"got {c['name']!r}")
    return c


def _campaign_files(doc: TomlFile, c: dict) -> tuple[Path, Path | None]:
    """The sequence file and the optional bench file, relative to the campaign file; both must exist."""
    here = Path(doc.path).parent
    seq_path = here / c["sequence"]
    if not seq_path.is_file():
        raise doc.error(("campaign", "sequence"), f"campaign.sequence: {seq_path} not found")
    bench_path = None
    if c["bench"] is not None:
        bench_path = here / c["bench"]
        if not bench_path.is_file():
            raise doc.error(("campaign", "bench"), f"campaign.bench: {bench_path} not found")
    return seq_path, bench_path


def _seeds(doc: TomlFile, seeds) -> list[int]:
    """``campaign.seeds``: a non-empty list of distinct integers >= 0."""
    if not isinstance(seeds, list) or not seeds:
        raise doc.error(("campaign", "seeds"), f"campaign.seeds: expected a non-empty list of integers, got {seeds!r}")
    for s in seeds:
        check_value(doc, ("campaign", "seeds"), "campaign.seeds", s, _SEED)
    if len(set(seeds)) != len(seeds):
        raise doc.error(("campaign", "seeds"), "campaign.seeds: a seed is listed twice")
    return seeds


class _Targets:
    """The targets a campaign may vary: each known to the catalog, and each varied by one axis only."""

    def __init__(self, doc: TomlFile, catalog: Catalog) -> None:
        self.doc, self.catalog, self.seen = doc, catalog, {}

    def take(self, kp: tuple, target: str, what: str) -> str:
        if target not in self.catalog.targets:
            near = self.catalog.nearest(target)
            hint = f" (nearest: {', '.join(near)})" if near else ""
            raise self.doc.error((*kp, "target"), f"{what}: unknown target {target!r}{hint}")
        if target in self.seen:
            raise self.doc.error((*kp, "target"), f"{what}: target {target!r} already varied at {self.seen[target]}")
        self.seen[target] = self.doc.where((*kp, "target"))
        return target


def _vary_axis(doc: TomlFile, i: int, raw: dict, targets: _Targets) -> Axis:
    """One ``[[campaign.vary]]``: a target and its distinct values (numbers, strings or booleans)."""
    kp = ("campaign", "vary", i)
    what = f"campaign.vary[{i}]"
    a = check_table(doc, kp, raw, _VARY_KEYS, what)
    t = targets.take(kp, a["target"], what)
    values = a["values"]
    if not isinstance(values, list):
        raise doc.error((*kp, "values"), f"{what}: values: expected a list, got {values!r}")
    if not values:
        raise doc.error((*kp, "values"), f"{what}: values: empty axis (give at least one value)")
    if any(isinstance(v, (dict,)) for v in values):
        raise doc.error((*kp, "values"), f"{what}: values: expected numbers, strings or booleans")
    if len({json.dumps(v) for v in values}) != len(values):
        raise doc.error((*kp, "values"), f"{what}: values: a value is listed twice")
    return Axis(t, tuple(values), doc.where(kp))


def _sample_axis(doc: TomlFile, i: int, raw: dict, targets: _Targets, first: SampleAxis | None) -> SampleAxis:
    """One ``[[campaign.sample]]``: its distribution's parameters, and as many samples as the ``first`` axis."""
    kp = ("campaign", "sample", i)
    what = f"campaign.sample[{i}]"
    a = check_table(doc, kp, raw, _SAMPLE_KEYS, what)
    t = targets.take(kp, a["target"], what)
    dist = a["distribution"]
    params = {}
    for p in DISTRIBUTIONS[dist]:
        if a[p] is None:
            raise doc.error(kp, f"{what}: a {dist} distribution needs {' and '.join(DISTRIBUTIONS[dist])}; "
                                f"missing {p}")
        params[p] = a[p]
    for p in (p for ps in DISTRIBUTIONS.values() for p in ps):
        if p in raw and p not in params:
            raise doc.error((*kp, p), f"{what}: {p} is not a parameter of a {dist} distribution "
                                      f"({', '.join(DISTRIBUTIONS[dist])})")
    if dist == "uniform" and not params["low"] < params["high"]:
        raise doc.error((*kp, "high"), f"{what}: uniform: high {params['high']:g} must exceed low {params['low']:g}")
    for p in ("std", "sigma"):
        if p in params and not params[p] > 0:
            raise doc.error((*kp, p), f"{what}: {p} {params[p]:g} must be positive")
    n = a["samples"]
    if first is not None and n != first.samples:
        raise doc.error((*kp, "samples"), f"{what}: samples {n} differs from the {first.samples} of "
                                          f"{first.where} (sample axes are drawn jointly)")
    return SampleAxis(t, dist, params, n, a["seed"], doc.where(kp))


def _resolve_points(camp: Campaign, doc: TomlFile, bench, seq_doc: TomlFile) -> list[RunPoint]:
    """Every point of grid x samples x seeds with its resolved inputs, each distinct input checked once."""
    from host.campaign.tomlwrite import dumps

    draws = [s.draw() for s in camp.sample]
    n_samples = camp.sample[0].samples if camp.sample else 1
    base_bench = bench.source.data
    base_seq = {k: v for k, v in seq_doc.data.items()}
    base_seq["sequence"] = {k: v for k, v in seq_doc.data.get("sequence", {}).items() if k != "bench"}
    base_faults = camp.faults if camp.faults is not None else dict(bench.faults)
    axes_where = {a.target: a.where for a in (*camp.vary, *camp.sample)}
    checked: dict[str, tuple] = {}
    points: list[RunPoint] = []
    with tempfile.TemporaryDirectory(prefix="vsbench-campaign-") as tmp:
        for grid in itertools.product(*[a.values for a in camp.vary]):
            for k in range(n_samples):
                values = {a.target: v for a, v in zip(camp.vary, grid)}
                values.update({s.target: d[k] for s, d in zip(camp.sample, draws)})
                b, s, f, overrides = camp.catalog.apply(values, base_bench, base_seq, base_faults)
                b["faults"] = f
                ident = json.dumps([b, s, overrides], sort_keys=True, default=repr)
                if ident not in checked:
                    preset = _check_point(camp, doc, bench, b, s, overrides, values, axes_where, Path(tmp))
                    checked[ident] = (dumps(b), dumps(s), preset)
                bench_toml, seq_toml, preset = checked[ident]
                for seed in camp.seeds:
                    key = run_key(bench_toml, seq_toml, preset, seed, camp.code_version)
                    points.append(RunPoint(len(points), key, dict(values), k if camp.sample else None, seed,
                                           bench_toml, seq_toml, preset))
    keys = {}
    for p in points:
        if p.key in keys:
            raise doc.error(("campaign",), f"campaign: runs {keys[p.key]} and {p.index} have the same resolved inputs "
                                           f"({p.axes} and {points[keys[p.key]].axes}); an axis changes nothing")
        keys[p.key] = p.index
    return points


def run_key(bench_toml: str, sequence_toml: str, preset: dict | None, seed: int, version: str) -> str:
    blob = json.dumps({"bench": bench_toml, "sequence": sequence_toml, "preset": preset, "seed": seed,
                       "code": version}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _check_point(camp: Campaign, doc: TomlFile, bench, b: dict, s: dict, overrides: dict, values: dict,
                 axes_where: dict, tmp: Path) -> dict | None:
    """Check one resolved point with the loaders of ``vsbench run``; FileError at the campaign line of its axes."""
    from firmware_sim.faults import plan_from
    from host.campaign import presets
    from host.campaign.tomlwrite import dumps
    from host.sequence import load_sequence
    from protocol.bench_file import parse_bench

    def refuse(section: str, detail: str) -> FileError:
        mine = {t: v for t, v in values.items() if t.split(".", 1)[0] == section} or values
        first = next(iter(mine), None)
        where = axes_where.get(first, doc.where(("campaign",))) if first else doc.where(("campaign", "faults"))
        path, _, line = where.rpartition(":")
        shown = ", ".join(f"{t} = {v!r}" for t, v in mine.items())
        return FileError(path, int(line) if line.isdigit() else None, f"{shown or 'the fault plan'}: {detail}")

    try:
        rb = parse_bench(TomlFile(bench.source.path, bench.source.text, b))
    except FileError as exc:
        raise refuse("bench", f"the bench refuses it: {exc}") from None
    try:
        plan_from(b["faults"], rb, {d.name: d.device_class for d in rb.devices})
    except FileError as exc:
        raise refuse("faults", f"the fault plan refuses it: {exc.detail}") from None
    seq_file = tmp / "sequence.toml"
    seq_file.write_text(dumps(s), encoding="utf-8")
    try:
        load_sequence(seq_file, bench=rb)
    except FileError as exc:
        raise refuse("sequence", f"the sequence refuses it: {exc.detail}") from None
    if not overrides:
        return None
    module, name = camp.catalog.preset_base
    try:
        presets.build(module, name, overrides)
    except presets.PresetError as exc:
        raise refuse("preset", str(exc)) from None
    return {"module": module, "name": name, "overrides": dict(sorted(overrides.items()))}
