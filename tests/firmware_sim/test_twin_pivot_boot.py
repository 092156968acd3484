"""The twin-pivot plant reaches its boot equilibrium in few model solves: its coupling Jacobian for the boot-up
update is the joints' linear compliance (no model solve), close to a finite difference of the full model, the
equilibrium it boots into is the model's own (checked by solving the model directly at the plant's tensions),
and from the next update on it iterates with that finite difference, as before."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import models.twin_pivot
from firmware_sim.plant.tendon import straight_compliance
from firmware_sim.testing import EmbeddedRig
from models.twin_pivot import TwinPivotInputs, preset
from protocol.bench_file import load_bench

ROOT = Path(__file__).resolve().parents[2]


def _delta(robot, tensions, friction):
    """Cable displacements drawn in (m) of one direct model solve from the straight state."""
    sol = models.twin_pivot.solve(robot, TwinPivotInputs(tensions_n=tuple(float(t) for t in tensions),
                                                          friction=friction))
    assert sol.converged
    return -np.asarray(sol.internal["cable_displacement_m"], float)


def _finite_difference(robot, friction):
    """d(delta)/dT of the model by 1 N steps from 0.5 N on every cable (the plant's model Jacobian)."""
    base = np.full(robot.cables, 0.5)
    d0 = _delta(robot, base, friction)
    return np.column_stack([_delta(robot, base + np.eye(robot.cables)[j], friction) - d0 for j in range(robot.cables)])


def test_the_compliance_estimate_is_close_to_a_finite_difference_of_the_model():
    robot = preset("twin-pivot-one-section")
    J = straight_compliance(robot)
    fd = _finite_difference(robot, "loading")
    assert J == pytest.approx(J.T)                                     # a compliance: symmetric
    assert np.linalg.norm(J - fd) / np.linalg.norm(fd) < 0.15
    assert np.sign(J) == pytest.approx(np.sign(fd))                    # drawing one cable pays out the others
    two = straight_compliance(preset("twin-pivot"))                   # two sections: 6 cables, the distal ones
    assert two.shape == (6, 6) and np.all(np.diag(two) > 0)            # span all 40 joints, the proximal 20
    assert two[3, 3] > two[0, 0]


def test_the_plant_boots_into_the_models_equilibrium_in_few_solves(monkeypatch):
    solves = [0]
    real = models.twin_pivot.solve

    def counted(*args, **kwargs):
        solves[0] += 1
        return real(*args, **kwargs)
    monkeypatch.setattr(models.twin_pivot, "solve", counted)
    bench = load_bench(ROOT / "benches" / "twin-pivot.toml")
    with EmbeddedRig(bench, seed=0) as rig:
        p = rig.sim.plant
        assert solves[0] <= 6                    # before the boot-up heartbeats (10 with a finite-difference J)
        assert p.settled and p.solution.converged
        T = np.asarray(p.solution.internal["tension_n"], float)
        x = np.array([fw.x for fw in p.motors])
        tip = np.array(p.solution.tip_position)
        robot, friction, k = p._robot, p.model_friction, p.k_tendon
        assert np.array_equal(p._J, straight_compliance(robot))
        rig.start()
        rig.command("motor", 0, mode=1, seq=1, position_setpoint=0.002)
        rig.run(0.3)
        later = p._J.copy()
    monkeypatch.setattr(models.twin_pivot, "solve", real)
    assert later == pytest.approx(_finite_difference(robot, friction), rel=1e-9, abs=1e-12)   # once moving
    # independent of the plant's iteration: the spring law closes on the model's displacements at these tensions
    assert T[1] > 1.0 and T[2] > 1.0             # gravity sags the tip: cables 2 and 3 come taut at rest
    target = k * np.maximum(0.0, x - p.slack_m - _delta(robot, T, friction))
    assert T == pytest.approx(target, abs=1e-4)
    direct = real(robot, TwinPivotInputs(tensions_n=tuple(T), friction=friction))
    assert tip == pytest.approx(direct.tip_position, abs=1e-9)
