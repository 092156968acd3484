"""Every bench's plant runs its robot's statics model by default (models/, uniform ``solve``): what the
devices report (tracker markers, load-cell forces, DAQ voltages) agrees with a direct solve of the model
at the same inputs, and a tip load moves the tip as the model predicts.

Tolerances: the plant warm-starts and re-solves only when inputs move, a direct solve starts cold, so
tips agree within the models' Newton tolerances (<= 1e-6 m; rod_driven 1e-4 m as in its own plant
test); the reported tracker frames add the configured noise (mean of N frames within 5 sigma / sqrt N
+ the 0.1 mm wire quantum); load-cell frames carry 24-bit ADC noise (mean within 0.02 N).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from firmware_sim.testing import EmbeddedRig
from protocol.bench_file import load_bench

ROOT = Path(__file__).resolve().parents[2]


def rig_for(name, seed=0):
    return EmbeddedRig(load_bench(ROOT / "benches" / f"{name}.toml"), seed=seed)


def reported_tip(rig, window_s=0.5):
    """Mean tracker marker-0 position over the last ``window_s`` and its tolerance (5 sigma / sqrt N + wire quantum)."""
    fr = [f for f in rig.of("tracker", "STATUS", 0, since=rig.clock.now() - window_s) if f.signals["marker"] == 0]
    xyz = np.array([[f.signals["x"], f.signals["y"], f.signals["z"]] for f in fr])
    noise = rig.sim.devices["tracker"].model.noise_m
    return xyz.mean(axis=0), 5 * noise / np.sqrt(len(xyz)) + 1e-4


def test_every_bench_plant_uses_its_model_by_default():
    expect = {"yang-sma": "models.rod_driven", "sun-erem": "models.erem", "isbister-endoscope": "models.tendon",
              "twin-pivot": "models.twin_pivot", "pam-manipulator": "models.pam"}
    for name, model in expect.items():
        with rig_for(name) as rig:
            p = rig.sim.plant
            assert p.solver == "model", name
            assert p.solution.message.startswith(model), (name, p.solution.message)
            assert p.solution.converged and p.model_failures == 0, name


def test_pam_plant_reports_the_model_tip_muscles_and_load():
    from models.pam.manipulator import PamInputs, solve
    from models.pam.presets import PRESETS

    with rig_for("pam-manipulator", seed=1) as rig:
        p = rig.sim.plant
        rig.start()
        for node, pa in ((0, 10000.0), (1, 45000.0), (2, 15000.0), (3, 15000.0)):
            rig.command("regulator", node, pressure_setpoint=pa, vent=0)
        rig.run(3.0)
        robot = PRESETS[p.model_preset]()
        pressures = tuple(float(r.pressure_pa) for r in p.regs)
        ref = solve(robot, PamInputs(pressures))
        truth = p.truth()
        assert truth["tip_position"] == pytest.approx(ref.tip_position, abs=1e-6)
        assert np.linalg.norm(ref.tip_position[[0, 1]]) > 0.1              # bent well away from the axis
        mean, tol = reported_tip(rig)
        assert mean == pytest.approx(ref.tip_position, abs=tol)
        contraction = robot.contractile.rest_length_m - np.asarray(ref.internal["muscle_lengths_m"])[1:]
        ai = rig.last("daq", "STATUS", 0)
        assert [ai["ai0"], ai["ai1"], ai["ai2"]] == pytest.approx(contraction * p.disp_v_per_m, abs=0.02)
        # 1 kg hung at the tip: +z is down in the model's base frame
        p.set_external_load((0.0, 0.0, 9.81))
        rig.run(1.0)
        loaded = solve(robot, PamInputs(tuple(float(r.pressure_pa) for r in p.regs), (0.0, 0.0, 9.81)))
        moved = p.truth()["tip_position"] - truth["tip_position"]
        assert moved == pytest.approx(loaded.tip_position - ref.tip_position, abs=2e-6)
        assert moved[2] > 0.05                                             # the weight pulls the tip down


def test_erem_plant_reports_the_model_lengths_tip_and_load():
    from models.erem.arm import EremInputs, solve
    from models.erem.presets import sun_erem

    with rig_for("sun-erem", seed=2) as rig:
        p = rig.sim.plant
        rig.start()
        for node, pa in ((0, 150000.0), (1, 50000.0), (2, 50000.0)):
            rig.command("regulator", node, pressure_setpoint=pa, vent=0)
        rig.run(3.0)
        pressures = tuple(float(r.pressure_pa) for r in p.regs)
        ref = solve(sun_erem(), EremInputs(pressures))
        truth = p.truth()
        assert truth["tip_position"] == pytest.approx(ref.tip_position, abs=1e-6)
        lengths = np.asarray(ref.internal["erem_lengths_m"])
        assert lengths[0] - lengths[1] > 0.005                             # eREM 1 inflated more: longer
        ai = rig.last("daq", "STATUS", 0)
        assert [ai["ai0"], ai["ai1"], ai["ai2"]] == pytest.approx(lengths * p.pot_v_per_m, abs=0.01)
        mean, tol = reported_tip(rig)
        assert mean == pytest.approx(ref.tip_position, abs=tol)
        p.set_external_load((2.5, 0.0, 0.0))                               # Table 4's F_e
        rig.run(1.0)
        loaded = solve(sun_erem(), EremInputs(tuple(float(r.pressure_pa) for r in p.regs), tip_force_n=(2.5, 0, 0)))
        moved = p.truth()["tip_position"] - truth["tip_position"]
        assert moved == pytest.approx(loaded.tip_position - ref.tip_position, abs=2e-6)
        assert moved[0] > 0.02


def _tension_plant_check(name, direct, tension_role, drawn, slack_nodes):
    """Draw one tendon/cable in, hold the others at home; compare tensions, tip and a tip load with ``direct``."""
    with rig_for(name, seed=3) as rig:
        p = rig.sim.plant
        rig.start()
        i = drawn[0]
        cell = next(fw for fw in rig.sim.devices.values() if fw.role == tension_role)
        at_tare = cell.true_force_n
        rig.config("loadcell", i, "TARE", "", seq=1)
        rig.run(0.2)
        rig.command("motor", drawn[0], mode=1, seq=1, position_setpoint=drawn[1])
        for node in slack_nodes:
            rig.command("motor", node, mode=1, seq=1, position_setpoint=-0.002)
        rig.run(2.0)
        T = np.asarray(p.solution.internal["tension_n"], float)
        assert T[i] > 0.5 and cell.true_force_n == T[i]
        delta = np.asarray(p.solution.internal.get("tendon_displacements_m",
                                                   -np.asarray(p.solution.internal.get("cable_displacement_m", 0.0))))
        x = np.asarray(p._inputs[:len(p.motors)])                         # carriages at the last re-solve
        assert x == pytest.approx([m.x for m in p.motors], abs=p.change_tolerance)
        closed = p.k_tendon * np.maximum(0.0, x - p.slack_m - delta)
        assert T == pytest.approx(closed, abs=1e-3)                        # the tendon springs close
        ref = direct(T, (0.0, 0.0, 0.0))
        truth = p.truth()
        assert truth["tip_position"] == pytest.approx(ref.tip_position, abs=1e-6)
        forces = [f.signals["force"] for f in rig.of("loadcell", "STATUS", i, since=rig.clock.now() - 0.5)]
        assert np.mean(forces) == pytest.approx(T[i] - at_tare, abs=0.02)   # tared at home
        mean, tol = reported_tip(rig)
        assert mean == pytest.approx(ref.tip_position, abs=tol)
        load = (0.0, -0.1, 0.0)
        p.set_external_load(load)
        rig.run(1.0)
        T2 = np.asarray(p.solution.internal["tension_n"], float)
        loaded = direct(T2, load)
        moved = p.truth()["tip_position"] - truth["tip_position"]
        assert moved == pytest.approx(loaded.tip_position - ref.tip_position, abs=2e-6)
        assert np.linalg.norm(moved) > 1e-4
        return T, ref


def test_tendon_plant_reports_the_model_tensions_tip_and_load():
    from models.tendon import preset, solve_tendon

    robot = preset("isbister-endoscope")
    T, ref = _tension_plant_check("isbister-endoscope", lambda T, f: solve_tendon(robot, T, f),
                                  tension_role="tension:2", drawn=(1, 0.0015), slack_nodes=(0, 2, 3))
    assert ref.tip_position[0] > 0.003                                     # T2 on top lifts the tip (+x)


def test_twin_pivot_plant_reports_the_model_tensions_tip_and_load():
    from models.twin_pivot import TwinPivotInputs, preset, solve

    with rig_for("twin-pivot") as rig:
        p = rig.sim.plant
        robot, friction = preset(p.model_preset), p.model_friction
    assert robot.cables == 3
    T, ref = _tension_plant_check(
        "twin-pivot", lambda T, f: solve(robot, TwinPivotInputs(tensions_n=tuple(T), tip_force_n=f, friction=friction)),
        tension_role="cabletension:1", drawn=(0, 0.004), slack_nodes=(1, 2))
    straight = solve(robot, TwinPivotInputs(tensions_n=(0.0, 0.0, 0.0), friction=friction))
    assert ref.tip_position[1] > straight.tip_position[1] + 0.005        # cable 1 (hole at +y) pulls the tip to +y


def test_rod_driven_plant_tip_load_moves_the_tip_as_the_model_predicts():
    from models.rod_driven import RodDrivenInputs, preset, solve

    with rig_for("yang-sma", seed=4) as rig:
        p = rig.sim.plant
        rig.start()
        D = (4e-3, -2e-3, -2e-3, 2e-3, -4e-3, 2e-3)
        for node, d in enumerate(D):
            rig.command("motor", node, mode=1, seq=1, position_setpoint=d)
        rig.run(1.5)
        before = p.truth()["tip_position"]
        mean, tol = reported_tip(rig)
        assert mean == pytest.approx(before, abs=tol)
        p.set_external_load((-1.0, 0.0, 0.0))
        rig.run(1.0)
        x = tuple(rig.sim.devices[n].x for n in ("rod11", "rod12", "rod13", "rod21", "rod22", "rod23"))
        robot = preset("yang-sma")
        free = solve(robot, RodDrivenInputs(displacements_m=x, lock_friction_n=(0.0, 0.0)))
        loaded = solve(
            robot, RodDrivenInputs(displacements_m=x, tip_force_n=(-1.0, 0.0, 0.0), lock_friction_n=(0.0, 0.0))
        )
        moved = p.truth()["tip_position"] - before
        assert moved == pytest.approx(loaded.tip_position - free.tip_position, abs=1e-4)
        assert moved[0] < -1e-3
        forces = np.asarray(loaded.internal["rod_forces_n"]).reshape(6)
        assert [rig.sim.devices[f"lc{m}{j}"].true_force_n for m in (1, 2) for j in (1, 2, 3)] == pytest.approx(
            forces, abs=0.05)
