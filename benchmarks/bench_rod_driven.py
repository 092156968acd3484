"""Benchmark: paper-000 statics (2 modules, 22 segments), warm-started vs baselines.

Scenario (the firmware plant's use): the rods move in 0.05 mm steps along a ramp, tip load 1 N, SMA
current 1 A, gravity on, lock reference given (as the plant caches it).  Each step is solved
  warm   : solve(..., guess=previous.state)          (our Newton-KKT, analytic gradient)
  cold   : solve(...) from the default guess
  scipy  : scipy.optimize.root(method="hybr") on the same KKT residual, no Jacobian supplied, warm guess
Prints the medians side by side and the ratios.  Run: python benchmarks/bench_rod_driven.py [steps]
"""
from __future__ import annotations

import statistics
import sys
import time

import numpy as np
from scipy.optimize import root

sys.path.insert(0, __file__.rsplit("/benchmarks/", 1)[0])

from models.rod_driven import RodDrivenInputs, solve, unloaded_lock_reference  # noqa: E402
from models.rod_driven.presets import preset  # noqa: E402
from models.rod_driven.solver import _evaluate, _problem, check_displacements, lock_levels  # noqa: E402


def _inputs(robot, k: int, ref) -> RodDrivenInputs:
    d = 0.05e-3 * k
    return RodDrivenInputs(displacements_m=(d, -d / 2, -d / 2, -d, d / 2, d / 2), tip_force_n=(-1.0, 0, 0),
                           sma_current_a=1.0, gravity=True, lock_reference=ref)


def main(steps: int = 200) -> None:
    robot = preset("yang-sma")
    ref = unloaded_lock_reference(robot, RodDrivenInputs())
    solve(robot, _inputs(robot, 0, ref))  # JIT warm-up (numba cache)
    warm_ms, cold_ms, scipy_ms, iters, scipy_ok, diffs = [], [], [], [], 0, []
    prev = solve(robot, _inputs(robot, 0, ref))
    for k in range(1, steps + 1):
        inp = _inputs(robot, k, ref)
        t0 = time.perf_counter()
        warm = solve(robot, inp, guess=prev.state)
        warm_ms.append((time.perf_counter() - t0) * 1e3)
        iters.append(warm.iterations)
        assert warm.converged, warm.message
        t0 = time.perf_counter()
        cold = solve(robot, inp)
        cold_ms.append((time.perf_counter() - t0) * 1e3)
        diffs.append(float(np.abs(cold.shape - warm.shape).max()))
        if k % 10 == 0:  # scipy is slow: every 10th step
            D6 = check_displacements(robot, inp.displacements_m)
            f, t = lock_levels(robot, inp)
            pb = _problem(robot, inp, f, t, np.ascontiguousarray(D6[:, :2].reshape(-1)), np.asarray(ref))
            t0 = time.perf_counter()
            out = root(lambda z: _evaluate(pb, z, False)[0].copy(), prev.state, method="hybr", tol=1e-12)
            scipy_ms.append((time.perf_counter() - t0) * 1e3)
            r = _evaluate(pb, out.x, False)[0]
            scipy_ok += int(np.max(np.abs(r)) <= robot.tolerance)
        prev = warm
    med = statistics.median
    print(f"rod-driven statics, {robot.segments} segments, {steps} ramp steps (0.05 mm), 1 N tip, 1 A, gravity on")
    print(f"{'method':<44}{'median ms':>10}{'p90 ms':>10}")
    rows = [("warm Newton-KKT (analytic gradient)", warm_ms), ("cold Newton-KKT (default guess)", cold_ms),
            ("scipy.optimize.root hybr, no Jacobian, warm", scipy_ms)]
    for name, v in rows:
        print(f"{name:<44}{med(v):>10.3f}{np.percentile(v, 90):>10.3f}")
    print(f"ratio cold / warm : {med(cold_ms) / med(warm_ms):.1f}x")
    print(f"ratio scipy / warm: {med(scipy_ms) / med(warm_ms):.1f}x  (scipy met the 1e-9 tolerance in "
          f"{scipy_ok}/{len(scipy_ms)} solves)")
    print(f"warm iterations: median {med(iters)}, max {max(iters)}; max |cold - warm| shape difference "
          f"{max(diffs):.2e} m")
    print(f"target: warm median <= 5 ms -> {'met' if med(warm_ms) <= 5.0 else 'NOT met'}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
