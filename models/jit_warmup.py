"""Warm-up solves of each robot: the calls the first-use commands make (``vsbench solve``'s default inputs,
the simulator plant's warm-started re-solves, locks), run by the background compiler so numba caches every
kernel signature they use.  Also the problems :mod:`tests.models.test_jit_modes` solves in both modes.

``problems(robot)`` yields ``(label, solve)`` pairs: ``solve(guess)`` returns a :class:`models.solution.Solution`
(``guess``: the previous problem's solution, or None).
"""
from __future__ import annotations

from typing import Callable, Iterator


def _rod_driven() -> Iterator[tuple[str, Callable]]:
    from models.rod_driven import RodDrivenInputs, solve, unloaded_lock_reference
    from models.rod_driven.presets import preset

    robot = preset("yang-sma")
    free = RodDrivenInputs(displacements_m=(4e-3, -2e-3, -2e-3, 2e-3, -4e-3, 2e-3), tip_force_n=(-1.0, 0.0, 0.0))
    yield "cli", lambda guess: solve(robot, free)
    base = dict(displacements_m=(3e-3, -1.5e-3, -1.5e-3, 1e-3, -2e-3, 1e-3), tip_force_n=(-0.5, 0.0, 0.0))
    yield "plant warm", lambda guess: solve(robot, RodDrivenInputs(**base, lock_friction_n=(0.0, 0.0)),
                                            guess=getattr(guess, "state", None))
    ref = unloaded_lock_reference(robot, RodDrivenInputs(**base))
    yield "plant locked", lambda guess: solve(robot, RodDrivenInputs(**base, lock_friction_n=(5.0, 5.0),
                                                                     lock_reference=ref))
    yield "cli sma", lambda guess: solve(robot, RodDrivenInputs(displacements_m=(0.0,) * 6, sma_current_a=1.0))


def _twin_pivot() -> Iterator[tuple[str, Callable]]:
    from models.twin_pivot.presets import PRESETS
    from models.twin_pivot.solver import TwinPivotInputs, solve

    robot = PRESETS["twin-pivot"]()
    yield "cli", lambda guess: solve(robot, TwinPivotInputs(tensions_n=(10.0, 0, 0, 0, 0, 0)))
    yield "plant warm", lambda guess: solve(robot, TwinPivotInputs(tensions_n=(8.0, 1.0, 0, 2.0, 0, 0),
                                                                   tip_force_n=(0.1, 0.0, 0.0), previous=guess),
                                            guess=getattr(guess, "state", None))


def _tendon() -> Iterator[tuple[str, Callable]]:
    import numpy as np

    from models.cosserat import warm_up
    from models.tendon import preset, solve_tendon

    robot = preset("isbister-endoscope")
    yield "cli warm-up", lambda guess: (warm_up(), solve_tendon(robot, [0.0, 3.0, 0.0, 0.0], [0.0, 0.0, 0.0]))[1]
    yield "plant warm", lambda guess: solve_tendon(robot, np.array([0.5, 2.5, 0.0, 0.0]), (0.0, 0.0, 0.0),
                                                   guess=guess)


def _pam() -> Iterator[tuple[str, Callable]]:
    from models.pam.manipulator import PamInputs, solve
    from models.pam.presets import PRESETS

    robot = PRESETS["pam-manipulator"]()
    yield "cli", lambda guess: solve(robot, PamInputs((10e3, 70e3, 15e3, 15e3)))
    yield "plant warm", lambda guess: solve(robot, PamInputs((12e3, 60e3, 15e3, 20e3), (0.0, 0.0, 0.0)),
                                            guess=guess)


def _erem() -> Iterator[tuple[str, Callable]]:
    from models.erem.arm import EremInputs, lock_lengths_after_inflation, solve
    from models.erem.presets import PRESETS

    robot = PRESETS["sun-erem"]()
    pressures = (200e3, 50e3, 50e3)
    yield "cli", lambda guess: solve(robot, EremInputs(pressures))
    locks = lock_lengths_after_inflation(robot, pressures)
    yield "cli locked", lambda guess: solve(robot, EremInputs(pressures, locked=(True,) * 3, lock_lengths_m=locks,
                                                              tip_force_n=(0.5, 0.0, 0.0)))
    yield "plant warm", lambda guess: solve(robot, EremInputs((150e3, 60e3, 50e3), (False,) * 3, locks,
                                                              (0.0, 0.0, 0.0)), guess=getattr(guess, "state", None))


PROBLEMS = {"rod-driven": _rod_driven, "twin-pivot": _twin_pivot, "tendon": _tendon, "pam": _pam, "erem": _erem}


def problems(robot: str) -> Iterator[tuple[str, Callable]]:
    """The warm-up problems of ``robot`` (a :data:`models.jit.ROBOTS` name)."""
    return PROBLEMS[robot]()


def warm_up(robot: str) -> list:
    """Solve every warm-up problem of ``robot`` in turn, each from the previous one's solution; returns them."""
    out, guess = [], None
    for _label, solve in problems(robot):
        guess = solve(guess)
        out.append(guess)
    return out
