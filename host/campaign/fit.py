"""Calibration across recorded runs: least-squares fit of robot-model parameters (``preset.<parameter>``
targets, with bounds) to what the runs measured, every residual evaluation spread over Dask workers (one
task per run).

    [fit]
    name = "isbister-modulus"
    campaign = "../../campaigns/tension-step-grid"   # the completed runs of a campaign directory, or
    runs = ["../runs/a", "../runs/b*"]              # run directories (globs), relative to this file
    bench = "../benches/isbister-endoscope.toml"    # the bench of plain run directories (campaign runs carry theirs)
    where = { "preset.youngs_modulus" = 1.5e11 }    # optional: only the campaign runs with these axis values
    measurement = "tip_pose"

    [[fit.parameter]]
    target = "preset.youngs_modulus"
    initial = 2.0e11
    lower = 1.0e11
    upper = 3.0e11

Measurement ``tip_pose`` (tendon robots, ``models.tendon``): for every ``measure_pose`` step of a run, the
tip the model predicts at the whole tensions the load cells read over that step's averaging window, with the
step's tip load, minus the tip the tracker measured, in mm.  Whole tensions come from the raw counts less the
cell's no-load zero (``[devices.model] zero_offset_counts`` of a simulated cell, else ``[devices.params]
offset``), times its scale: a tare would hide the tension the rod's sag puts on the upper tendon at rest.
A run recorded by a campaign keeps its own preset overrides; the fitted parameters replace those of the same name.

Measurement ``stiffness`` (the rod-driven robot, the simulator's plant replayed): for every
``measure_stiffness`` of a run, the plant of the run's bench, with the candidate parameters, solved at the
slider positions and SMA temperatures the run recorded over the unloaded and the loaded averaging windows
(unloaded first, cold, so that the clamp's lock reference is taken unloaded as in the run), minus the
measured deflection (loaded - unloaded tip), in mm.  The uncertainty is the standard
error from the Jacobian at the optimum: cov = s^2 (J^T J)^-1, s^2 = sum(r^2) / (m - n).
"""
from __future__ import annotations

import atexit
import csv
import functools
import glob
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path

from protocol.toml_table import Key, check_table
from protocol.tomlfile import FileError, TomlFile

MEASUREMENTS = {"tip_pose": "tendon", "stiffness": "rod-driven"}     # measurement -> the robot it fits
_FIT_KEYS = {
    "name": Key("text"),
    "campaign": Key("text", None, help="a campaign directory, relative to this file"),
    "runs": Key("any", None, help="run directories (globs), relative to this file"),
    "bench": Key("text", None, help="the bench of plain run directories"),
    "where": Key("table", {}, help="campaign axis values the runs must have"),
    "measurement": Key("text", "tip_pose", choices=tuple(MEASUREMENTS)),
    "parameter": Key("tables", help="[[fit.parameter]] tables (target, initial, lower, upper)"),
}
_PARAM_KEYS = {"target": Key("text", help="preset.<parameter>"), "initial": Key("number"), "lower": Key("number"),
               "upper": Key("number")}


@dataclass(frozen=True)
class FitParameter:
    target: str
    name: str          # the preset parameter
    initial: float
    lower: float
    upper: float


@dataclass
class FitSpec:
    name: str
    path: str
    measurement: str
    parameters: tuple
    runs: list          # [{"dir", "bench_toml", "preset": {module, name, overrides} | None}]


