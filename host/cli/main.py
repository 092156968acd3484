"""``vsbench`` entry point.

Subcommands live in their own modules under ``host.cli`` and are imported only when run, so
``vsbench --help`` stays fast.  Each module provides ``add_arguments(parser)`` and ``run(args) -> int``;
its top level imports nothing heavy (no numpy, numba, can, cantools).
"""
from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, one-line help).  Nested groups are dicts of the same shape.
COMMANDS: dict[str, tuple[str, str] | dict] = {
    "run": ("host.cli.cmd_run", "run a scripted stiffening sequence on a bench or the embedded simulator"),
    "report": ("host.cli.cmd_report", "regenerate plots and a summary from a run directory"),
    "stop": ("host.cli.cmd_stop", "operator stop: every device on a bus to its safe state"),
    "sim": ("host.cli.cmd_sim", "run a bench's firmware simulator in real time on a bus"),
    "monitor": ("host.cli.cmd_monitor", "show live decoded bus traffic"),
    "hil": ("host.cli.cmd_hil", "run a sequence against the simulator process on a real transport (HIL), with faults"),
    "log": {
        "decode": ("host.cli.cmd_log_decode", "print the decoded messages of a BLF/ASC log"),
    },
    "solve": {
        "rod-driven": ("host.cli.solve_rod_driven", "statics of the SMA-locked rod-driven robot (paper 000)"),
        "twin-pivot": ("host.cli.solve_twin_pivot", "kinetostatics of the twin-pivot cable robot (paper 003)"),
        "tendon-cosserat": ("host.cli.solve_tendon_cosserat", "Cosserat statics of a tendon-driven rod (paper 002)"),
        "pam-cosserat": ("host.cli.solve_pam_cosserat", "Cosserat statics of the PAM manipulator (paper 004)"),
        "erem": ("host.cli.solve_erem", "extensible Kirchhoff rod of the eREM arm (paper 001)"),
        "sma-thermal": (
            "host.cli.solve_sma_thermal",
            "SMA heating and cooling times of a rod-driven preset (paper 000)",
        ),
    },
    "budget": ("host.cli.cmd_budget", "bus-load budget of a bench's periodic traffic"),
    "campaign": (
        "host.cli.cmd_campaign",
        "many simulated runs over parameter grids, Monte Carlo and seeds on Dask; fit",
    ),
    "view": ("host.cli.cmd_view", "the bench in the browser: watch a live bus or replay a run directory"),
    "firmware": {
        "build": ("host.cli.cmd_firmware", "compile the lab boards' C firmware (host build; --cross for MCUs)"),
        "run": ("host.cli.cmd_firmware", "run a bench's firmware devices as one board process on a new pty"),
    },
}



def _add_group(subparsers, table: dict, prefix: str) -> None:
    for name, entry in table.items():
        if isinstance(entry, dict):
            group = subparsers.add_parser(name, help=f"{name} subcommands")
            sub = group.add_subparsers(dest=f"{prefix}{name}_cmd", metavar="COMMAND", required=True)
            _add_group(sub, entry, f"{prefix}{name}_")
            continue
        module_name, help_text = entry
        parser = subparsers.add_parser(name, help=help_text, description=help_text)
        parser.set_defaults(_module=module_name)
        parser.set_defaults(_parser=parser)
        # Arguments are added only for the subcommand actually chosen (see main), keeping --help fast.


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vsbench",
        description="Bench software for variable-stiffness continuum robots.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_group(sub, COMMANDS, "")
    return parser


def _find_module(argv: list[str]) -> str | None:
    """The module of the (possibly nested) subcommand named in argv, without importing anything."""
    table: dict | tuple = COMMANDS
    for word in argv:
        if word.startswith("-"):
            continue
        if not isinstance(table, dict) or word not in table:
            break
        table = table[word]
        if isinstance(table, tuple):
            return table[0]
    return None


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    module_name = _find_module(argv)
    if module_name is not None:
        module = importlib.import_module(module_name)
        # Re-build the chosen leaf parser with its real arguments.
        leaf = _leaf_parser(parser, argv)
        module.add_arguments(leaf)
        args = parser.parse_args(argv)
        try:
            return int(module.run(args) or 0)
        except KeyboardInterrupt:
            print("vsbench: interrupted", file=sys.stderr)
            return 130
        except BrokenPipeError:  # output piped into head & co.: stop quietly, as Unix tools do
            import os

            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
    parser.parse_args(argv)  # prints help or a usage error and exits
    return 2


def _leaf_parser(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.ArgumentParser:
    current = parser
    for word in argv:
        if word.startswith("-"):
            continue
        subactions = [a for a in current._actions if isinstance(a, argparse._SubParsersAction)]
        if not subactions or word not in subactions[0].choices:
            break
        current = subactions[0].choices[word]
    return current


if __name__ == "__main__":
    sys.exit(main())
