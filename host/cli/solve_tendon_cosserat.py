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
import math
import re

from host.cli.solve_common import UsageError, add_common_arguments, guarded, parse_floats, run_solve_command

REQUIRED = ("length", "diameter", "youngs_modulus", "shear_modulus", "density", "gravity", "tendon_model")
OPTIONAL = ("n_steps", "rod_model", "tip_moment_frame", "name")
TENDON_REQUIRED = ("offset", "angle")
TENDON_OPTIONAL = ("twist_rate", "s_end", "name")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--preset", metavar="NAME", help="a built-in robot, e.g. isbister-endoscope")
    source.add_argument("--robot", metavar="FILE.toml", help="a robot description file")
    parser.add_argument("--tensions", required=True, metavar="T1,...,Tn", help="tendon tensions, N (>= 0)")
    parser.add_argument("--tip-force", metavar="FX,FY,FZ", default=None, help="dead tip force, N, base frame")
    add_common_arguments(parser, "tendon")


class RobotFileError(UsageError):
    """A robot file is wrong; the message starts with ``file:line:``."""


def _key_line(text: str, key: str, start_line: int = 1, end_line: int | None = None) -> int:
    """Line (1-based) of ``key = ...`` between start_line and end_line, else start_line."""
    pattern = re.compile(rf"^\s*{re.escape(key)}\s*=")
    lines = text.splitlines()
    stop = len(lines) if end_line is None else min(end_line, len(lines))
    for i in range(max(start_line, 1) - 1, stop):
        if pattern.match(lines[i]):
            return i + 1
    return start_line


def _table_spans(text: str, header: str) -> list[tuple[int, int]]:
    """(first line, last line) of each ``[[header]]`` table, 1-based."""
    lines = text.splitlines()
    starts = [i + 1 for i, ln in enumerate(lines) if re.match(rf"^\s*\[\[\s*{re.escape(header)}\s*\]\]", ln)]
    spans = []
    for k, s in enumerate(starts):
        nxt = [i + 1 for i, ln in enumerate(lines) if i + 1 > s and re.match(r"^\s*\[", ln)]
        spans.append((s, (nxt[0] - 1) if nxt else len(lines)))
    return spans