def load_fit(path: str | Path) -> FitSpec:
    """Parse and check a fit file and the runs it names; FileError ``path:line: ...``."""
    from host.campaign import presets

    doc = TomlFile.load(path)
    for k in doc.data:
        if k != "fit":
            raise doc.error((k,), f"unknown section {k!r} (a fit file holds one [fit] table)")
    if not isinstance(doc.data.get("fit"), dict):
        raise FileError(doc.path, 1, "missing [fit] table")
    f = check_table(doc, ("fit",), doc.data["fit"], _FIT_KEYS)
    if "/" in f["name"]:
        raise doc.error(("fit", "name"), f"fit.name: expected a name, got {f['name']!r}")
    here = Path(doc.path).parent
    dirs = _run_dirs(doc, f, here)
    bench_file = None
    if f["bench"] is not None:
        bench_file = here / f["bench"]
        if not bench_file.is_file():
            raise doc.error(("fit", "bench"), f"fit.bench: {bench_file} not found")
    runs = [_run(doc, f, d, bench_file) for d in dirs]
    base = (runs[0]["module"], runs[0]["name"])
    known = presets.parameters(*base)
    if not f["parameter"]:
        raise doc.error(("fit",), "fit: needs at least one [[fit.parameter]] (target, initial, lower, upper)")
    params = [_parameter(doc, i, p, known, base[1]) for i, p in enumerate(f["parameter"])]
    return FitSpec(f["name"], doc.path, f["measurement"], tuple(params), runs)


def _run_dirs(doc: TomlFile, f: dict, here: Path) -> list[Path]:
    """The run directories to fit: a campaign's completed runs (those matching ``where``) or ``runs`` globs."""
    dirs: list[Path] = []
    if (f["campaign"] is None) == (f["runs"] is None):
        raise doc.error(("fit",), "fit: give exactly one of campaign (a campaign directory) or runs (run directories)")
    where = f["where"]
    if f["campaign"] is not None:
        cdir = here / f["campaign"]
        meta_path = cdir / "campaign.json"
        if not meta_path.is_file():
            raise doc.error(("fit", "campaign"), f"fit.campaign: {meta_path} not found (not a campaign directory)")
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        for run in meta.get("runs", []):
            if all(run["axes"].get(t) == v for t, v in where.items()) and (cdir / "runs" / run["key"]).is_dir():
                dirs.append(cdir / "runs" / run["key"])
        if where and not dirs:
            raise doc.error(("fit", "where"), f"fit.where: no completed run of {cdir} has {where}")
    else:
        if where:
            raise doc.error(("fit", "where"), "fit.where: selects among a campaign's runs; not with runs")
        raw = f["runs"]
        if not isinstance(raw, list) or not raw or not all(isinstance(r, str) for r in raw):
            raise doc.error(("fit", "runs"), "fit.runs: expected a non-empty list of run directories")
        for r in raw:
            hits = sorted(glob.glob(str(here / r)))
            if not hits:
                raise doc.error(("fit", "runs"), f"fit.runs: {here / r} matches no directory")
            dirs += [Path(h) for h in hits]
    if not dirs:
        raise doc.error(("fit",), "fit: no run directories to fit")
    return dirs


def _run(doc: TomlFile, f: dict, d: Path, bench_file: Path | None) -> dict:
    """One finished run to fit: its bench (carried, or ``fit.bench``), preset and recorded overrides."""
    from host.campaign import presets
    from host.campaign.worker import BENCH_FILE, POINT_FILE
    from protocol.bench_file import parse_bench

    measurement = f["measurement"]
    if not (d / "summary.json").is_file():
        raise doc.error(("fit", "campaign" if f["campaign"] is not None else "runs"),
                        f"fit: {d} has no summary.json (not a finished run)")
    bt = d / BENCH_FILE if (d / BENCH_FILE).is_file() else bench_file
    if bt is None:
        raise doc.error(("fit",), f"fit: {d} does not carry its bench (not a campaign run); give fit.bench")
    bench = parse_bench(TomlFile.load(bt))
    pb = presets.base_preset(bench)
    if pb is None or bench.robot != MEASUREMENTS[measurement]:
        raise doc.error(("fit", "measurement"), f"fit.measurement {measurement}: run {d} is a {bench.robot!r} "
                                                f"robot; {measurement} fits {MEASUREMENTS[measurement]} robots")
    point = json.loads((d / POINT_FILE).read_text(encoding="utf-8")) if (d / POINT_FILE).is_file() else {}
    overrides = (point.get("preset") or {}).get("overrides", {})
    return {"dir": str(d), "module": pb[0], "name": pb[1], "overrides": overrides, "bench": str(bt),
            "measurement": measurement}


