"""Thermal models of an SMA coil spring heated by current (paper 000, Eq. 19 made dynamic).

One node (``SmaThermalParams``, the Table 2 default of every SMA driver):

    m c dT/dt = I^2 R - h A (T - T0)

Steady state (paper 000 Eq. 19): T = I^2 R / (h A) + T0 with A = pi d_s * (pi k d_s N_s), the wire's
surface (wire length pi D N_s = pi k d_s N_s).  The paper gives R, h, k, N_s, D_s and T0 (Table 2) but no
thermal mass; the heat capacity and density below are named assumptions.  Everything SI (K for
temperature differences; temperatures in degC as in the paper).

Two nodes (``TwoNodeSmaThermal``, the ``yang-sma`` preset ``YANG_SMA_THERMAL`` shared by the simulator's
drivers and the rod-driven lock chain): a wire node heated by I^2 R, coupled to a body node (the spring's
surroundings: thread, lever, clamp holder) that loses heat to the room,

    C_w dT_w/dt = I^2 R - G_wb (T_w - T_b)
    C_b dT_b/dt = G_wb (T_w - T_b) - G_ba (T_b - T0)

Its steady wire temperature is Eq. 19 with the series conductance G = (1/G_wb + 1/G_ba)^-1 in place of
h A, so every steady-state function below (``steady_temperature_c``, ``current_for_temperature_a``) takes
either model.  One node cannot give both of paper 000's times (§5.5: 1-2 s to the transition temperature
at 2 A, 22-29 s to cool and unload); two can (fast wire, slow body).  The fit is
``models.sma_thermal_fit`` (report: docs/validation/sma-thermal.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class SmaThermalParams:
    """SMA spring thermal parameters.  Defaults: paper 000 Table 2 unless marked assumed."""

    resistance_ohm: float = 1.0            # R_s, Table 2
    h_w_m2k: float = 6.3                   # h_s, Table 2 (natural convection)
    wire_diameter_m: float = 0.5e-3        # d_s = D_s / k = 4.5 mm / 9 (Table 2; notes §2.5 resolve the ambiguity)
    spring_index: float = 9.0              # k, Table 2
    turns: float = 30.0                    # N_s, Table 2
    ambient_c: float = 20.0                # T0, Table 2
    density_kg_m3: float = 6450.0          # assumed: handbook NiTi density (Table 2's 6.5 g/cm^3 agrees)
    specific_heat_j_kgk: float = 837.0     # assumed: handbook NiTi (austenite) specific heat; paper gives none

    @property
    def wire_length_m(self) -> float:
        return math.pi * self.spring_index * self.wire_diameter_m * self.turns

    @property
    def surface_m2(self) -> float:
        return math.pi * self.wire_diameter_m * self.wire_length_m

    @property
    def heat_capacity_j_k(self) -> float:
        """m c, J/K."""
        volume = math.pi / 4.0 * self.wire_diameter_m ** 2 * self.wire_length_m
        return self.density_kg_m3 * volume * self.specific_heat_j_kgk

    @property
    def conductance_w_k(self) -> float:
        """h A, W/K."""
        return self.h_w_m2k * self.surface_m2

    @property
    def time_constant_s(self) -> float:
        """m c / (h A), s."""
        return self.heat_capacity_j_k / self.conductance_w_k


def steady_temperature_c(p: SmaThermalParams, current_a: float) -> float:
    """Paper 000 Eq. (19): steady wire temperature at a constant current, degC."""
    return current_a ** 2 * p.resistance_ohm / p.conductance_w_k + p.ambient_c


def current_for_temperature_a(p: SmaThermalParams, temperature_c: float) -> float:
    """Constant current whose steady temperature is ``temperature_c`` (inverse of Eq. 19), A."""
    rise = max(0.0, temperature_c - p.ambient_c)
    return math.sqrt(rise * p.conductance_w_k / p.resistance_ohm)


def step_temperature_c(p: SmaThermalParams, temperature_c: float, current_a: float, dt_s: float) -> float:
    """Exact update over ``dt_s`` with the current held constant (zero-order hold), degC."""
    target = steady_temperature_c(p, current_a)
    return target + (temperature_c - target) * math.exp(-dt_s / p.time_constant_s)


def time_to_reach_s(p: SmaThermalParams, temperature_c: float, target_c: float, current_a: float) -> float:
    """Time for the first-order response at constant current to go from ``temperature_c`` to ``target_c``, s.

    ``math.inf`` when the current's steady temperature never reaches the target.
    """
    steady = steady_temperature_c(p, current_a)
    if temperature_c == target_c:
        return 0.0
    num, den = steady - temperature_c, steady - target_c
    if den == 0 or num / den <= 0 or (num / den) < 1.0:
        return math.inf
    return p.time_constant_s * math.log(num / den)


@dataclass(frozen=True)
class TwoNodeSmaThermal:
    """Wire + body thermal network (module docstring).  Capacities J/K, conductances W/K, degC."""

    wire_capacity_j_k: float
    body_capacity_j_k: float
    wire_body_w_k: float
    body_ambient_w_k: float
    resistance_ohm: float = 1.0            # R_s, Table 2
    ambient_c: float = 20.0                # T0, Table 2
    transition_c: float = 80.0             # Table 2 / §3.2: G_T constant (austenite) above 80 degC
    unload_fraction: float = 0.1           # assumed: "unloaded" = lock tension down to 10 % of the hot value

    def __post_init__(self) -> None:
        for name in ("wire_capacity_j_k", "body_capacity_j_k", "wire_body_w_k", "body_ambient_w_k",
                     "resistance_ohm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"TwoNodeSmaThermal: {name} must be > 0, got {getattr(self, name)}")

    @property
    def conductance_w_k(self) -> float:
        """Steady wire-to-room conductance (series G_wb, G_ba), W/K: the h A of Eq. 19."""
        return 1.0 / (1.0 / self.wire_body_w_k + 1.0 / self.body_ambient_w_k)

    def _system(self) -> tuple[tuple[float, float, float, float], float]:
        """State matrix (a, b, c, d) of d/dt [x_w, x_b] (rises above ambient) and the input gain 1/C_w."""
        cw, cb, gw, gb = self.wire_capacity_j_k, self.body_capacity_j_k, self.wire_body_w_k, self.body_ambient_w_k
        return (-gw / cw, gw / cw, gw / cb, -(gw + gb) / cb), 1.0 / cw

    def time_constants_s(self) -> tuple[float, float]:
        """(fast, slow) time constants of the network, s."""
        lam = _eigenvalues(*self._system()[0])
        return -1.0 / lam[0], -1.0 / lam[1]

    def steady_state_c(self, current_a: float) -> tuple[float, float]:
        """Steady (wire, body) temperatures at a constant current, degC."""
        power = current_a ** 2 * self.resistance_ohm
        body = self.ambient_c + power / self.body_ambient_w_k
        return body + power / self.wire_body_w_k, body

    def response_c(self, start_c: tuple[float, float], current_a: float, t_s: float) -> tuple[float, float]:
        """Exact (wire, body) temperatures ``t_s`` after ``start_c`` with the current held constant, degC."""
        ss = self.steady_state_c(current_a)
        return self.relax_c(start_c, ss, self.transition(t_s))

    def transition(self, t_s: float) -> tuple[float, float, float, float]:
        """The network's state transition over ``t_s``, exp(M t_s), row-major 2 x 2."""
        return _expm2(self._system()[0], t_s)

    @staticmethod
    def relax_c(start_c: tuple[float, float], steady_c: tuple[float, float],
                transition: tuple[float, float, float, float]) -> tuple[float, float]:
        """(wire, body) temperatures, degC, of ``start_c`` relaxed toward ``steady_c`` by ``transition``."""
        ss, e = steady_c, transition
        x0 = (start_c[0] - ss[0], start_c[1] - ss[1])
        return (ss[0] + e[0] * x0[0] + e[1] * x0[1], ss[1] + e[2] * x0[0] + e[3] * x0[1])

    def step_c(self, state_c: tuple[float, float], current_a: float, dt_s: float) -> tuple[float, float]:
        """Zero-order-hold update over ``dt_s`` (exact for a constant current), degC."""
        return self.response_c(state_c, current_a, dt_s)

    def time_to_wire_c(self, start_c: tuple[float, float], current_a: float, target_c: float,
                       horizon_s: float = 600.0) -> float:
        """First time the wire crosses ``target_c`` from ``start_c`` at a constant current, s (inf if not
        within ``horizon_s``).  Scans the exact response on a grid fine against the fast time constant,
        then bisects the crossing."""
        fast = self.time_constants_s()[0]
        step = min(fast / 4.0, horizon_s / 200.0)
        sign = 1.0 if target_c >= start_c[0] else -1.0

        def beyond(t: float) -> bool:
            return sign * (self.response_c(start_c, current_a, t)[0] - target_c) >= 0.0

        if beyond(0.0):
            return 0.0
        t_lo, t = 0.0, step
        while t <= horizon_s:
            if beyond(t):
                t_hi = t
                for _ in range(60):
                    mid = 0.5 * (t_lo + t_hi)
                    t_lo, t_hi = (t_lo, mid) if beyond(mid) else (mid, t_hi)
                return t_hi
            t_lo, t = t, t * 1.05 + step
        return math.inf

    def one_node_equivalent(self) -> SmaThermalParams:
        """The one-node model a host schedules and estimates with (``host.control.sma_schedule``): the same
        steady conductance (Eq. 19 exact) and the network's fast time constant (the wire's own response;
        the slow body tail is what it misses), on the Table 2 wire geometry (h and c set to match)."""
        base = SmaThermalParams(resistance_ohm=self.resistance_ohm, ambient_c=self.ambient_c)
        h = self.conductance_w_k / base.surface_m2
        capacity = self.time_constants_s()[0] * self.conductance_w_k
        c = capacity / base.heat_capacity_j_k * base.specific_heat_j_kgk
        return SmaThermalParams(resistance_ohm=self.resistance_ohm, h_w_m2k=h, ambient_c=self.ambient_c,
                                specific_heat_j_kgk=c)

    def trace_c(self, start_c: tuple[float, float], current_a: float, duration_s: float,
                dt_s: float) -> list[tuple[float, float, float]]:
        """(t, wire, body) every ``dt_s`` over ``duration_s`` at a constant current."""
        n = max(1, round(duration_s / dt_s))
        return [(k * dt_s, *self.response_c(start_c, current_a, k * dt_s)) for k in range(n + 1)]


