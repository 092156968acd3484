"""``vsbench solve twin-pivot``: kinetostatics of the twin-pivot cable robot (paper 003, assumed model).

Tensions in N (one per cable, section 1's cables first), loads in N, payload in kg.  Prints one JSON
object (see host.cli.solve_common); ``shape`` holds the disc centres, base first.
"""
from __future__ import annotations

import argparse

from host.cli.solve_common import UsageError, add_common_arguments, guarded, parse_floats, run_solve_command


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="twin-pivot", help="robot preset (twin-pivot)")
    parser.add_argument("--tensions", default=None, metavar="T1,...", help="cable tensions at the force sensors, N")
    parser.add_argument("--tip-load", default="0,0,0", metavar="FX,FY,FZ", help="force on the tip disc, N, world frame")
    parser.add_argument("--payload", default="0", metavar="KG", help="mass hung at the tip disc, kg")
    parser.add_argument("--gravity", default="on", choices=("on", "off"), help="gravity along +Y_G (default on)")
    parser.add_argument("--friction", default="loading", choices=("none", "loading", "unloading", "adaptive"),
                        help="cable-hole friction direction (default loading: cables drawn in)")
    add_common_arguments(parser, "twin-pivot")


@guarded
def run(args: argparse.Namespace) -> int:
    from models import jit

    kernels = jit.first_use("twin-pivot")  # cold cache: interpreted now, compiled in the background

    import numpy as np

    from models.twin_pivot import InputError, TwinPivotInputs, solve
    from models.twin_pivot.presets import preset

    try:
        robot = preset(args.preset)
    except KeyError as exc:
        raise UsageError(f"--preset: {exc.args[0]}") from None
    n = robot.cables
    tensions = [0.0] * n if args.tensions is None else parse_floats(args.tensions, "--tensions", n)
    if any(t < 0 for t in tensions):
        raise UsageError("--tensions: cables cannot push; values must be >= 0 N")
    tip = parse_floats(args.tip_load, "--tip-load", 3)
    (payload,) = parse_floats(args.payload, "--payload", 1)
    if payload < 0:
        raise UsageError("--payload: must be >= 0 kg")
    inputs = TwinPivotInputs(tensions_n=tuple(tensions), tip_force_n=tuple(tip), payload_kg=payload,
                             gravity=args.gravity == "on", friction=args.friction)
    def solve_checked():
        try:
            return solve(robot, inputs)
        except InputError as exc:
            raise UsageError(str(exc)) from None

    if kernels == "numba":
        solve_checked()  # validates the inputs and loads the compiled kernels before timing

    def extra(sol) -> dict:
        it = sol.internal
        return {
            "beta_rad": np.asarray(it["beta_rad"]).round(12).tolist(),
            "tip_tension_n": np.asarray(it["tip_tension_n"]).round(9).tolist(),
            "cable_displacement_m": np.asarray(it["cable_displacement_m"]).round(12).tolist(),
            "friction": args.friction,
            "units": {"beta_rad": "rad", "residual": "N m"},
        }

    return run_solve_command(args, solve_checked, extra=extra, robot="twin-pivot", preset=args.preset)