def _parameter(doc: TomlFile, i: int, raw: dict, known, preset_name: str) -> FitParameter:
    """One ``[[fit.parameter]]``: a parameter of the runs' preset with lower < initial < upper, initial != 0."""
    import difflib

    kp = ("fit", "parameter", i)
    p = check_table(doc, kp, raw, _PARAM_KEYS, f"fit.parameter[{i}]")
    t = p["target"]
    if not t.startswith("preset.") or t[len("preset."):] not in known:
        near = difflib.get_close_matches(t, [f"preset.{k}" for k in known], n=3, cutoff=0.5)
        raise doc.error((*kp, "target"), f"fit.parameter[{i}]: target {t!r} is not a model parameter of preset "
                                         f"{preset_name!r}"
                                         + (f" (nearest: {', '.join(near)})" if near else " (preset.<parameter>)"))
    if not p["lower"] < p["initial"] < p["upper"]:
        raise doc.error((*kp, "initial"), f"fit.parameter[{i}]: needs lower < initial < upper, got "
                                          f"{p['lower']:g}, {p['initial']:g}, {p['upper']:g}")
    if p["initial"] == 0:
        raise doc.error((*kp, "initial"), f"fit.parameter[{i}]: initial must be non-zero (it scales the fit)")
    return FitParameter(t, t[len("preset."):], p["initial"], p["lower"], p["upper"])


