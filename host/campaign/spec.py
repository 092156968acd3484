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
from protocol.tomlfile import FileError, TomlFile

_CAMPAIGN_KEYS = ("name", "description", "sequence", "bench", "seeds", "metrics", "vary", "sample", "faults")
_VARY_KEYS = ("target", "values")
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("mu", "sigma")}
_SAMPLE_KEYS = ("target", "distribution", "samples", "seed", "low", "high", "mean", "std", "mu", "sigma")
MAX_POINTS = 100_000     # a bound on one campaign's runs (a typo such as samples = 1e6 is refused, not queued)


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


def _num(doc: TomlFile, kp: tuple, v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise doc.error(kp, f"{what}: expected a finite number, got {v!r}")
    return float(v)


def _int(doc: TomlFile, kp: tuple, v, what: str, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise doc.error(kp, f"{what}: expected an integer in [{lo}, {hi}], got {v!r}")
    return v


def _unknown(doc: TomlFile, table: dict, kp: tuple, known: tuple, what: str) -> None:
    for k in table:
        if k not in known:
            raise doc.error((*kp, k), f"{what}: unknown key {k!r} (known: {', '.join(known)})")


# noqa reason (C901): flat field-by-field validation of the campaign file, one error message per field
def load_campaign(path: str | Path, version: str | None = None) -> Campaign:  # noqa: C901
    """Parse and validate a campaign file and every point it makes; FileError ``path:line: ...``."""

    from host.sequence import load_sequence

    doc = TomlFile.load(path)
    data = doc.data
    for k in data:
        if k != "campaign":
            raise doc.error((k,), f"unknown section {k!r} (a campaign file holds one [campaign] table)")
    c = data.get("campaign")
    if not isinstance(c, dict):
        raise FileError(doc.path, 1, "missing [campaign] table (name, sequence, seeds)")
    _unknown(doc, c, ("campaign",), _CAMPAIGN_KEYS, "campaign")
    name = c.get("name")
    if not isinstance(name, str) or not name or "/" in name:
        raise doc.error(("campaign", "name") if "name" in c else ("campaign",),
                        f"campaign.name: expected a non-empty name without '/', got {name!r}")
    here = Path(doc.path).parent
    seq_rel = c.get("sequence")
    if not isinstance(seq_rel, str) or not seq_rel:
        raise doc.error(("campaign", "sequence") if "sequence" in c else ("campaign",),
                        "campaign.sequence: missing (path of the sequence file, relative to this file)")
    seq_path = here / seq_rel
    if not seq_path.is_file():
        raise doc.error(("campaign", "sequence"), f"campaign.sequence: {seq_path} not found")
    bench_path = None
    if "bench" in c:
        if not isinstance(c["bench"], str) or not (here / c["bench"]).is_file():
            raise doc.error(("campaign", "bench"), f"campaign.bench: {here / str(c['bench'])} not found")
        bench_path = here / c["bench"]
    seeds = c.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds:
        raise doc.error(("campaign", "seeds"), f"campaign.seeds: expected a non-empty list of integers, got {seeds!r}")
    for s in seeds:
        _int(doc, ("campaign", "seeds"), s, "campaign.seeds", 0, 2 ** 63 - 1)
    if len(set(seeds)) != len(seeds):
        raise doc.error(("campaign", "seeds"), "campaign.seeds: a seed is listed twice")
    metrics = c.get("metrics")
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
    bench_path = Path(bench.source.path)
    faults = c.get("faults")
    if faults is not None and not isinstance(faults, dict):
        raise doc.error(("campaign", "faults"), "campaign.faults: expected a table ([campaign.faults])")
    seq_doc = TomlFile.load(seq_path)
    catalog = build_catalog(bench, seq_doc.data, faults if faults is not None else bench.faults)
    seen_targets: dict[str, str] = {}

    def target_of(kp: tuple, table: dict, what: str) -> str:
        t = table.get("target")
        if not isinstance(t, str) or not t:
            raise doc.error(
                kp if "target" not in table else (*kp, "target"),
                f"{what}: missing target (a dotted path; vsbench campaign --targets FILE lists them)",
            )
        if t not in catalog.targets:
            near = catalog.nearest(t)
            hint = f" (nearest: {', '.join(near)})" if near else ""
            raise doc.error((*kp, "target"), f"{what}: unknown target {t!r}{hint}")
        if t in seen_targets:
            raise doc.error((*kp, "target"), f"{what}: target {t!r} already varied at {seen_targets[t]}")
        seen_targets[t] = doc.where((*kp, "target"))
        return t

    vary = []
    raw_vary = c.get("vary", [])
    if not isinstance(raw_vary, list):
        raise doc.error(("campaign", "vary"), "campaign.vary: expected [[campaign.vary]] tables")
    for i, a in enumerate(raw_vary):
        kp = ("campaign", "vary", i)
        what = f"campaign.vary[{i}]"
        _unknown(doc, a, kp, _VARY_KEYS, what)
        t = target_of(kp, a, what)
        values = a.get("values")
        if not isinstance(values, list):
            raise doc.error(
                (*kp, "values") if "values" in a else kp, f"{what}: values: expected a list, got {values!r}"
            )
        if not values:
            raise doc.error((*kp, "values"), f"{what}: values: empty axis (give at least one value)")
        if any(isinstance(v, (dict,)) for v in values):
            raise doc.error((*kp, "values"), f"{what}: values: expected numbers, strings or booleans")
        if len({json.dumps(v) for v in values}) != len(values):
            raise doc.error((*kp, "values"), f"{what}: values: a value is listed twice")
        vary.append(Axis(t, tuple(values), doc.where(kp)))
    sample = []
    raw_sample = c.get("sample", [])
    if not isinstance(raw_sample, list):
        raise doc.error(("campaign", "sample"), "campaign.sample: expected [[campaign.sample]] tables")
    for i, a in enumerate(raw_sample):
        kp = ("campaign", "sample", i)
        what = f"campaign.sample[{i}]"
        _unknown(doc, a, kp, _SAMPLE_KEYS, what)
        t = target_of(kp, a, what)
        dist = a.get("distribution")
        if dist not in DISTRIBUTIONS:
            raise doc.error((*kp, "distribution") if "distribution" in a else kp,
                            f"{what}: distribution: {dist!r} is not one of {', '.join(DISTRIBUTIONS)}")
        params = {}
        for p in DISTRIBUTIONS[dist]:
            if p not in a:
                raise doc.error(kp, f"{what}: a {dist} distribution needs {' and '.join(DISTRIBUTIONS[dist])}; "
                                    f"missing {p}")
            params[p] = _num(doc, (*kp, p), a[p], f"{what}: {p}")
        for p in a:
            if p in _SAMPLE_KEYS[4:] and p not in params:
                raise doc.error((*kp, p), f"{what}: {p} is not a parameter of a {dist} distribution "
                                          f"({', '.join(DISTRIBUTIONS[dist])})")
        if dist == "uniform" and not params["low"] < params["high"]:
            raise doc.error(
                (*kp, "high"), f"{what}: uniform: high {params['high']:g} must exceed low {params['low']:g}"
            )
        for p in ("std", "sigma"):
            if p in params and not params[p] > 0:
                raise doc.error((*kp, p), f"{what}: {p} {params[p]:g} must be positive")
        if "samples" not in a:
            raise doc.error(kp, f"{what}: missing samples (how many values to draw)")
        n = _int(doc, (*kp, "samples"), a["samples"], f"{what}: samples", 1, MAX_POINTS)
        if "seed" not in a:
            raise doc.error(kp, f"{what}: missing seed (the sampling seed: the same file draws the same values)")
        seed = _int(doc, (*kp, "seed"), a["seed"], f"{what}: seed", 0, 2 ** 63 - 1)
        if sample and n != sample[0].samples:
            raise doc.error((*kp, "samples"), f"{what}: samples {n} differs from the {sample[0].samples} of "
                                              f"{sample[0].where} (sample axes are drawn jointly)")
        sample.append(SampleAxis(t, dist, params, n, seed, doc.where(kp)))
    total = math.prod(len(a.values) for a in vary) * (sample[0].samples if sample else 1) * len(seeds)
    if total > MAX_POINTS:
        raise doc.error(("campaign",), f"campaign: {total} runs exceed the {MAX_POINTS} a campaign may hold")
    camp = Campaign(name=name, description=str(c.get("description", "")), path=doc.path, sequence_path=str(seq_path),
                    bench_path=str(bench_path), seeds=tuple(seeds), metrics=tuple(metrics) if metrics else None,
                    vary=tuple(vary), sample=tuple(sample), faults=faults, catalog=catalog,
                    code_version=version if version is not None else code_version())
    camp.points = _resolve_points(camp, doc, bench, seq_doc)
    return camp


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
