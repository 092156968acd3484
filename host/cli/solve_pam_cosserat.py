"""``vsbench solve pam-cosserat``: Cosserat statics of the PAM manipulator (paper 004).

Pressures in kPa: extensor PE, contractile PC_I, PC_II, PC_III.  Tip load in N, base frame (the arm
hangs: +z along the unloaded axis, pointing down; +x toward PAM I); a 1 kg weight is ``0,0,9.81``.
Prints one JSON object (see host.cli.solve_common) with the muscles' lengths, forces and contractions.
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
    parser.add_argument("--preset", default="pam-manipulator",
                        help="robot preset (pam-manipulator, pam-manipulator-ei-gain)")
    parser.add_argument("--pressures", required=True, metavar="PE,PC1,PC2,PC3",
                        help="gauge pressures, kPa: extensor, contractile I, II, III")
    parser.add_argument("--tip-load", default="0,0,0", metavar="FX,FY,FZ", help="tip force, N, base frame")
    add_common_arguments(parser, "pam")


@guarded
def run(args: argparse.Namespace) -> int:
    from models import jit

    kernels = jit.first_use("pam")  # cold cache: interpreted now, compiled in the background

    import math

    import numpy as np

    from models.pam.manipulator import PamInputs, bending_angle_rad, solve
    from models.pam.presets import PRESETS

    robot = preset_from(PRESETS, args.preset)
    names = ("extensor PE", "contractile PC1", "contractile PC2", "contractile PC3")
    pressures = parse_pressures_kpa(args.pressures, names, robot.max_pressure_pa / 1e3)
    tip = parse_floats(args.tip_load, "--tip-load", 3)
    inputs = PamInputs(pressures, tip_force_n=tuple(tip))
    if kernels == "numba":
        solve(robot, inputs)  # loads the compiled kernels before timing

    def extra(sol) -> dict:
        it = sol.internal
        return {
            "muscle_lengths_m": np.asarray(it["muscle_lengths_m"]).round(12).tolist(),
            "muscle_forces_n": np.asarray(it["muscle_forces_n"]).round(9).tolist(),
            "muscle_contractions": np.asarray(it["muscle_contractions"]).round(12).tolist(),
            "net_axial_force_n": round(it["net_axial_force_n"], 9),
            "bending_angle_deg": math.degrees(bending_angle_rad(sol)),
            "coupling": it["coupling"],
            "units": {"muscle order": "extensor, PAM I, PAM II, PAM III",
                      "muscle_forces_n": "magnitudes: extensor push, contractile pull",
                      "residual": "max(rod tip-wrench residual (dimensionless), muscle force mismatch in N x 0.01);"
                                        " tolerance 1e-9 means a mismatch of 1e-7 N"},
        }

    return run_solve_command(args, lambda: solve(robot, inputs), extra=extra, robot="pam", preset=args.preset)