def _eigenvalues(a: float, b: float, c: float, d: float) -> tuple[float, float]:
    """Eigenvalues of [[a, b], [c, d]] (real: the network is a symmetrisable RC ladder), fast first."""
    half_tr, det = 0.5 * (a + d), a * d - b * c
    disc = math.sqrt(max(0.0, half_tr * half_tr - det))
    return half_tr - disc, half_tr + disc


def _expm2(m: tuple[float, float, float, float], t: float) -> tuple[float, float, float, float]:
    """exp(M t) of a 2x2 matrix with distinct real eigenvalues (Sylvester's formula), row-major."""
    a, b, c, d = m
    l1, l2 = _eigenvalues(a, b, c, d)
    e1, e2 = math.exp(l1 * t), math.exp(l2 * t)
    k1, k2 = e1 / (l1 - l2), e2 / (l1 - l2)
    return (k1 * (a - l2) - k2 * (a - l1), (k1 - k2) * b, (k1 - k2) * c, k1 * (d - l2) - k2 * (d - l1))


# The yang-sma preset: fitted by models.sma_thermal_fit.fit_yang_sma() (docs/validation/sma-thermal.md)
# to paper 000 §5.5's times, with the steady conductance held at the lock chain's calibrated h A
# (68.2214 W/m^2K over the Table 2 wire surface), so the calibrated statics are unchanged.
YANG_SMA_STEADY_H_W_M2K = 68.2214
YANG_SMA_THERMAL = TwoNodeSmaThermal(
    wire_capacity_j_k=0.0474508,     # fitted (the wire's own m c is 0.45 J/K: see models.sma_thermal_fit)
    body_capacity_j_k=4.0,           # assumed: ~10 g of metal parts heated by the wire (thread anchor, lever)
    wire_body_w_k=0.0554078,         # fitted
    body_ambient_w_k=0.252864,       # from the steady constraint: series conductance = h A of the lock chain
)
PRESETS = {"yang-sma": YANG_SMA_THERMAL}
"""Thermal presets by name (``thermal_preset = "yang-sma"`` in a bench's SMA ``[devices.model]``): the very
objects the rod-driven presets carry, so simulator and lock chain share one parameter set."""
