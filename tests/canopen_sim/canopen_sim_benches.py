"""Benches for the simulated CANopen device tests: the project's own benches with some entries played as
CiA 402 drives / CiA 401 channels (built in memory), and small helpers read through the canopen library."""
from __future__ import annotations

import dataclasses
from pathlib import Path

from canopen.profiles.p402 import State402

from firmware_sim.canopen.testing import with_canopen
from protocol.bench_file import load_bench
from protocol.canopen_config import CanopenConfig

ROOT = Path(__file__).resolve().parents[2]
EDS402 = ROOT / "protocol" / "eds" / "vsbench-cia402.eds"
EDS401 = ROOT / "protocol" / "eds" / "vsbench-cia401.eds"
COUNTS_PER_M = 2048000.0          # as benches/yang-sma-canopen.toml: 512-count encoder x4, 1 mm lead
FORCE_SCALE_N = 0.0030518         # N per raw count of the force inputs
PRESSURE_SCALE_PA = 10.0          # Pa per raw count of the regulator channels
RODS = ("rod11", "rod12", "rod13", "rod21", "rod22", "rod23")
CELLS = ("lc11", "lc12", "lc13", "lc21", "lc22", "lc23")
MODULE_NODE = 7


def drive_config(node_id: int, mode: str = "pp") -> CanopenConfig:
    return CanopenConfig(node_id=node_id, eds=EDS402, mode=mode, counts_per_m=COUNTS_PER_M)


def yang_canopen(cells: bool = True, robot: bool = True):
    """benches/yang-sma.toml with the six rod motors on CiA 402 drives (nodes 1..6) and the six force
    sensors on one CiA 401 module (node 7, inputs 1..6); stand-in plant for speed, or (``robot=False``) no
    robot at all: the sliders carry no load, so a move follows the drive's profile exactly."""
    configs = {name: ("cia402", drive_config(i + 1)) for i, name in enumerate(RODS)}
    if cells:
        for i, name in enumerate(CELLS):
            configs[name] = ("cia401", CanopenConfig(node_id=MODULE_NODE, eds=EDS401, channels={"input": i + 1},
                                                     scale={"input": FORCE_SCALE_N}, offset={"input": 0.0}))
    bench = with_canopen(load_bench(ROOT / "benches" / "yang-sma.toml"), configs, plant={"solver": "standin"})
    return bench if robot else dataclasses.replace(bench, robot="none", plant={})


def pam_canopen():
    """benches/pam-manipulator.toml with the four regulators on one CiA 401 module (node 9): set-points on
    outputs 1..4, pressure monitors on inputs 5..8."""
    configs = {}
    for i, name in enumerate(("reg_e", "reg_c1", "reg_c2", "reg_c3")):
        configs[name] = ("cia401", CanopenConfig(node_id=9, eds=EDS401, channels={"output": i + 1, "monitor": i + 5},
                                                 scale={"output": PRESSURE_SCALE_PA, "monitor": PRESSURE_SCALE_PA}))
    return with_canopen(load_bench(ROOT / "benches" / "pam-manipulator.toml"), configs, plant={"solver": "standin"})


def state_of(statusword: int) -> str:
    """CiA 402 state of a statusword by the canopen library's masks (independent of the simulator)."""
    for name, (mask, value) in State402.SW_MASK.items():
        if statusword & mask == value:
            return name
    raise AssertionError(f"statusword 0x{statusword:04X} matches no CiA 402 state")


def enable(drive) -> None:
    for cw in (0x06, 0x07, 0x0F):          # shutdown, switch on, enable operation
        drive.sdo[0x6040].raw = cw


def emcy_codes(rig, node_id: int, since: float = -1.0) -> list[tuple[float, int, int]]:
    """(time, error code, error register) of every EMCY of a node the master received."""
    return [(m.timestamp, int.from_bytes(m.data[0:2], "little"), m.data[2]) for m in rig.of(0x80 + node_id, since)]
