"""``vsbench solve tendon-cosserat``: Cosserat statics of a tendon-driven rod (paper 002 and robot files).

    vsbench solve tendon-cosserat (--preset NAME | --robot FILE.toml) --tensions t1,...,tn
                                  [--tip-force fx,fy,fz] [--repeat N] --json

Tensions and forces in N; base at the origin, undeformed rod along +z.  A robot file holds
``length`` (m), ``diameter`` (m, solid circular backbone), ``youngs_modulus`` and ``shear_modulus``
(Pa), ``density`` (kg/m^3), ``gravity`` ([gx, gy, gz] m/s^2, base frame), ``tendon_model``
("tip-moment" or "distributed") and ``[[tendons]]`` tables with ``offset`` (m) and ``angle`` (rad
from x about z); optional ``twist_rate`` (rad/m, helical route) and ``s_end`` (m) per tendon, and
``n_steps``, ``rod_model`` ("cosserat"/"kirchhoff"), ``tip_moment_frame`` ("global"/"follower"),
``name`` at the top.  Errors in the file are reported as ``file:line: message``.
"""
from __future__ import annotations

import argparse

from host.cli.solve_common import UsageError, add_common_arguments, guarded, parse_floats, run_solve_command


def add_arguments(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--preset", metavar="NAME", help="a built-in robot, e.g. isbister-endoscope")
    source.add_argument("--robot", metavar="FILE.toml", help="a robot description file")
    parser.add_argument("--tensions", required=True, metavar="T1,...,Tn", help="tendon tensions, N (>= 0)")
    parser.add_argument("--tip-force", metavar="FX,FY,FZ", default=None, help="dead tip force, N, base frame")
    add_common_arguments(parser, "tendon")


class RobotFileError(UsageError):
    """A robot file is wrong; the message starts with ``file:line:``."""


def robot_keys() -> dict:
    """The keys of a robot file (:mod:`protocol.toml_table`): rod, tendon model and its ``[[tendons]]``."""
    from models.tendon import TENDON_MODELS
    from protocol.toml_table import Key

    positive = {"lo": 0.0, "lo_open": True}
    tendon = {
        "offset": Key("number", unit="m", lo=0.0, help="tendon distance from the backbone"),
        "angle": Key("number", unit="rad", help="from x about z"),
        "twist_rate": Key("number", 0.0, unit="rad/m", help="helical route"),
        "s_end": Key("number", None, unit="m", **positive, help="arc length where the tendon ends"),
        "name": Key("any", None),
    }
    return {
        "length": Key("number", unit="m", **positive),
        "diameter": Key("number", unit="m", **positive, help="solid circular backbone"),
        "youngs_modulus": Key("number", unit="Pa", **positive),
        "shear_modulus": Key("number", unit="Pa", **positive),
        "density": Key("number", unit="kg/m^3", lo=0.0),
        "gravity": Key("numbers", unit="m/s^2", length=3, help="[gx, gy, gz] in the base frame"),
        "tendon_model": Key("text", choices=TENDON_MODELS),
        "n_steps": Key("int", 100, lo=1, hi=100_000),
        "rod_model": Key("text", "cosserat", choices=("cosserat", "kirchhoff")),
        "tip_moment_frame": Key("text", "global", choices=("global", "follower")),
        "name": Key("text", None),
        "tendons": Key("tables", keys=tendon, help="at least one [[tendons]] table (offset, angle)"),
    }


def _route(doc, i: int, t: dict, length: float, model: str):
    """The :class:`models.tendon.TendonRoute` of the checked ``[[tendons]]`` table ``i``."""
    from models.tendon import TendonRoute
    from protocol.toml_table import fail

    s_end = t["s_end"]
    if s_end is not None and s_end > length:
        raise fail(doc, ("tendons", i, "s_end"), f"tendons[{i}].s_end: {s_end:g} m is beyond the rod length "
                                                 f"{length:g} m")
    if s_end is not None and model == "tip-moment" and s_end < length:
        raise fail(doc, ("tendons", i, "s_end"), f"tendons[{i}].s_end: the tip-moment model needs tendons "
                                                 f"terminated at the tip")
    return TendonRoute(offset=t["offset"], angle=t["angle"], twist_rate=t["twist_rate"], s_end=s_end,
                       name=str(t["name"] if t["name"] is not None else f"T{i + 1}"))


def parse_robot_text(text: str, path: str = "<robot>"):
    """A :class:`models.tendon.TendonRobot` from TOML text; :class:`RobotFileError` names file:line."""
    from models.cosserat import RodProperties
    from models.tendon import TendonRobot
    from protocol.toml_table import check_table, fail
    from protocol.tomlfile import FileError, TomlFile

    try:
        doc = TomlFile.parse(text, path)
        v = check_table(doc, (), doc.data, robot_keys())
        if not v["tendons"]:
            raise fail(doc, ("tendons",), "tendons: at least one [[tendons]] table (offset, angle) is required")
        routes = tuple(_route(doc, i, t, v["length"], v["tendon_model"]) for i, t in enumerate(v["tendons"]))
    except FileError as exc:
        raise RobotFileError(str(exc)) from None
    rod = RodProperties.circular(length=v["length"], diameter=v["diameter"], youngs_modulus=v["youngs_modulus"],
                                 shear_modulus=v["shear_modulus"], density=v["density"], gravity=v["gravity"])
    return TendonRobot(rod=rod, tendons=routes, tendon_model=v["tendon_model"], tip_moment_frame=v["tip_moment_frame"],
                       rod_model=v["rod_model"], n_steps=v["n_steps"], name=v["name"] if v["name"] else path)


def load_robot(path: str):
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise UsageError(f"--robot: cannot read {path!r}: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise RobotFileError(f"{path}:1: not UTF-8 text") from None
    return parse_robot_text(text, path)


@guarded
def run(args: argparse.Namespace) -> int:
    from models import jit

    kernels = jit.first_use("tendon")  # cold cache: interpreted now, compiled in the background

    from models.cosserat import warm_up
    from models.tendon import preset, solve_tendon

    if args.preset is not None:
        try:
            robot = preset(args.preset)
        except KeyError as exc:
            raise UsageError(f"--preset: {exc.args[0]}") from None
    else:
        robot = load_robot(args.robot)
    n = len(robot.tendons)
    tensions = parse_floats(args.tensions, "--tensions", n)
    for i, t in enumerate(tensions):
        if t < 0.0:
            raise UsageError(f"--tensions: item {i + 1} is {t:g} N; tendons only pull (>= 0)")
    tip_force = parse_floats(args.tip_force, "--tip-force", 3) if args.tip_force is not None else [0.0, 0.0, 0.0]

    jit_ms = warm_up() if kernels == "numba" else 0.0  # numba cache load: not part of solve_ms

    def solve_once():
        return solve_tendon(robot, tensions, tip_force)

    def extra(sol) -> dict:
        return {
            "robot_name": robot.name,
            "tendon_model": robot.tendon_model,
            "tensions_N": [float(t) for t in tensions],
            "tip_force_N": [float(f) for f in tip_force],
            "tendon_displacements_m": [float(d) for d in sol.internal["tendon_displacements_m"]],
            "jit_load_ms": round(jit_ms, 3),
        }

    return run_solve_command(args, solve_once, extra, robot="tendon",
                             preset=args.preset if args.preset is not None else args.robot)
