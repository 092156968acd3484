"""The robots vsbench models, in one table: presets, inputs, ``solve``, inverse and simulator plant of each.

Everything that needs "the model of robot X" reads it from here: the generic ``vsbench solve ROBOT``,
the simulator's plants, feedforward and tip tracking.  Entries name their parts as ``"module:attribute"``
strings, imported only when asked for, so importing this module costs nothing (``vsbench --help`` reads
it).  Adding a robot means writing its package under ``models/`` and adding one line to ``ROBOTS``.

One frame for every robot: the base frame, origin at the base, z along the undeformed backbone, in
metres.  A model that works in another frame internally (the eREM arm solves in its paper's plane, y
along the arm) names the rotation to the base frame in ``to_base``; :func:`solve` returns every
solution in the base frame.

    from models import registry
    robot = registry.preset("erem", "sun-erem")
    inputs = registry.get("erem").inputs_type()(pressures_pa=(120e3, 0.0, 0.0), locked=(False,) * 3)
    sol = registry.solve("erem", robot, inputs)        # tip in the base frame (z along the backbone)
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass

from models.errors import InputError

BASE_FRAME = "base: origin at the base, z along the undeformed backbone, m"

# paper 001's plane (x lateral, y along the arm) -> base frame (z along the arm): +90 deg about x
_PAPER_PLANE_TO_BASE = ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))


@dataclass(frozen=True)
class RobotModel:
    """One robot: where its parts live and the rotation from its model frame to the base frame."""

    name: str                      # the bench's [bench] robot name
    summary: str
    presets: str                   # "module:attr" of a dict: preset name -> factory()
    inputs: str                    # "module:attr" of the inputs dataclass
    solve: str                     # "module:attr" of solve(robot, inputs, guess=None) -> Solution
    inverse: str | None            # "module:attr" of the feedforward inverse
    plant: str                     # "module:attr" of the simulator plant (firmware_sim; named, not imported)
    aliases: tuple[str, ...] = ()  # other names ``vsbench solve`` accepts
    to_base: tuple | None = None   # 3x3 rotation model frame -> base frame (None: the model is in it)

    def _load(self, ref: str):
        module, attr = ref.split(":")
        return getattr(importlib.import_module(module), attr)

    def preset_table(self) -> dict:
        return self._load(self.presets)

    def inputs_type(self):
        return self._load(self.inputs)

    def solve_function(self):
        return self._load(self.solve)

    def inverse_function(self):
        return None if self.inverse is None else self._load(self.inverse)


ROBOTS: dict[str, RobotModel] = {r.name: r for r in (
    RobotModel("rod-driven", "SMA-locked rod-driven NiTi robot (paper 000): virtual-work PCC statics",
               "models.rod_driven.presets:PRESETS", "models.rod_driven.solver:RodDrivenInputs",
               "models.rod_driven.solver:solve", "models.rod_driven.inverse:inverse",
               "firmware_sim.plant.rod_driven:RodDrivenPlant"),
    RobotModel("erem", "three-eREM pneumatic arm (paper 001): extensible Kirchhoff rod by minimum energy",
               "models.erem.presets:PRESETS", "models.erem.arm:EremInputs", "models.erem.arm:solve",
               "models.erem.inverse:inverse", "firmware_sim.plant.erem:EremPlant",
               to_base=_PAPER_PLANE_TO_BASE),
    RobotModel("tendon", "tendon-driven endoscope rod (paper 002): Cosserat rod with tendon loads",
               "models.tendon.presets:PRESETS", "models.tendon.robot:TendonInputs", "models.tendon.robot:solve",
               "models.tendon.inverse:inverse_tensions", "firmware_sim.plant.tendon:TendonPlant",
               aliases=("tendon-cosserat",)),
    RobotModel("twin-pivot", "cable-driven twin-pivot robot (paper 003): kinetostatics with cable friction",
               "models.twin_pivot.presets:PRESETS", "models.twin_pivot.solver:TwinPivotInputs",
               "models.twin_pivot.solver:solve", "models.twin_pivot.inverse:inverse",
               "firmware_sim.plant.tendon:TwinPivotPlant"),
    RobotModel("pam", "soft manipulator of one extensor and three contractile PAMs (paper 004): Cosserat rod",
               "models.pam.presets:PRESETS", "models.pam.manipulator:PamInputs", "models.pam.manipulator:solve",
               "models.pam.inverse:inverse", "firmware_sim.plant.pam:PamPlant", aliases=("pam-cosserat",)),
)}


def names() -> list[str]:
    """Every robot name (aliases not included)."""
    return list(ROBOTS)


def get(name: str) -> RobotModel:
    """The robot called ``name`` (or one of its aliases); an :class:`InputError` names the known ones."""
    if name in ROBOTS:
        return ROBOTS[name]
    for robot in ROBOTS.values():
        if name in robot.aliases:
            return robot
    known = ", ".join(sorted([*ROBOTS, *(a for r in ROBOTS.values() for a in r.aliases)]))
    raise InputError(f"unknown robot {name!r}; known: {known}")


def preset_names(name: str) -> list[str]:
    return sorted(get(name).preset_table())


def preset(name: str, preset_name: str):
    """The robot parameters of preset ``preset_name`` of robot ``name``."""
    table = get(name).preset_table()
    if preset_name not in table:
        raise InputError(f"robot {name!r}: unknown preset {preset_name!r}; known: {', '.join(sorted(table))}")
    return table[preset_name]()


def to_base_frame(name: str, solution):
    """``solution`` of robot ``name`` with its shape, tip and tip frame in the base frame."""
    rot = get(name).to_base
    if rot is None:
        return solution
    import dataclasses

    import numpy as np

    R = np.asarray(rot, dtype=float)
    return dataclasses.replace(solution, shape=np.asarray(solution.shape) @ R.T,
                               tip_position=R @ np.asarray(solution.tip_position),
                               tip_rotation=R @ np.asarray(solution.tip_rotation))


def solve(name: str, robot, inputs, guess=None):
    """``solve(robot, inputs, guess)`` of robot ``name``, returned in the base frame."""
    return to_base_frame(name, get(name).solve_function()(robot, inputs, guess))
