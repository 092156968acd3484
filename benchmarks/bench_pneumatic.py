"""Benchmark: the pneumatic robots' statics as the firmware plant calls them, warm-started vs baselines.

Scenario: pressures ramp in small steps (a regulator following a set-point), tip load constant.
Each step is solved
  warm  : solve(..., guess=previous)   (what the plant does)
  cold  : solve(...) from the default guess
and, for the eREM arm, a third baseline
  scipy : scipy.optimize.minimize(method="BFGS") on the same discrete total potential energy and
          analytic gradient, warm-started from the previous state (same minimum, tip agreement printed).
Prints medians side by side with the ratio.  Run: python benchmarks/bench_pneumatic.py [steps]
"""
from __future__ import annotations

import statistics
import sys
import time

import numpy as np
from scipy.optimize import minimize

sys.path.insert(0, __file__.rsplit("/benchmarks/", 1)[0])

from models.erem import kernel as K  # noqa: E402
from models.erem.arm import EremInputs, _pack  # noqa: E402
from models.erem.arm import solve as solve_erem
from models.erem.presets import sun_erem  # noqa: E402
from models.pam.manipulator import PamInputs  # noqa: E402
from models.pam.manipulator import solve as solve_pam
from models.pam.presets import pam_manipulator  # noqa: E402


def _ms(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, (time.perf_counter() - t0) * 1e3


def bench_erem(steps: int) -> None:
    robot = sun_erem()
    n = robot.n_segments
    R = np.empty((n + 1, 3, 3))
    p = np.empty((n + 1, 3))
    Q = np.empty((n, 3, 3))
    g = np.empty((n, 3))

    def inputs(k):
        return EremInputs((100e3 + 500.0 * k, 50e3 + 200.0 * k, 60e3), tip_force_n=(1.0, 0.0, 0.2))

    prev = solve_erem(robot, inputs(0))
    warm, cold, scp, dtip, ok = [], [], [], [], 0
    for k in range(1, steps + 1):
        inp = inputs(k)
        w, tw = _ms(lambda: solve_erem(robot, inp, guess=prev.state))
        c, tc = _ms(lambda: solve_erem(robot, inp))
        sc, ep = _pack(robot, inp, [0.0, 0.0, 0.0])

        def fun(x):
            return K.energy(x.reshape(n, 3), sc, ep, R, p, Q)

        def jac(x):
            K.gradient(x.reshape(n, 3), sc, ep, R, p, Q, g)
            return g.reshape(-1).copy()

        res, ts = _ms(lambda: minimize(fun, prev.state, jac=jac, method="BFGS", options={"gtol": 1e-10}))
        K.forward(res.x.reshape(n, 3), sc, R, p, Q)  # tip of the BFGS minimum in p[n]
        dtip.append(float(np.linalg.norm(p[n] - w.tip_position)))
        ok += bool(w.converged and c.converged)
        warm.append(tw)
        cold.append(tc)
        scp.append(ts)
        prev = w
    mw, mc, ms = statistics.median(warm), statistics.median(cold), statistics.median(scp)
    print(f"eREM arm (sun-erem, N = {n}), {steps} steps, {ok}/{steps} converged (warm and cold)")
    print(f"  warm  median {mw:8.3f} ms   p90 {np.percentile(warm, 90):8.3f} ms")
    print(f"  cold  median {mc:8.3f} ms   ratio cold/warm  {mc / mw:6.1f}")
    print(
        f"  scipy median {ms:8.3f} ms   ratio scipy/warm {ms / mw:6.1f}   max tip difference {max(dtip) * 1e6:.3f} um"
    )


def bench_pam(steps: int) -> None:
    robot = pam_manipulator()

    def inputs(k):
        return PamInputs((10e3 + 20.0 * k, 60e3 + 50.0 * k, 15e3 + 10.0 * k, 15e3), tip_force_n=(0.0, 0.0, 2.0))

    prev = solve_pam(robot, inputs(0))
    warm, cold, solves_w, solves_c, ok, dtip = [], [], [], [], 0, []
    for k in range(1, steps + 1):
        inp = inputs(k)
        w, tw = _ms(lambda: solve_pam(robot, inp, guess=prev))
        c, tc = _ms(lambda: solve_pam(robot, inp))
        ok += bool(w.converged and c.converged)
        dtip.append(float(np.linalg.norm(w.tip_position - c.tip_position)))
        warm.append(tw)
        cold.append(tc)
        solves_w.append(w.internal["rod_solves"])
        solves_c.append(c.internal["rod_solves"])
        prev = w
    mw, mc = statistics.median(warm), statistics.median(cold)
    print(f"PAM manipulator (pam-manipulator, {robot.n_steps} RK4 steps), {steps} steps, {ok}/{steps} converged")
    print(
        f"  warm  median {mw:8.3f} ms   p90 {np.percentile(warm, 90):8.3f} ms   "
        f"rod solves/step {statistics.median(solves_w):.0f}"
    )
    print(
        f"  cold  median {mc:8.3f} ms   ratio cold/warm {mc / mw:6.1f}   "
        f"rod solves/step {statistics.median(solves_c):.0f}"
        f"   max warm-cold tip difference {max(dtip) * 1e6:.3f} um"
    )


def main(steps: int = 100) -> None:
    solve_erem(sun_erem(), EremInputs((100e3, 50e3, 60e3)))  # JIT warm-up (numba cache)
    solve_pam(pam_manipulator(), PamInputs((10e3, 60e3, 15e3, 15e3)))
    bench_erem(steps)
    bench_pam(steps)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 100)