def pose_observations(run_dir: str | Path) -> list[dict]:
    """Each measure_pose of a run: {"step", "tip_m", "tensions_n" (tension:1..N over its window), "load_n"}."""
    run_dir = Path(run_dir)
    s = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    poses = {(p.get("label"), p.get("name")): p for p in (s.get("metrics") or {}).get("poses", [])}
    steps = [st for st in s.get("steps", []) if st.get("type") == "measure_pose" and st.get("result")]
    if not steps:
        return []
    with open(run_dir / "signals.csv", newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = [r for r in reader]
    bench_file = run_dir / "campaign_bench.toml"
    cells = {}       # tendon index -> (raw-counts column, zero counts, N per count)
    if bench_file.is_file():
        from protocol.bench_file import load_bench
        from protocol.spec import load_spec

        spec = load_spec()
        for d in load_bench(bench_file).devices:
            if d.device_class == "loadcell" and d.role.startswith("tension:"):
                params = spec.classes["loadcell"].params
                scale = float(d.params.get("scale", params["scale"].default))
                zero = float(d.model.get("zero_offset_counts", d.params.get("offset", params["offset"].default)))
                cells[int(d.role.split(":", 1)[1])] = (header.index(f"{d.name}.raw_counts[count]"), zero, scale)
    t = [float(r[0]) for r in rows]

    def mean(col: int, a: float, b: float) -> float:
        vals = [float(rows[i][col]) for i, ti in enumerate(t) if a <= ti <= b and rows[i][col] not in ("", "nan")]
        return sum(vals) / len(vals) if vals else math.nan

    out = []
    for st in steps:
        a, b = float(st["t_start_s"]), float(st["t_end_s"])
        tensions = [max(0.0, (mean(col, a, b) - zero) * scale) for _, (col, zero, scale) in sorted(cells.items())]
        pose = poses.get((st.get("label"), st.get("name")), {})
        out.append({"step": st.get("name"), "tip_m": list(st["result"]["tip_m"]), "tensions_n": tensions,
                    "load_n": list(pose.get("load_n", [0.0, 0.0, 0.0]))})
    return out


@functools.lru_cache(maxsize=64)
def _solver(module: str, name: str, overrides_json: str):
    from host.campaign import presets
    from models.tendon import WarmTendonSolver
    return WarmTendonSolver(presets.build(module, name, json.loads(overrides_json)))


def run_residuals(run: dict, observations: list[dict], values: dict) -> list[float]:
    """Model minus measured tip (mm, x y z per pose) of one run with the parameters ``values``."""
    overrides = {**run["overrides"], **values}
    solver = _solver(run["module"], run["name"], json.dumps(overrides, sort_keys=True))
    out = []
    for ob in observations:
        sol = solver.solve(ob["tensions_n"], tuple(ob["load_n"]))
        tip = sol.tip_position
        out += [1e3 * (float(tip[i]) - float(ob["tip_m"][i])) for i in range(3)]
    return out


def _window_mean(header: list, rows: list, t: list, column: str, a: float, b: float) -> float:
    col = header.index(column)
    vals = [float(rows[i][col]) for i, ti in enumerate(t) if a <= ti <= b and rows[i][col] not in ("", "nan")]
    if not vals:
        raise ValueError(f"no {column} samples in [{a:g}, {b:g}] s")
    return sum(vals) / len(vals)


def stiffness_observations(run_dir: str | Path, bench_file: str | Path) -> list[dict]:
    """Each measure_stiffness of a rod-driven run: plant inputs (slider positions, SMA temperatures and
    currents) over the unloaded and loaded windows, the load and the measured deflection."""
    from protocol.bench_file import load_bench

    run_dir = Path(run_dir)
    bench = load_bench(bench_file)
    s = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    with open(run_dir / "signals.csv", newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = list(reader)
    t = [float(r[0]) for r in rows]
    by_role = {d.role: d.name for d in bench.devices}
    motors = [f"{by_role[f'rod:{m}:{j}']}.position[m]" for m in (1, 2) for j in (1, 2, 3)]
    smas = [by_role.get(f"sma:{m}") for m in (1, 2)]
    period = bench.of_class("tracker")[0].status_period_s
    steps = {(st["label"], json.dumps(st.get("bindings", {}), sort_keys=True)): st for st in s.get("steps", [])
             if st.get("type") == "measure_stiffness"}
    out = []
    for m in (s.get("metrics") or {}).get("stiffness", []):
        st = steps.get((m["label"], json.dumps(m.get("bindings", {}), sort_keys=True)))
        if st is None:
            continue
        n0, n1 = m.get("samples", [25, 25])
        windows = ((st["t_start_s"], st["t_start_s"] + n0 * period), (st["t_end_s"] - n1 * period, st["t_end_s"]))

        def inputs(a, b):
            d = [_window_mean(header, rows, t, c, a, b) for c in motors]
            temps = [_window_mean(header, rows, t, f"{n}.temperature[degC]", a, b) if n else 20.0 for n in smas]
            amps = [_window_mean(header, rows, t, f"{n}.current[A]", a, b) if n else 0.0 for n in smas]
            return d + temps + amps

        out.append({"step": m.get("name"), "bindings": m.get("bindings", {}), "force_n": list(m["force_n"]),
                    "before": inputs(*windows[0]), "after": inputs(*windows[1]),
                    "deflection_m": [a - b for a, b in zip(m["tip_loaded_m"], m["tip_before_m"])]})
    return out


@functools.lru_cache(maxsize=16)
def _plant(bench_file: str, module: str, name: str, overrides_json: str):
    """The simulator's plant of a bench with the preset overrides (a Simulator on a private virtual bus)."""
    import os

    from firmware_sim.simulator import Simulator
    from host.campaign import presets
    from protocol.bench_file import parse_bench
    from protocol.clock import SimClock
    from protocol.transport import BusConfig, open_bus

    doc = TomlFile.load(bench_file)
    derived = presets.register_override(module, name, json.loads(overrides_json))
    bench = parse_bench(TomlFile(doc.path, doc.text, {**doc.data, "plant": {**doc.data.get("plant", {}),
                                                                          "model_preset": derived}}))
    bus = open_bus(BusConfig("virtual", f"vsbench-fit-{os.getpid()}-{next(_plant_ids)}"))
    atexit.register(bus.shutdown)       # the plant lives as long as the process (cached)
    return Simulator(bench, bus, SimClock(), seed=0).plant


_plant_ids = itertools.count()


def stiffness_residuals(run: dict, observations: list[dict], values: dict) -> list[float]:
    """Model minus measured deflection (mm, x y z per stiffness measurement) of one rod-driven run."""
    import numpy as np

    overrides = {**run["overrides"], **values}
    plant = _plant(run["bench"], run["module"], run["name"], json.dumps(overrides, sort_keys=True))
    out = []
    for ob in observations:
        before = np.asarray(ob["before"], float)
        cold = before.copy()
        cold[6:8] = -1e3              # below ambient: no clamp friction, the lock reference is released
        plant.solve(cold, np.zeros(3), None)
        unloaded = plant.solve(before, np.zeros(3), None)
        loaded = plant.solve(np.asarray(ob["after"], float), np.asarray(ob["force_n"], float), unloaded)
        d = np.asarray(loaded.tip_position) - np.asarray(unloaded.tip_position)
        out += [1e3 * (float(d[i]) - float(ob["deflection_m"][i])) for i in range(3)]
    return out


def observations_of(run: dict) -> list[dict]:
    if run.get("measurement") == "stiffness":
        return stiffness_observations(run["dir"], run["bench"])
    return pose_observations(run["dir"])


def residuals_of(run: dict, observations: list[dict], values: dict) -> list[float]:
    if run.get("measurement") == "stiffness":
        return stiffness_residuals(run, observations, values)
    return run_residuals(run, observations, values)


def fit(spec: FitSpec, client) -> dict:
    """Least squares over every run (residual evaluations mapped over ``client``'s workers)."""
    import numpy as np
    from scipy.optimize import least_squares

    obs = [observations_of(r) for r in spec.runs]
    if not any(obs):
        raise ValueError(f"no run has a measurement to fit ({spec.measurement})")
    runs_f = client.scatter(spec.runs, broadcast=True)
    obs_f = client.scatter(obs, broadcast=True)
    scale = np.array([p.initial for p in spec.parameters])
    evaluations = [0]
    per_run: list = []

    def residuals(x):
        values = {p.name: float(v) for p, v in zip(spec.parameters, x * scale)}
        futs = client.map(residuals_of, runs_f, obs_f, [values] * len(spec.runs), pure=False)
        parts = client.gather(futs)
        evaluations[0] += 1
        per_run[:] = parts
        return np.concatenate([np.asarray(p, float) for p in parts])

    lo = np.array([p.lower for p in spec.parameters]) / scale
    hi = np.array([p.upper for p in spec.parameters]) / scale
    res = least_squares(residuals, np.ones(len(scale)), bounds=(lo, hi), x_scale="jac", diff_step=1e-4)
    m, n = res.fun.size, res.x.size
    dof = max(1, m - n)
    s2 = float(res.fun @ res.fun) / dof
    try:
        cov = s2 * np.linalg.inv(res.jac.T @ res.jac)
        std = np.sqrt(np.clip(np.diag(cov), 0.0, None)) * scale
    except np.linalg.LinAlgError:
        std = np.full(n, math.inf)
    residuals(res.x)    # per_run at the optimum
    return {"name": spec.name, "file": spec.path, "measurement": spec.measurement, "success": bool(res.success),
            "message": str(res.message), "evaluations": evaluations[0], "residuals": int(m),
            "rms_mm": float(math.sqrt(float(res.fun @ res.fun) / m)),
            "parameters": [{"target": p.target, "initial": p.initial, "lower": p.lower, "upper": p.upper,
                            "value": float(v), "std": float(sd)}
                           for p, v, sd in zip(spec.parameters, res.x * scale, std)],
            "runs": [{"dir": r["dir"], "poses": len(o), "rms_mm": float(math.sqrt(np.mean(np.square(pr))))
                      if len(pr) else None, "residuals_mm": [float(v) for v in pr]}
                     for r, o, pr in zip(spec.runs, obs, per_run)]}