def _number(value, where: str, name: str, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise RobotFileError(f"{where}: {name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise RobotFileError(f"{where}: {name} must be finite, got {value!r}")
    if positive and not v > 0.0:
        raise RobotFileError(f"{where}: {name} must be > 0, got {value!r}")
    if nonneg and v < 0.0:
        raise RobotFileError(f"{where}: {name} must be >= 0, got {value!r}")
    return v


def parse_robot_text(text: str, path: str = "<robot>"):  # noqa: C901 (flat key-by-key parser of the robot text format)
    """A :class:`models.tendon.TendonRobot` from TOML text; :class:`RobotFileError` names file:line."""
    import tomllib

    from models.cosserat import RodProperties
    from models.tendon import TENDON_MODELS, TendonRobot, TendonRoute

    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"at line (\d+)", str(exc))
        line = m.group(1) if m else "1"
        raise RobotFileError(f"{path}:{line}: invalid TOML: {exc}") from None

    def at(key: str) -> str:
        return f"{path}:{_key_line(text, key)}"

    for key in data:
        if key not in REQUIRED + OPTIONAL + ("tendons",):
            raise RobotFileError(f"{at(key)}: unknown key {key!r} (known: {', '.join(REQUIRED + OPTIONAL)}, "
                                 "[[tendons]])")
    for key in REQUIRED:
        if key not in data:
            raise RobotFileError(f"{path}:1: missing required key {key!r}")
    length = _number(data["length"], at("length"), "length", positive=True)
    diameter = _number(data["diameter"], at("diameter"), "diameter", positive=True)
    E = _number(data["youngs_modulus"], at("youngs_modulus"), "youngs_modulus", positive=True)
    G = _number(data["shear_modulus"], at("shear_modulus"), "shear_modulus", positive=True)
    rho = _number(data["density"], at("density"), "density", nonneg=True)
    gravity = data["gravity"]
    if not isinstance(gravity, list) or len(gravity) != 3:
        raise RobotFileError(f"{at('gravity')}: gravity must be [gx, gy, gz] in m/s^2, got {gravity!r}")
    gravity = [_number(g, at("gravity"), "gravity component") for g in gravity]
    model = data["tendon_model"]
    if model not in TENDON_MODELS:
        raise RobotFileError(f"{at('tendon_model')}: tendon_model must be one of "
                             f"{', '.join(repr(m) for m in TENDON_MODELS)}, got {model!r}")
    n_steps = data.get("n_steps", 100)
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or not (1 <= n_steps <= 100000):
        raise RobotFileError(f"{at('n_steps')}: n_steps must be an integer in 1..100000, got {n_steps!r}")
    rod_model = data.get("rod_model", "cosserat")
    if rod_model not in ("cosserat", "kirchhoff"):
        raise RobotFileError(f"{at('rod_model')}: rod_model must be 'cosserat' or 'kirchhoff', got {rod_model!r}")
    frame = data.get("tip_moment_frame", "global")
    if frame not in ("global", "follower"):
        raise RobotFileError(f"{at('tip_moment_frame')}: tip_moment_frame must be 'global' or 'follower', "
                             f"got {frame!r}")
    name = data.get("name", path)
    if not isinstance(name, str):
        raise RobotFileError(f"{at('name')}: name must be a string")
    tendons_raw = data.get("tendons")
    spans = _table_spans(text, "tendons")
    if not isinstance(tendons_raw, list) or not tendons_raw:
        raise RobotFileError(f"{path}:1: at least one [[tendons]] table (offset, angle) is required")
    routes = []
    for i, t in enumerate(tendons_raw):
        first, last = spans[i] if i < len(spans) else (1, None)

        def tat(key: str) -> str:
            return f"{path}:{_key_line(text, key, first, last)}"

        if not isinstance(t, dict):
            raise RobotFileError(f"{path}:{first}: tendons must be [[tendons]] tables")
        for key in t:
            if key not in TENDON_REQUIRED + TENDON_OPTIONAL:
                raise RobotFileError(f"{tat(key)}: unknown key {key!r} in tendon {i + 1} "
                                     f"(known: {', '.join(TENDON_REQUIRED + TENDON_OPTIONAL)})")
        for key in TENDON_REQUIRED:
            if key not in t:
                raise RobotFileError(f"{path}:{first}: tendon {i + 1} lacks {key!r}")
        offset = _number(t["offset"], tat("offset"), "offset", nonneg=True)
        if offset >= 0.5 * length and offset > 0.0:
            pass  # large offsets are allowed (discs may be wide); the solver checks geometry
        angle = _number(t["angle"], tat("angle"), "angle")
        twist = _number(t.get("twist_rate", 0.0), tat("twist_rate"), "twist_rate")
        s_end = t.get("s_end")
        if s_end is not None:
            s_end = _number(s_end, tat("s_end"), "s_end", positive=True)
            if s_end > length:
                raise RobotFileError(f"{tat('s_end')}: s_end {s_end} m is beyond the rod length {length} m")
            if model == "tip-moment" and s_end < length:
                raise RobotFileError(f"{tat('s_end')}: the tip-moment model needs tendons terminated at the tip")
        routes.append(TendonRoute(offset=offset, angle=angle, twist_rate=twist, s_end=s_end,
                                  name=str(t.get("name", f"T{i + 1}"))))
    rod = RodProperties.circular(length=length, diameter=diameter, youngs_modulus=E, shear_modulus=G,
                                 density=rho, gravity=tuple(gravity))
    return TendonRobot(rod=rod, tendons=tuple(routes), tendon_model=model, tip_moment_frame=frame,
                       rod_model=rod_model, n_steps=n_steps, name=name)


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

    jit_ms = warm_up()  # numba cache load: not part of solve_ms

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
