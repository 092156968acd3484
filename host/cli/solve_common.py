"""Shared plumbing of the ``vsbench solve`` commands: argument parsing, timing, JSON output.

Every solve command prints one JSON object with the same keys for every robot: ``robot``, ``preset``,
``frame`` (the base frame: origin at the base, z along the undeformed backbone), ``tip`` (m),
``tip_rotation``, ``shape`` (m, base first), ``converged``, ``iterations``, ``residual``, ``tolerance``,
``message``, ``solve_ms``, ``internal`` (the robot's own results: rod forces, muscle forces, ...) and
``units``; with ``--repeat N`` also ``solve_ms_median`` over N further solves of the same problem and
``repeat``.  ``--list-presets`` prints the robot's presets.  Bad arguments raise :class:`UsageError` (a
:class:`host.cli.errors.CliError`); ``guarded`` turns it, or a model's ``InputError``, into the CLI's one error
line, ``vsbench solve <robot>: error: ...`` on stderr, and exit status 2.
"""
from __future__ import annotations

import argparse
import functools
import json
import math
import re
import sys
import time
from typing import Callable, Sequence

from host.cli.errors import CliError, fail
from models.errors import InputError


class UsageError(CliError):
    """A command-line argument or input file is wrong; the message names what and where."""


def parse_floats(text: str, name: str, count: int | Sequence[int] | None = None) -> list[float]:
    """Parse ``"a,b,c"`` into finite floats; ``name`` is the option for the error message."""
    parts = [p.strip() for p in text.split(",")]
    values: list[float] = []
    for i, part in enumerate(parts):
        try:
            v = float(part)
        except ValueError:
            raise UsageError(f"{name}: item {i + 1} {part!r} is not a number") from None
        if not math.isfinite(v):
            raise UsageError(f"{name}: item {i + 1} is {part!r}; values must be finite")
        values.append(v)
    if count is not None:
        allowed = (count,) if isinstance(count, int) else tuple(count)
        if len(values) not in allowed:
            want = " or ".join(str(c) for c in allowed)
            raise UsageError(f"{name}: expected {want} comma-separated values, got {len(values)}")
    return values


# Let "--tip-load -3,0,0" parse: argparse otherwise takes "-3,0,0" for an option (a private hook of argparse).
NEGATIVE_LIST = re.compile(r"^-(\d|\.\d)[\d.,eE+\-]*$")


def preset_from(presets: dict, name: str):
    """``presets[name]()``, or a :class:`UsageError` listing the known presets."""
    if name not in presets:
        raise UsageError(f"--preset: unknown preset {name!r}; known: {', '.join(sorted(presets))}")
    return presets[name]()


def parse_pressures_kpa(text: str, names: Sequence[str], max_kpa: float) -> tuple[float, ...]:
    """``--pressures`` in kPa, one per name, each within 0..max_kpa; returned in Pa."""
    values = parse_floats(text, "--pressures", len(names))
    for name, p in zip(names, values):
        if not 0.0 <= p <= max_kpa:
            raise UsageError(f"--pressures: {name} is {p:g} kPa; allowed 0..{max_kpa:g} kPa")
    return tuple(p * 1e3 for p in values)


class _ListPresets(argparse.Action):
    """``--list-presets``: print the robot's presets, one per line, and exit 0 (like ``--help``)."""

    def __init__(self, option_strings, dest, robot: str, **kwargs) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)
        self.robot = robot

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from models import registry

        for name in registry.preset_names(self.robot):
            print(name)
        parser.exit(0)


def add_common_arguments(parser: argparse.ArgumentParser, robot: str) -> None:
    """``--repeat``, ``--json`` and ``--list-presets`` of robot ``robot`` (a :mod:`models.registry` name);
    also lets negative comma lists (``-3,0,0``) be option values."""
    parser._negative_number_matcher = NEGATIVE_LIST
    parser.add_argument("--list-presets", action=_ListPresets, robot=robot,
                        help="print the robot's presets and exit")
    parser.add_argument("--repeat", type=int, default=0, metavar="N",
                        help="also time N further solves from the default guess; reports solve_ms_median")
    parser.add_argument("--json", action="store_true", help="print one JSON object (the default output)")


def timed(fn: Callable[[], object]) -> tuple[object, float]:
    t0 = time.perf_counter()
    out = fn()
    return out, (time.perf_counter() - t0) * 1e3


def solution_record(solution, solve_ms: float, robot: str, preset: str) -> dict:
    """The common JSON fields of a :class:`models.solution.Solution` of robot ``robot``, in the base frame."""
    from models import registry

    solution = registry.to_base_frame(robot, solution)
    return {
        "robot": registry.get(robot).name,
        "preset": preset,
        "frame": registry.BASE_FRAME,
        "tip": [float(v) for v in solution.tip_position],
        "tip_rotation": [[float(v) for v in row] for row in solution.tip_rotation],
        "shape": [[float(v) for v in p] for p in solution.shape],
        "converged": bool(solution.converged),
        "iterations": int(solution.iterations),
        "residual": float(solution.residual),
        "tolerance": float(solution.tolerance),
        "message": solution.message,
        "solve_ms": round(solve_ms, 4),
    }


def run_solve_command(args: argparse.Namespace, solve_once: Callable[[], object],
                      extra: Callable[[object], dict] | None = None, *, robot: str, preset: str) -> int:
    """Solve once (timed), optionally ``--repeat`` more times, print JSON; exit 0, or 1 if not converged.

    ``extra(solution)`` returns the robot's own results, printed under ``internal``; a ``units`` key in
    it is merged into the record's ``units``."""
    if args.repeat < 0:
        raise UsageError(f"--repeat: must be >= 0, got {args.repeat}")
    solution, ms = timed(solve_once)
    record = solution_record(solution, ms, robot, preset)
    internal = dict(extra(solution)) if extra is not None else {}
    units = {"tip": "m", "shape": "m", "tip_rotation": "tip frame in the base frame", "solve_ms": "ms"}
    units.update(internal.pop("units", {}))
    record["internal"] = internal
    record["units"] = units
    if args.repeat:
        times = sorted(timed(solve_once)[1] for _ in range(args.repeat))
        n = len(times)
        record["solve_ms_median"] = round(times[n // 2] if n % 2 else 0.5 * (times[n // 2 - 1] + times[n // 2]), 4)
        record["repeat"] = n
    json.dump(record, sys.stdout)
    sys.stdout.write("\n")
    return 0 if record["converged"] else 1


def guarded(run: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Decorator of a solve command's ``run``: a :class:`UsageError` (or any :class:`CliError`, or a model's
    :class:`InputError`) becomes ``vsbench solve <robot>: error: ...`` on stderr (:func:`host.cli.errors.fail`)
    and exit status 2; ``<robot>`` is the command's name in the CLI's command table."""
    @functools.wraps(run)
    def checked(args: argparse.Namespace) -> int:
        try:
            return run(args)
        except (CliError, InputError) as exc:
            return fail(command_name(run.__module__), str(exc))
    return checked


def command_name(module: str) -> str:
    """``solve <robot>`` of the solve command implemented by ``module`` (``host.cli.main.COMMANDS``); plain
    ``solve`` for a module not in the table."""
    from host.cli.main import COMMANDS

    for name, (module_name, _) in COMMANDS["solve"].items():
        if module_name == module:
            return f"solve {name}"
    return "solve"
