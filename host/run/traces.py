"""Recorders of closed-loop responses during steps, and their summary metrics (issue 8 acceptance).

``TensionTrace``: one tension loop during a ``set_tensions`` step: the filtered force (the PID's input),
each new raw load-cell reading and the gain switches; ``response(tail_s)`` gives rise time, overshoot,
settling time (``host.control.step_metrics``), the steady-state error (mean of target - filtered force
over the last ``tail_s``, N) and the load-cell noise it is compared to (std of the raw readings about
their linear trend over the same tail, N: the trend is the loop's last approach, not sensor noise).
"""
from __future__ import annotations

import math

import numpy as np

from host.control.step_metrics import step_metrics

# Assumed: a step smaller than this (N) is a hold, not a step response (no metrics).
MIN_STEP_N = 0.05


class TensionTrace:
    def __init__(self, loop, t: float) -> None:
        self.loop = loop
        self.t0 = t
        self.start_n = loop.force_n() if loop.force_n() is not None else loop.start_n
        self.n_switches0 = len(loop.switches)
        self.t: list[float] = []
        self.y: list[float] = []
        self.raw_t: list[float] = []
        self.raw: list[float] = []
        self._raw_stamp = None

    def sample(self, t: float) -> None:
        f = self.loop.force_n()
        if f is not None:
            self.t.append(t - self.t0)
            self.y.append(f)
        cell = self.loop.loadcell
        if cell.status_t is not None and cell.status_t != self._raw_stamp and cell.force_n is not None:
            self._raw_stamp = cell.status_t
            self.raw_t.append(t - self.t0)
            self.raw.append(float(cell.force_n))

    def response(self, tail_s: float) -> dict | None:
        target = self.loop.target_n
        if abs(target - self.start_n) < MIN_STEP_N or len(self.t) < 2:
            return None
        tail_s = max(tail_s, 0.1)
        m = step_metrics(self.t, self.y, target, start=self.start_n, tail_s=tail_s)
        t_end = self.t[-1]
        tt = np.asarray([x for x in self.raw_t if x >= t_end - tail_s])
        tail = np.asarray(self.raw[len(self.raw) - tt.size:])
        mean = float(np.mean(tail)) if tail.size else math.nan
        if tail.size > 3:      # noise = std about the linear trend (a slow final approach is not noise)
            resid = tail - np.polyval(np.polyfit(tt, tail, 1), tt)
            std = float(np.sqrt(np.sum(resid ** 2) / (tail.size - 2)))
        else:
            std = math.nan
        switches = self.loop.switches[self.n_switches0:]
        return {
            "start_n": self.start_n, "target_n": target, "ramp_s": self.loop.ramp_s,
            "rise_time_s": m.rise_time_s, "overshoot_pct": m.overshoot_pct, "settling_time_s": m.settling_time_s,
            "steady_state_error_n": m.steady_state_error, "steady_window_s": tail_s,
            "loadcell_noise_std_n": std, "raw_mean_n": mean, "raw_samples": int(tail.size),
            "gain_switches": len(switches),
            "gain_switch_log": [{"t_s": round(s.t - self.t0, 6), "from_stage": s.from_stage, "to_stage": s.to_stage,
                                 "error_n": s.error} for s in switches],
        }


def tension_metrics(records: list[dict]) -> dict:
    """Summary metrics: every stepped tension in ``tension_steps``; the first ``report_step_response`` step's
    first tension at the top level (``rise_time_s``, ``overshoot_pct``, ``gain_switches``, ...)."""
    if not records:
        return {}
    steps = []
    for rec in records:
        for role, r in rec["responses"].items():
            steps.append({"label": rec["label"], "name": rec["name"], "bindings": rec["bindings"], "role": role,
                          **{k: v for k, v in r.items() if k != "gain_switch_log"}})
    out: dict = {"tension_steps": steps}
    reported = [rec for rec in records if rec["report"]]
    if reported:
        role, r = next(iter(reported[0]["responses"].items()))
        out.update({k: r[k] for k in ("rise_time_s", "overshoot_pct", "settling_time_s", "gain_switches",
                                      "steady_state_error_n", "loadcell_noise_std_n", "start_n", "target_n")})
        out["step_response_role"] = role
        out["gain_switch_log"] = r["gain_switch_log"]
    for rec in reported:    # paper 002's comparison: each law's first reported step, by the law's name
        prefix = LAW_METRIC_PREFIX.get(rec.get("pid"))
        if prefix is None or f"{prefix}_rise_time_s" in out:
            continue
        r = next(iter(rec["responses"].values()))
        for k in ("rise_time_s", "overshoot_pct", "settling_time_s"):
            out[f"{prefix}_{k}"] = r[k]
        out[f"{prefix}_output"] = rec.get("output")
    return out


LAW_METRIC_PREFIX = {"single_002": "zn", "paper_002": "two_stage"}
"""Metric prefixes of the tension laws: paper 002's Ziegler-Nichols one-stage gains and its switching PID."""


def length_metrics(results: list[dict]) -> dict:
    """eREM length targets (``set_lengths``): every muscle target in ``length_targets``, the worst final
    error (mm, from the DAQ's potentiometer reading) and the most lock cycles any one target needed."""
    if not results:
        return {}
    return {"length_targets": results,
            "max_final_error_mm": max(abs(r["error_m"]) for r in results) * 1e3,
            "max_lock_cycles_per_target": max(r["lock_cycles"] for r in results),
            "all_converged": all(r["converged"] for r in results)}
