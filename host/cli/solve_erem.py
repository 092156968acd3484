"""``vsbench solve erem``: extensible Kirchhoff rod of the three-eREM arm (paper 001).

Pressures in kPa (p1,p2,p3), tip load in N (base frame: +z along the unloaded arm, eREM 1 at +x; the
model itself works in paper 001's plane, y along the arm, and the output is rotated to the base frame).
``--locked`` clamps every rod at the unloaded, unlocked shape of the same pressures (inflate, then lock,
then load: paper 001 case c and Table 4).  Prints one JSON object (see host.cli.solve_common) with
``erem_lengths_m`` (the potentiometer readings), strains and curvatures.
"""
from __future__ import annotations

import argparse

from host.cli.solve_common import (
    add_common_arguments,
    guarded,
    parse_floats,
    parse_pressures_kpa,
    preset_from,
    run_solve_command,
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="sun-erem", help="robot preset (sun-erem)")
    parser.add_argument("--pressures", required=True, metavar="P1,P2,P3", help="eREM gauge pressures, kPa")
    parser.add_argument("--locked", action="store_true",
                        help="lock all rods at the unloaded shape of these pressures, then apply the load")
    parser.add_argument("--tip-load", default="0,0,0", metavar="FX,FY,FZ",
                        help="tip force, N, base frame (z along the arm)")
    add_common_arguments(parser, "erem")


@guarded
def run(args: argparse.Namespace) -> int:
    from models import jit

    kernels = jit.first_use("erem")  # cold cache: interpreted now, compiled in the background

    import numpy as np

    from models.erem.arm import EremInputs, lock_lengths_after_inflation, solve
    from models.erem.presets import PRESETS

    robot = preset_from(PRESETS, args.preset)
    pressures = parse_pressures_kpa(args.pressures, ("eREM 1", "eREM 2", "eREM 3"), robot.max_pressure_pa / 1e3)
    tip = parse_floats(args.tip_load, "--tip-load", 3)
    locks = lock_lengths_after_inflation(robot, pressures) if args.locked else None
    fx, fy, fz = tip  # base frame -> the model's paper plane (x lateral, y along the arm)
    inputs = EremInputs(pressures, locked=(args.locked,) * 3, lock_lengths_m=locks, tip_force_n=(fx, fz, -fy))
    if kernels == "numba":
        solve(robot, inputs)  # loads the compiled kernels before timing

    def extra(sol) -> dict:
        it = sol.internal
        return {
            "locked": bool(args.locked),
            "erem_lengths_m": np.asarray(it["erem_lengths_m"]).round(12).tolist(),
            "lock_lengths_m": None if locks is None else [round(x, 12) for x in locks],
            "strains": np.asarray(it["strains"]).round(12).tolist(),
            "curvatures_rad_m": np.asarray(it["curvatures_rad_m"]).round(12).tolist(),
            "backbone_length_m": it["backbone_length_m"],
            "units": {"tip": "m", "shape": "m", "strains": "eps0, eps1..3 per segment",
                      "curvatures_rad_m": "kappa (about x), omega (about z) per segment, per reference length",
                      "residual": "N (axial) / N m (moment) per segment"},
        }

    return run_solve_command(args, lambda: solve(robot, inputs), extra=extra, robot="erem", preset=args.preset)
