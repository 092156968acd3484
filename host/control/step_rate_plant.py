"""Paper 002's tension loop with the stepper output read as a step rate: the plant integrates.

The Uno "outputs pulses to the stepper driver" (notes 002 §4): read as a step rate, the carriage speed is
g u (m/s per controller unit, the one unknown scale) and, through a tendon of stiffness k (N/m), the
tension obeys dT/dt = k g u: an integrator of gain K = k g.  The PID output is limited to +-u_max
(controller units; the runner's velocity path uses 10), i.e. the stepper's top step rate.

``simulate`` runs the switching PID (host.control.switching_pid, the very controller the runner uses) on
that plant at 100 Hz; ``fit_rate_scale`` finds g so that the Ziegler-Nichols run (Kp 0.15, Ki 3, Kd 0.15)
rises (10-90 %) in the paper's 70 s; with that one scale fixed the two-stage law's rise is a prediction.
``closed_loop`` gives the unsaturated loop's natural frequency and damping, the reason the prediction
comes out as it does: (1 + K Kd) s^2 + K Kp s + K Ki = 0, so w_n^2 = K Ki / (1 + K Kd) and
zeta = K Kp / (2 w_n (1 + K Kd)): Ki alone sets the speed, Kp only the damping.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from host.control.step_metrics import step_metrics
from host.control.switching_pid import GainStage, SwitchingPid, SwitchingPidConfig

ZN_STAGES = (GainStage(0.15, 3.0, 0.15),)       # paper 002 §4, one stage
PAPER_ZN_RISE_S = 70.0                          # paper 002 Fig. 5 / §4
PAPER_TWO_STAGE_RISE_S = 25.0
STEP_N = 3.0                                    # the paper's 0 -> 3 N step
OUTPUT_LIMIT = 10.0                             # the runner's velocity-output limit (host/run/loops.py)


@dataclass(frozen=True)
class StepResult:
    rise_time_s: float
    overshoot_pct: float
    settling_time_s: float


def pid_config(law: str, output_limit: float = OUTPUT_LIMIT) -> SwitchingPidConfig:
    """``"zn"`` (one stage) or ``"two_stage"`` (paper 002's default), output within +-``output_limit``."""
    if law == "zn":
        return SwitchingPidConfig.paper_002(stages=ZN_STAGES, output_min=-output_limit, output_max=output_limit)
    if law == "two_stage":
        return SwitchingPidConfig.paper_002(output_min=-output_limit, output_max=output_limit)
    raise ValueError(f"law {law!r}: expected 'zn' or 'two_stage'")


def simulate(law: str, gain_n_per_s: float, duration_s: float = 400.0, rate_hz: float = 100.0,
             output_limit: float = OUTPUT_LIMIT, step_n: float = STEP_N) -> StepResult:
    """0 -> ``step_n`` N on dT/dt = K u (T >= 0: a tendon only pulls), exact over each held output."""
    pid = SwitchingPid(pid_config(law, output_limit))
    pid.set_target(step_n)
    dt = 1.0 / rate_hz
    ts, ys, y = [], [], 0.0
    for k in range(int(duration_s * rate_hz)):
        t = k * dt
        u = pid.step(t, y).output
        y = max(0.0, y + gain_n_per_s * u * dt)
        ts.append(t + dt)
        ys.append(y)
    m = step_metrics(ts, ys, step_n, start=0.0, tail_s=10.0)
    return StepResult(m.rise_time_s, m.overshoot_pct, m.settling_time_s)


def fit_rate_scale(tendon_n_per_m: float, target_rise_s: float = PAPER_ZN_RISE_S,
                   output_limit: float = OUTPUT_LIMIT) -> float:
    """g (m/s per controller unit) whose ZN run rises in ``target_rise_s`` (bisection in log g; the rise
    falls monotonically as g grows)."""
    lo, hi = 1e-9, 1e-1
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        rise = simulate("zn", tendon_n_per_m * mid, output_limit=output_limit).rise_time_s
        lo, hi = (mid, hi) if (math.isnan(rise) or rise > target_rise_s) else (lo, mid)
    return math.sqrt(lo * hi)


def closed_loop(gain_n_per_s: float, kp: float, ki: float = 3.0, kd: float = 0.15) -> tuple[float, float]:
    """(w_n rad/s, zeta) of the unsaturated loop PID + K/s."""
    a = 1.0 + gain_n_per_s * kd
    wn = math.sqrt(gain_n_per_s * ki / a)
    return wn, gain_n_per_s * kp / (2.0 * wn * a)
