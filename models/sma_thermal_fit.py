"""Fit of the two-node SMA thermal model (``models.sma_thermal.TwoNodeSmaThermal``) to paper 000 §5.5.

Data (§5.5, the only timing the paper gives, no trace): at 2 A the springs "reach the phase-transition
temperature within 1-2 seconds" and "the stiffness will soon have a significant increase in 5-6 seconds";
"at room temperature around 20 degC, the SMA spring will take about 22-29 seconds to cool down and unload
the internal stress".  Read as:

- ``time_to_transition_s``: wire from 20 degC to the transition temperature (A_f = 80 degC, Table 2) at
  2 A: target the middle of 1-2 s, 1.5 s (half-range 0.5 s as its scale);
- ``time_to_unlock_s``: switched off from the 2 A steady state, wire down to the unlock temperature, the
  temperature at which the lock chain's clamp friction (``models.rod_driven.sma_lock``) has fallen to
  ``unload_fraction`` (10 %, assumed) of its hot value: target 25.5 s (half-range 3.5 s);
- the stiffness "significant increase in 5-6 s" is not fitted; two readings are reported as checks:
  ``time_to_stiffness_90_s`` (the lock chain's friction at 90 % of its steady 2 A value) and
  ``time_to_settle_s`` (the wire within 5 % of its steady rise).

Constraint: the steady conductance (series G_wb, G_ba) equals the lock chain's calibrated h A
(``YANG_SMA_STEADY_H_W_M2K`` over the Table 2 wire surface), so the calibrated statics do not move.
Unknowns: C_w and G_wb fitted (G_ba follows); the body's capacity C_b is an assumption
(``BODY_CAPACITY_J_K``: the parts the wire heats, a few grams of metal), because two times cannot fix three
unknowns; ``sensitivity`` refits for other C_b.  The fit is exact (two targets, two unknowns), so its
residuals say only that a solution exists; what it predicts is every other current and the traces.
C_w comes out well below the wire's own m c (0.45 J/K, Table 2 geometry, handbook c): with R = 1 ohm
(Table 2) 2 A is 4 W, which heats 0.45 J/K by at most 8.9 K/s, so no network containing the whole wire
reaches 80 degC in under 6.7 s; the paper's 1-2 s needs a smaller effective mass (or more power).  This
is a finding, reported, not hidden.  scipy is imported here only (not by the simulator or the CLI's --help).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from models.sma_thermal import (
    YANG_SMA_STEADY_H_W_M2K,
    SmaThermalParams,
    TwoNodeSmaThermal,
    steady_temperature_c,
)

TRANSITION_TARGET_S = (1.5, 0.5)       # §5.5: 1-2 s (middle, half-range)
UNLOCK_TARGET_S = (25.5, 3.5)          # §5.5: 22-29 s
SETTLE_FRACTION = 0.95                 # a reading of "stiffness rises in 5-6 s": wire within 5 % of its rise
BODY_CAPACITY_J_K = 4.0                # assumed: ~10 g of brass/steel (thread anchor, lever, clamp) the wire heats
CURRENT_A = 2.0                        # §5.5


@dataclass(frozen=True)
class ThermalTimes:
    time_to_transition_s: float
    time_to_unlock_s: float
    time_to_settle_s: float
    time_to_stiffness_90_s: float
    unlock_temperature_c: float
    steady_wire_c: float
    steady_body_c: float


def steady_conductance_w_k() -> float:
    """The lock chain's calibrated h A: the yang-sma h over the Table 2 wire surface, W/K."""
    return replace(SmaThermalParams(), h_w_m2k=YANG_SMA_STEADY_H_W_M2K).conductance_w_k


