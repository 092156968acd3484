"""``vsbench solve rod-driven``: statics of the SMA-locked rod-driven robot (paper 000).

Displacements in mm (D11,D12,D13,D21,D22,D23; D_u3 must equal -D_u1 - D_u2, Eq. 6), loads in N,
current in A.  Prints one JSON object (see host.cli.solve_common); ``shape`` holds the disk centres, base first.
"""
from __future__ import annotations

import argparse

from host.cli.solve_common import UsageError, add_common_arguments, guarded, parse_floats, run_solve_command


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="yang-sma", help="robot preset (yang-sma, yang-sma-table2)")
    parser.add_argument("--displacements", default=None, metavar="D11,...,D23",
                        help="rod displacements, mm, 3 per module (default all 0)")
    parser.add_argument("--tip-load", default="0,0,0", metavar="FX,FY,FZ", help="force on the end disk, N, base frame")
    parser.add_argument("--sma-current", default="0", metavar="A",
                        help="SMA current, A: one value for all modules or one per module")
    parser.add_argument("--gravity", default="on", choices=("on", "off"), help="gravity along -x (default on)")
    add_common_arguments(parser, "rod-driven")


@guarded
def run(args: argparse.Namespace) -> int:
    from models import jit

    kernels = jit.first_use("rod-driven")  # cold cache: interpreted now, compiled in the background

    import numpy as np

    from models.rod_driven import InputError, RodDrivenInputs, solve
    from models.rod_driven.presets import preset

    try:
        robot = preset(args.preset)
    except KeyError as exc:
        raise UsageError(f"--preset: {exc.args[0]}") from None
    n = 3 * robot.modules
    disp_mm = [0.0] * n if args.displacements is None else parse_floats(args.displacements, "--displacements", n)
    tip = parse_floats(args.tip_load, "--tip-load", 3)
    current = parse_floats(args.sma_current, "--sma-current", (1, robot.modules))
    if any(c < 0 for c in current):
        raise UsageError("--sma-current: must be >= 0 A")
    inputs = RodDrivenInputs(
        displacements_m=tuple(d * 1e-3 for d in disp_mm), tip_force_n=tuple(tip),
        sma_current_a=current[0] if len(current) == 1 else tuple(current), gravity=args.gravity == "on")
    def solve_checked():
        try:
            return solve(robot, inputs)
        except InputError as exc:
            raise UsageError(f"--displacements/--tip-load/--sma-current: {exc}") from None

    if kernels == "numba":
        solve_checked()  # validates the inputs and loads the compiled kernels before timing

    def extra(sol) -> dict:
        it = sol.internal
        return {
            "rod_forces_n": np.asarray(it["rod_forces_n"]).round(9).tolist(),
            "theta_rad": np.asarray(it["theta_rad"]).round(12).tolist(),
            "phi_rad": np.asarray(it["phi_rad"]).round(12).tolist(),
            "clamp_friction_n": np.asarray(it["clamp_friction_n"]).tolist(),
            "sma_tension_n": np.asarray(it["sma_tension_n"]).tolist(),
            "sma_temperature_c": it["sma_temperature_c"],
            "units": {"rod_forces_n": "N, tension positive", "residual": "N m / m"},
        }

    return run_solve_command(args, solve_checked, extra=extra, robot="rod-driven", preset=args.preset)
