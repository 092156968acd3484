"""``vsbench solve sma-thermal``: heating and cooling times of a rod-driven preset's SMA springs (paper 000).

    vsbench solve sma-thermal --preset yang-sma --current 2 [--duration 60] [--dt 0.1] [--json]

Uses the preset's own thermal model (``robot.sma_thermal``: for ``yang-sma`` the two-node network
``models.sma_thermal.YANG_SMA_THERMAL``, the object the simulator's SMA drivers run) and its lock chain:
``time_to_transition_s`` from room temperature at the constant current to the preset's transition
temperature; ``time_to_unlock_s`` switched off from the steady state at that current down to the unlock
temperature (the lock chain's friction at the preset's ``unload_fraction`` of its hot value);
``trace`` the wire and body temperatures of both phases every ``--dt`` s.  Exit 2 on bad arguments.
"""
from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="yang-sma", help="rod-driven robot preset (default yang-sma)")
    parser.add_argument("--current", type=float, default=2.0, metavar="A", help="constant SMA current, A (default 2)")
    parser.add_argument("--duration", type=float, default=60.0, metavar="S",
                        help="length of each traced phase, heating then cooling, s (default 60)")
    parser.add_argument("--dt", type=float, default=0.1, metavar="S", help="trace interval, s (default 0.1)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _finite(v: float):
    import math

    return v if math.isfinite(v) else None


def run(args: argparse.Namespace) -> int:
    import json
    from dataclasses import asdict

    from host.cli.errors import fail

    def error(text: str) -> int:
        return fail("solve sma-thermal", text)

    from models.rod_driven.presets import preset
    from models.sma_thermal import TwoNodeSmaThermal
    from models.sma_thermal_fit import times as thermal_times

    try:
        robot = preset(args.preset)
    except KeyError as exc:
        return error(f"--preset: {exc.args[0]}")
    thermal = robot.sma_thermal
    if not isinstance(thermal, TwoNodeSmaThermal):
        return error(f"--preset {args.preset}: its SMA thermal model is the one-node Eq. (19) model "
                     f"({type(thermal).__name__}), not a two-node network; use --preset yang-sma")
    if not 0.0 < args.current <= robot.sma_max_current_a:
        return error(f"--current {args.current:g}: must be in (0, {robot.sma_max_current_a:g}] A")
    if not 0.0 < args.duration <= 3600.0:
        return error(f"--duration {args.duration:g}: must be in (0, 3600] s")
    if not 0.0 < args.dt <= args.duration or args.duration / args.dt > 100000:
        return error(f"--dt {args.dt:g}: must be in (0, --duration] with at most 100000 points")
    t = thermal_times(robot, thermal, args.current)
    ambient = (thermal.ambient_c, thermal.ambient_c)
    steady = thermal.steady_state_c(args.current)
    heating = thermal.trace_c(ambient, args.current, args.duration, args.dt)
    cooling = thermal.trace_c(steady, 0.0, args.duration, args.dt)
    out = {
        "preset": args.preset, "current_a": args.current,
        "transition_temperature_c": thermal.transition_c, "unlock_temperature_c": t.unlock_temperature_c,
        "time_to_transition_s": _finite(t.time_to_transition_s), "time_to_unlock_s": _finite(t.time_to_unlock_s),
        "time_to_stiffness_90_s": _finite(t.time_to_stiffness_90_s), "time_to_settle_s": _finite(t.time_to_settle_s),
        "steady_wire_c": t.steady_wire_c, "steady_body_c": t.steady_body_c,
        "time_constants_s": list(thermal.time_constants_s()),
        "parameters": {"model": type(thermal).__name__, **asdict(thermal)},
        "trace": {"columns": ["t_s", "wire_c", "body_c"], "heating": [list(r) for r in heating],
                  "cooling_from_steady": [list(r) for r in cooling]},
        "units": {"time": "s", "temperature": "degC", "capacity": "J/K", "conductance": "W/K"},
    }
    if args.json:
        print(json.dumps(out))
        return 0

    def s(v) -> str:
        return "never" if v is None else f"{v:.2f} s"

    print(f"{args.preset}: SMA at {args.current:g} A ({out['parameters']['model']})")
    print(f"  to the transition temperature {thermal.transition_c:g} degC: {s(out['time_to_transition_s'])}")
    print(f"  cooling from steady ({t.steady_wire_c:.1f} degC wire, {t.steady_body_c:.1f} degC body) to unlock "
          f"({t.unlock_temperature_c:.2f} degC): {s(out['time_to_unlock_s'])}")
    print(f"  friction at 90 % of steady: {s(out['time_to_stiffness_90_s'])}; wire within 5 % of its rise: "
          f"{s(out['time_to_settle_s'])}")
    return 0
