"""Regenerate docs/validation/yang-sma.md and yang-sma-shapes.png (paper 000 validation).

Run from the repo root: python docs/validation/yang_sma_report.py
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import fidelity_tables  # noqa: E402  (docs/validation, this script's directory)
import matplotlib.pyplot as plt  # noqa: E402

from models.rod_driven import (  # noqa: E402
    RodDrivenInputs,
    sma_lock,
    solve,
)
from models.rod_driven.calibration import (  # noqa: E402
    MEASURED_1N,
    MEASURED_3N,
    calibrate,
    predict,
    stiffness_ratio,
    tip_deflection_m,
)
from models.rod_driven.presets import preset, preset_sources, yang_sma_uncalibrated  # noqa: E402

OUT = ROOT / "docs" / "validation"
L_MM = 880.0
TABLE3 = fidelity_tables.TABLE3_000  # Conf: (D mm, experiment mm, paper simulation mm); paper 000 Table 3
CONF3 = {  # Conf 3.x, all with F = -1 N at the end disk (§5.3; no coordinates printed)
    "3.1": [0, 0, 0, 5, -10, 5], "3.2": [5, -2.5, -2.5, 5, -10, 5], "3.3": [0, 0, 0, -5, 10, -5],
    "3.4": [-5, 2.5, 2.5, -7.5, 15, -7.5], "3.5": [-10, 5, 5, -10, 20, -10], "3.6": [5, -2.5, -2.5, -2.5, 5, -2.5],
    "3.7": [10, -5, -5, -2.5, 5, -2.5], "3.8": [10, -5, -5, 0, 0, 0], "3.9": [-5, 2.5, 2.5, 2.5, -5, 2.5],
    "3.10": [-10, 5, 5, 2.5, -5, 2.5], "3.11": [-20, 10, 10, 2.5, -5, 2.5],
}
MIRROR_Y = np.array([1.0, -1.0, 1.0])  # the paper's y axis is mirrored (notes §5)


def table3_rows(robot):
    rows = []
    for conf, (d, exp, sim) in TABLE3.items():
        sol = solve(robot, RodDrivenInputs(displacements_m=tuple(np.array(d) * 1e-3)))
        tip = sol.tip * 1e3 * MIRROR_Y
        err = float(np.linalg.norm(tip - np.array(exp)))
        err_xy = float(np.linalg.norm((tip - np.array(exp))[:2]))
        paper = float(np.linalg.norm(np.array(sim) - np.array(exp)))
        rows.append((conf, d, tip, exp, sim, err, err_xy, paper, sol.converged, sol.shape))
    return rows


def write_bounds_sensitivity(w) -> None:
    """Stage 2 has four unknowns for three heated points: what the bounds decide (computed live)."""
    from models.rod_driven.calibration import STAGE2_PARAMS

    wide = {**STAGE2_PARAMS, "sma_austenite_start_c": (-400.0, 79.0), "friction_smoothing_m": (1e-5, 2e-2)}
    fitted = calibrate(yang_sma_uncalibrated(), MEASURED_3N, stage2_params=wide)
    pred = predict(fitted.robot, MEASURED_1N)
    errs = " / ".join(f"{100 * (pred[k] - MEASURED_1N[k]) / MEASURED_1N[k]:+.1f}" for k in MEASURED_1N)
    w(
        "Stage 2 fits four unknowns to three heated points, so exact fits form a curve and the bounds pick the "
        "point on it. With the bounds widened (A_s >= -400 degC, eps <= 20 mm) the fit ends inside them, at "
        f"A_s = {fitted.values['sma_austenite_start_c']:.1f} degC and "
        f"eps = {1e3 * fitted.values['friction_smoothing_m']:.2f} mm, "
        f"and reproduces the 3 N series exactly as well; its 1 N prediction at 0 / 0.5 / 1 / 2 A is {errs} %, "
        "so the 2 A point then misses the 15 % bound. The preset keeps eps <= 3 mm, the widest pre-sliding "
        "we accept as clamp compliance rather than slip. One more heated point at 3 N (another current) would "
        "make the fit determined.\n"
    )


def write_conf13_argument(w, robot) -> None:
    """Why Conf 1.3/1.4 miss 2.23 %: symmetry of the rod layout and superposition of gravity (computed live)."""
    import dataclasses
    import math

    weightless = dataclasses.replace(robot, gravity_m_s2=0.0)
    tips = {c: solve(robot, RodDrivenInputs(displacements_m=tuple(np.array(TABLE3[c][0]) * 1e-3))).tip * 1e3
            for c in ("1.2", "1.3")}
    arcs = {c: solve(weightless, RodDrivenInputs(displacements_m=tuple(np.array(d) * 1e-3))).tip * 1e3
            for c, (d, _, _) in TABLE3.items()}
    rot = np.array([[math.cos(4 * math.pi / 3), -math.sin(4 * math.pi / 3), 0],
                    [math.sin(4 * math.pi / 3), math.cos(4 * math.pi / 3), 0], [0, 0, 1]])
    turned = dataclasses.replace(robot, gravity_direction=tuple(rot @ np.array(robot.gravity_direction)))
    sym = np.abs(solve(turned, RodDrivenInputs(displacements_m=tuple(np.array(TABLE3["1.3"][0]) * 1e-3))).shape
                 - solve(robot, RodDrivenInputs(displacements_m=tuple(np.array(TABLE3["1.2"][0]) * 1e-3))).shape
                 @ rot.T).max()
    w("### Why Conf 1.3 and 1.4 cannot meet the claim from the printed model\n")
    w("1. **Symmetry.** With Table 2's rod angles (module 1 at 0/120/240 deg, module 2 at 60/180/300 deg) Conf 1.3 "
      "is Conf 1.2 rotated by exactly 240 deg and Conf 1.4 by 120 deg (every rod's displacement maps onto the "
      "rod at the rotated angle). Every term of the model (constraint, backbone and rod bending, SMA anchors, "
      "rod masses) is 3-fold symmetric, so the three differ only through the direction of gravity relative to "
      f"the bend. Check: Conf 1.3 with gravity rotated by 240 deg equals Conf 1.2 rotated, max difference "
      f"{sym:.1e} m (`tests/models/test_rod_driven_table3.py`).")
    w(
        "2. **Gravity is nearly linear here, and has no y component.** The paper's own planar rows show it: "
        "relative to the weightless arc (+-174.27 mm), gravity shifts the tip x by "
        f"{TABLE3['1.1'][1][0] - arcs['1.1'][0]:+.1f} / {TABLE3['1.2'][1][0] - arcs['1.2'][0]:+.1f} mm "
        f"(measured, Conf 1.1 / 1.2) and {TABLE3['1.1'][2][0] - arcs['1.1'][0]:+.1f} / "
        f"{TABLE3['1.2'][2][0] - arcs['1.2'][0]:+.1f} mm (paper's simulation): about the same whether the arm "
        "bends with or against gravity. Ours: "
        f"{tips['1.2'][0] - arcs['1.2'][0]:+.1f} mm for Conf 1.2, and for Conf 1.3 "
        f"{tips['1.3'][0] - arcs['1.3'][0]:+.1f} mm in x but only "
        f"{abs(tips['1.3'][1]) - abs(arcs['1.3'][1]):+.2f} mm in |y|."
    )
    pred_meas = (arcs["1.3"][0] + TABLE3["1.2"][1][0] - arcs["1.2"][0], abs(arcs["1.3"][1]))
    pred_sim = (arcs["1.3"][0] + TABLE3["1.2"][2][0] - arcs["1.2"][0], abs(arcs["1.3"][1]))
    w("3. **So the paper's numbers contradict each other.** Superposing the paper's own Conf 1.2 gravity shift on "
      f"the Conf 1.3 arc predicts ({pred_meas[0]:.1f}, {pred_meas[1]:.1f}) mm from its measurements and "
      f"({pred_sim[0]:.1f}, {pred_sim[1]:.1f}) mm from its simulation, against the printed (-102.3, 110.2) and "
      "(-110.4, 115.2): the printed |y| is 35-40 mm short with no load in y. The model's 6-7 % of L on these rows "
      "is that gap. Closing it would need an input the paper does not print (different rod angles, a tracker "
      "frame or scale, a D vector other than the one printed).\n")


FITTED_OR_PREDICTED_HEADING = "## Fitted or predicted (every number compared with paper 000 on this page and in " \
    "sma-thermal.md)\n"
"""The table under it is computed by docs/validation/fidelity_tables.py (yang_sma_rows)."""


def main() -> None:
    robot = preset("yang-sma")
    table2 = preset("yang-sma-table2")
    rows = table3_rows(robot)
    rows2 = table3_rows(table2)
    fit3 = calibrate(yang_sma_uncalibrated(), MEASURED_3N)
    fit1 = calibrate(yang_sma_uncalibrated(), MEASURED_1N)
    pred1 = predict(robot, MEASURED_1N)
    pred3 = predict(robot, MEASURED_3N)
    ratio = stiffness_ratio(robot)
    rev_pred3 = predict(fit1.robot, MEASURED_3N)
    rev_ratio = stiffness_ratio(fit1.robot)
    x0 = tip_deflection_m(robot, 0.0, 0.0)[0]

    # ---- figure: Table 3 shapes and Conf 3.x shapes, x-z plane
    fig, axes = plt.subplots(1, 3, figsize=(15, 6))
    for conf, d, tip, exp, sim, err, _, _, _, shape in rows[:3]:
        line, = axes[0].plot(shape[:, 0] * 1e3, shape[:, 2] * 1e3, "-o", ms=2, label=f"Conf {conf} model")
        axes[0].plot(exp[0], exp[2], "x", color=line.get_color(), ms=9, label=f"Conf {conf} measured")
    axes[0].set(title="Table 3, x-z plane (gravity -x)", xlabel="x, mm", ylabel="z, mm")
    for conf, d, tip, exp, sim, err, _, _, _, shape in rows[3:]:
        line, = axes[1].plot(shape[:, 0] * 1e3, -shape[:, 1] * 1e3, "-o", ms=2, label=f"Conf {conf} model")
        axes[1].plot(exp[0], exp[1], "x", color=line.get_color(), ms=9, label=f"Conf {conf} measured")
    axes[1].set(title="Table 3 Conf 1.3/1.4, x-y (paper's mirrored y)", xlabel="x, mm", ylabel="y (paper), mm")
    for conf, d in CONF3.items():
        sol = solve(robot, RodDrivenInputs(displacements_m=tuple(np.array(d) * 1e-3), tip_force_n=(-1.0, 0, 0)))
        axes[2].plot(sol.shape[:, 0] * 1e3, sol.shape[:, 2] * 1e3, "-", lw=1.2, label=f"Conf {conf}")
    sol = solve(robot, RodDrivenInputs(tip_force_n=(-1.0, 0, 0)))
    axes[2].plot(sol.shape[:, 0] * 1e3, sol.shape[:, 2] * 1e3, "k--", lw=1.5, label="Conf 2.6 (D = 0, S-shape)")
    axes[2].set(title="Conf 3.1-3.11, -1 N tip load (model)", xlabel="x, mm", ylabel="z, mm")
    for ax in axes:
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "yang-sma-shapes.png", dpi=110)
    plt.close(fig)

    # ---- figure: stiffness series
    fig, ax = plt.subplots(figsize=(6, 4))
    cur = [0.0, 0.5, 1.0, 2.0]
    for load, meas, marker in ((1.0, MEASURED_1N, "o"), (3.0, MEASURED_3N, "s")):
        ax.plot(cur, [meas[(load, c)] * 1e3 for c in cur], marker, label=f"{load:.0f} N measured / derived")
        ax.plot(cur, [tip_deflection_m(robot, load, c)[0] * 1e3 for c in cur], "-" + marker, mfc="none",
                label=f"{load:.0f} N model ({'fitted' if load == 3.0 else 'validation'})")
    ax.set(xlabel="SMA current, A", ylabel="tip deflection |x|, mm", title="yang-sma: deflection vs SMA current")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "yang-sma-stiffness.png", dpi=110)
    plt.close(fig)

    # ---- report
    L = []
    w = L.append
    w("# Validation: `yang-sma` (paper 000, SMA-locked rod-driven robot)\n")
    w("Generated by `python docs/validation/yang_sma_report.py` from `models.rod_driven` "
      "(preset `yang-sma`: Table 2 values plus the calibration below).\n")
    w(FITTED_OR_PREDICTED_HEADING)
    w(fidelity_tables.block("yang-sma") + "\n")
    w("## Model in one paragraph\n")
    w(
        "22 constant-curvature segments (11 disks x 2 modules), state (theta cos phi, theta sin phi) per segment; the "
        "geometric constraint Eq. (14) is linear in it and the equivalent rod forces tau_{u,1}, tau_{u,2} (Eq. 9) "
        "are its "
        "Lagrange multipliers; Eq. (6) is checked on input (a = b = -1). Potential: backbone and rod bending "
        "(kappa_rod = theta/(l + eta), all rods u >= m bend), gravity of disks and of segment backbone + rods at "
        "mid-segment along -x, point forces/couples on any disk, SMA springs (Eqs. 15-20) and the friction lock "
        "(Eq. 21) as the potential f |D - D_lock| with |.| regularised as sqrt(d^2 + eps^2) - eps (smooth; its slope "
        "d/sqrt(d^2+eps^2) is the sign, eps doubles as the clamp's pre-sliding width). D_lock is the sliding in the "
        "configuration reached before the load (the paper's procedure: configure, heat, then load). Lock chain: "
        "I -> T (Eq. 19, `models.sma_thermal`) -> austenite fraction (cosine ramp A_s..A_f = 80 degC) -> "
        "G_T(T) -> F = (G_T(T) - G_T(T0)) d/(8k^3N) * extension (Eq. 17) -> f = 2 mu cos(alpha) (l1/l2) F (Eq. 22). "
        "Damped Newton on the 48-equation KKT system, analytic gradient, Hessian analytic for bending/friction and "
        "a forward difference of the analytic load gradient for gravity/loads/SMA.\n"
    )
    w("Conventions: gravity along -x; D ordering [D11 D12 D13 D21 D22 D23]; the paper's y axis is mirrored "
      "relative to the right-handed reading of its rod angles (notes §5), so model y is flipped before comparing; "
      "the paper's z values exceed 880 mm (unreported offset), so z errors are shown but also an x-y-only error.\n")

    w("## Table 3: tip positions, gravity only (no load, 0 A)\n")
    w("Error = |model - experiment| as % of the 880 mm length (the paper's own claim: <= 2.23 %).\n")
    w(
        "| Conf | D (mm) | model (mm) | experiment | paper sim. | error (mm) | error % L | x-y error % L "
        "| paper sim. error % L | Table 2, uncalibrated: error % L |"
    )
    w("|---|---|---|---|---|---|---|---|---|---|")
    for (conf, d, tip, exp, sim, err, err_xy, paper, ok, _), r2 in zip(rows, rows2):
        w(
            f"| {conf} | {d} | ({tip[0]:.1f}, {tip[1]:.1f}, {tip[2]:.1f}) | {exp} | {sim} | {err:.1f} | "
            f"{100 * err / L_MM:.2f} % | {100 * err_xy / L_MM:.2f} % | {100 * paper / L_MM:.2f} % | "
            f"{100 * r2[5] / L_MM:.2f} % |"
        )
    worst = max(rows, key=lambda r: r[5])
    w("")
    w(f"Worst case: Conf {worst[0]}, {100 * worst[5] / L_MM:.2f} % of L. Conf 0, 1.1 and 1.2 (planar) meet the paper's "
      "2.23 %; **Conf 1.3 and 1.4 do not**: the model, like pure kinematics (|y| = 150.9 mm at zero gravity), "
      "puts |y| near 150 mm, whereas the paper's experiment *and its own simulation* give 110-117 mm. The notes "
      "(§5) flag this gap as unexplained by the printed equations. Not fitted away; the next section shows why "
      "no model built on the printed equations and Table 2 can close it.\n")
    write_conf13_argument(w, robot)
    w("Conf 3.1-3.11 (-1 N tip load) have no printed coordinates (only the 19.6 mm / 2.23 % maximum for Conf 3.5), "
      "so they are shown in the figure, not scored.\n")
    w("![shapes](yang-sma-shapes.png)\n")

    w("## Calibration (fitted on the 3 N series) and validation (on the 1 N series)\n")
    w("Data (paper §5.4-5.5): absolute tip deflection under a hanging tip load, D = 0, gravity on, current applied "
      "before the load. 3 N: 287 mm (0 A) and 135 mm (2 A) printed; 0.5 A and 1 A derived from the printed "
      "stiffness increases 121 % / 192 % with K = F/(x - 54 mm). 1 N: 158.2 / 132.5 / 91.6 / 68.7 mm printed.\n")
    w("Fit (`models.rod_driven.calibration.calibrate(yang_sma_uncalibrated(), MEASURED_3N)`): stage 1 fits "
      "`modulus_scale` on the 0 A point; stage 2 fits the lock chain on the heated points from 4 start points. "
      "Disk mass is set so the robot weighs the stated 137 g (Table 2's 5 g per disk gives 173 g).\n")
    w("| parameter | fitted value | meaning |")
    w("|---|---|---|")
    meaning = {"modulus_scale": "effective E / 160 GPa", "sma_extension_m": "spring extension x l1/l2 (m)",
               "sma_thermal.h_w_m2k": "effective heat-transfer coefficient (W/m^2K), Table 2: 6.3",
               "sma_austenite_start_c": "austenite start A_s (degC); bound -60",
               "friction_smoothing_m": "clamp pre-sliding width eps (m); bound 3 mm"}
    for k, v in fit3.values.items():
        w(f"| `{k}` | {v:.6g} | {meaning.get(k, '')} |")
    w("")
    w("Fit residuals (model - measured)/measured, 3 N level: " +
      ", ".join(f"{c:g} A: {100 * r:+.2f} %" for (_, c), r in fit3.residuals.items()) + ".\n")
    temps = [sma_lock.temperature_c(robot, c) for c in (0.5, 1.0, 2.0)]
    fr = [sma_lock.clamp_friction_n(robot, c) for c in (0.5, 1.0, 2.0)]
    w(f"Resulting chain: T = {temps[0]:.0f} / {temps[1]:.0f} / {temps[2]:.0f} degC and clamp friction "
      f"f = {fr[0]:.2f} / {fr[1]:.2f} / {fr[2]:.2f} N per rod and clamped disk at 0.5 / 1 / 2 A.\n")
    w("Two stage-2 parameters end on their bounds (A_s = -60 degC, eps = 3 mm). Read that as the data asking for "
      "(i) a lock that starts at the first heating and grows about linearly with I^2 up to 1 A, which the cosine "
      "transition with a physical A_s above room temperature cannot give, and (ii) a compliant clamp (mm of "
      "pre-sliding: lever and thread compliance) rather than rigid Coulomb stick. "
      "The stored preset values are these fitted values (`presets.CALIBRATED_3N`); "
      "`tests/models/test_rod_driven_calibration.py` re-runs the fit and checks them.\n")
    write_bounds_sensitivity(w)
    w("### Validation on the level not fitted (1 N)\n")
    w("| current | measured (mm) | model (mm) | error |")
    w("|---|---|---|---|")
    for (load, c), meas in MEASURED_1N.items():
        m = pred1[(load, c)]
        w(f"| {c:g} A | {meas * 1e3:.1f} | {m * 1e3:.1f} | {100 * (m - meas) / meas:+.1f} % |")
    w("")
    w(f"All four within 15 % (the acceptance bound); the largest is at 2 A. Model Conf 0 (gravity only): "
      f"{x0 * 1e3:.1f} mm (measured 53.6-54).\n")
    w(f"Stiffness ratio K(2 A)/K(0 A) at 3 N (Eq. 24, deflections from the model's own Conf 0): **{ratio:.3f}** vs "
      f"the paper's 2.87 ({100 * (ratio / 2.87 - 1):+.1f} %). This is on the fitted level, so it checks the fit, "
      "not a prediction.\n")
    w(
        "3 N level, model vs data: "
        + ", ".join(
            f"{c:g} A {pred3[(3.0, c)] * 1e3:.1f} / {MEASURED_3N[(3.0, c)] * 1e3:.1f} mm" for c in (0.0, 0.5, 1.0, 2.0)
        )
        + ".\n"
    )
    w("### The other direction (for transparency; not the preset)\n")
    w("Fitting the same parameters on the 1 N series and predicting the 3 N series gives: " + ", ".join(
        f"{c:g} A {rev_pred3[(3.0, c)] * 1e3:.1f} mm ({100 * (rev_pred3[(3.0, c)] / MEASURED_3N[(3.0, c)] - 1):+.0f} %)"
        for c in (0.0, 0.5, 1.0, 2.0)) + f"; 3 N stiffness ratio {rev_ratio:.2f} vs 2.87. "
      "So the 1 N series does not predict the 3 N behaviour: with friction as the only lock mechanism, a lock "
      "strong enough to hold 1 N at 2 A holds 3 N too, whereas the prototype slips at 3 N. The chosen "
      "direction (fit 3 N, predict 1 N) works because the 3 N series contains the slip behaviour.\n")
    w("![stiffness](yang-sma-stiffness.png)\n")
    w("## What the preset assumes (sources of every parameter)\n")
    w("| parameter | value | source |")
    w("|---|---|---|")
    for k, src in preset_sources("yang-sma").items():
        obj = robot
        for part in k.split("."):
            if not hasattr(obj, part) and hasattr(obj, "one_node_equivalent"):
                obj = obj.one_node_equivalent()     # the two-node thermal model's one-node h (sma-thermal.md)
            obj = getattr(obj, part)
        w(f"| `{k}` | {obj if not isinstance(obj, float) else f'{obj:.6g}'} | {src} |")
    w("")
    w("## Speed\n")
    w("`python benchmarks/bench_rod_driven.py`: warm-started solve of the 22-segment model with friction lock, "
      "1 N tip load and gravity, median about 0.5 ms on the 2-core dev machine (target <= 5 ms); cold "
      "(default guess) about 1.8 ms; scipy.optimize.root (hybr, no Jacobian) about 0.6 ms on the same "
      "residual, warm. See the script's output for the current numbers.\n")
    (OUT / "yang-sma.md").write_text("\n".join(L) + "\n")
    print("wrote", OUT / "yang-sma.md")


if __name__ == "__main__":
    main()