def unlock_temperature_c(robot, thermal, current_a: float) -> float:
    """Wire temperature at which the clamp friction of ``robot``'s lock chain is ``thermal.unload_fraction``
    of its value at the steady temperature of ``current_a`` (bisection; friction rises with T)."""
    from models.rod_driven import sma_lock

    hot_c = steady_temperature_c(thermal, current_a)
    want = thermal.unload_fraction * sma_lock.clamp_friction_at_temperature_n(robot, hot_c)
    lo, hi = thermal.ambient_c, hot_c
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if sma_lock.clamp_friction_at_temperature_n(robot, mid) < want else (lo, mid)
    return hi


def friction_temperature_c(robot, thermal, current_a: float, fraction: float) -> float:
    """Wire temperature at which the friction reaches ``fraction`` of its steady value at ``current_a``."""
    return unlock_temperature_c(robot, replace(thermal, unload_fraction=fraction), current_a)


def times(robot, thermal: TwoNodeSmaThermal, current_a: float = CURRENT_A) -> ThermalTimes:
    """Paper 000's three times for ``thermal`` at ``current_a`` (definitions in the module docstring)."""
    ambient = (thermal.ambient_c, thermal.ambient_c)
    steady = thermal.steady_state_c(current_a)
    unlock_c = unlock_temperature_c(robot, thermal, current_a)
    t90_c = friction_temperature_c(robot, thermal, current_a, 0.9)
    return ThermalTimes(
        time_to_transition_s=thermal.time_to_wire_c(ambient, current_a, thermal.transition_c),
        time_to_unlock_s=thermal.time_to_wire_c(steady, 0.0, unlock_c),
        time_to_settle_s=thermal.time_to_wire_c(
            ambient, current_a, thermal.ambient_c + SETTLE_FRACTION * (steady[0] - thermal.ambient_c)),
        time_to_stiffness_90_s=thermal.time_to_wire_c(ambient, current_a, t90_c),
        unlock_temperature_c=unlock_c, steady_wire_c=steady[0], steady_body_c=steady[1])


def _network(theta, g_eq: float, body_capacity_j_k: float) -> TwoNodeSmaThermal:
    cw, excess = (math.exp(v) for v in theta)
    g_wb = g_eq + excess
    return TwoNodeSmaThermal(wire_capacity_j_k=cw, body_capacity_j_k=body_capacity_j_k, wire_body_w_k=g_wb,
                             body_ambient_w_k=1.0 / (1.0 / g_eq - 1.0 / g_wb))


def fit_yang_sma(robot=None, body_capacity_j_k: float = BODY_CAPACITY_J_K
                 ) -> tuple[TwoNodeSmaThermal, ThermalTimes, dict]:
    """Fit C_w and G_wb to the two §5.5 times for the yang-sma lock chain; (network, its times, report)."""
    import numpy as np
    from scipy.optimize import least_squares

    if robot is None:
        from models.rod_driven.presets import yang_sma
        robot = yang_sma()
    g_eq = steady_conductance_w_k()

    def residuals(theta):
        t = times(robot, _network(theta, g_eq, body_capacity_j_k))
        return [min(50.0, (t.time_to_transition_s - TRANSITION_TARGET_S[0]) / TRANSITION_TARGET_S[1]),
                min(50.0, (t.time_to_unlock_s - UNLOCK_TARGET_S[0]) / UNLOCK_TARGET_S[1])]

    best = None
    for cw in (0.03, 0.08):
        for excess in (0.003, 0.03, 0.3):
            sol = least_squares(residuals, np.log([cw, excess]))
            if best is None or sol.cost < best.cost:
                best = sol
    net = _network(best.x, g_eq, body_capacity_j_k)
    t = times(robot, net)
    report = {"steady_conductance_w_k": g_eq, "wire_m_c_j_k": SmaThermalParams().heat_capacity_j_k,
              "residual_transition_s": t.time_to_transition_s - TRANSITION_TARGET_S[0],
              "residual_unlock_s": t.time_to_unlock_s - UNLOCK_TARGET_S[0],
              "time_constants_s": net.time_constants_s()}
    return net, t, report
