"""Device physics against closed forms and datasheet/paper numbers."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.testing import EmbeddedRig
from protocol.bench_file import load_bench

ROOT = Path(__file__).resolve().parents[2]


def rig_for(name, seed=0, solver=None):
    """The bench's embedded rig; ``solver`` overrides its ``[plant] solver`` (e.g. the stand-in's closed forms)."""
    if solver is None:
        return EmbeddedRig(load_bench(ROOT / "benches" / f"{name}.toml"), seed=seed)
    from protocol.bench_file import parse_bench
    from protocol.tomlfile import TomlFile

    text, n = re.subn(r'(?m)^solver = "\w+"', f'solver = "{solver}"',
                      (ROOT / "benches" / f"{name}.toml").read_text(), count=1)
    assert n == 1
    return EmbeddedRig(parse_bench(TomlFile.parse(text, f"{name}-{solver}.toml")), seed=seed)


def test_dc_motor_position_move_respects_the_velocity_limit_and_settles():
    with rig_for("twin-pivot") as rig:          # no load on the carriage while the cable is slack
        rig.start()
        vmax = rig.bench.device("cable1").params["max_velocity"]
        rig.command("motor", 0, mode=3, seq=1, current_setpoint=0.0)
        rig.run(0.01)
        rig.command("motor", 0, mode=1, seq=2, position_setpoint=-0.01)
        t0 = rig.clock.now()
        rig.run(1.5)
        st = rig.of("motor", "STATUS", 0, since=t0)
        assert max(abs(f.signals["velocity"]) for f in st) <= 1.08 * vmax      # limit + the loop's overshoot
        moving = [f for f in st if abs(f.signals["velocity"]) > 0.9 * vmax]
        assert moving                              # cruises at the limit (rate-limited profile)
        assert st[-1].signals["position"] == pytest.approx(-0.01, abs=1e-5)
        s2 = rig.last("motor", "STATUS2", 0)
        assert s2["at_target"] == 1 and s2["seq"] == 2 and s2["mode"] == 1
        arrival = next(f.timestamp for f in st if abs(f.signals["position"] + 0.01) < 5e-5)
        assert arrival - t0 == pytest.approx(0.01 / vmax, rel=0.15)


def test_stepper_linear_motor_step_size_and_rate_paper_001():
    with rig_for("sun-erem") as rig:
        rig.start()
        step = 0.003175e-3
        rig.command("motor", 0, mode=1, seq=1, position_setpoint=0.001)
        t0 = rig.clock.now()
        rig.run(1.5)
        st = rig.of("motor", "STATUS", 0, since=t0)
        steps = round(0.001 / step)
        assert st[-1].signals["position"] == pytest.approx(steps * step, abs=1e-7)
        cruise = [f.signals["velocity"] for f in st if 0.1 < f.timestamp - t0 < 0.9]
        assert cruise and all(v == pytest.approx(300 * step, abs=1e-5) for v in cruise)   # 1e-5 m/s wire step
        done = next(f.timestamp for f in st if abs(f.signals["position"] - steps * step) < step / 2)
        assert done - t0 == pytest.approx(steps / 300.0, abs=0.03)


def test_stepper_lead_screw_resolution_paper_002():
    with rig_for("isbister-endoscope") as rig:
        fw = rig.sim.devices["tendon1"]
        assert fw.model.step_m == pytest.approx(0.008 * 0.05625 / 360.0)       # 1.25 um/step
        rig.start()
        rig.command("motor", 0, mode=1, seq=1, position_setpoint=1.3e-5)
        rig.run(0.2)
        assert fw.steps == 10 and rig.last("motor", "STATUS", 0)["position"] == pytest.approx(1.25e-5, abs=1e-7)


def test_regulator_first_order_response_12_bit_setpoint_and_deadband():
    with rig_for("sun-erem") as rig:
        rig.start()
        fw = rig.sim.devices["reg1"]
        tau = fw.model.time_constant_s
        rig.command("regulator", 0, pressure_setpoint=100000.0, vent=0)
        rig.run(tau)
        assert fw.pressure_pa == pytest.approx(100000.0 * (1 - math.exp(-1)), rel=0.02)
        rig.run(1.0)
        lsb = 900000.0 / 4095
        sp = rig.last("regulator", "STATUS", 0)["pressure_setpoint"]
        assert sp == pytest.approx(round(100000.0 / lsb) * lsb, abs=20.0)      # 12-bit, 20 Pa wire step
        assert abs(fw.pressure_pa - sp) <= fw.model.deadband_pa
        assert rig.last("regulator", "STATUS", 0)["at_setpoint"] == 1


def test_lock_servo_travel_time_and_locked_flag():
    with rig_for("sun-erem") as rig:
        rig.start()
        rig.command("lock", 0, lock=1)
        t0 = rig.clock.now()
        rig.run(0.4)
        st = rig.of("lock", "STATUS", 0, since=t0)
        locked_at = next(f.timestamp for f in st if f.signals["locked"] == 1)
        travel = 1.5708 / 10.47
        assert locked_at - t0 == pytest.approx(travel, abs=0.03)
        assert any(f.signals["moving"] == 1 for f in st) and st[-1].signals["moving"] == 0


def test_tracker_noise_matches_the_configured_accuracy():
    with rig_for("yang-sma", seed=5) as rig:
        rig.run(4.0)
        xs = np.array([f.signals["x"] for f in rig.of("tracker", "STATUS", 0) if f.signals["marker"] == 0])
        assert len(xs) > 150
        assert np.std(xs) == pytest.approx(0.0014, rel=0.15)
        assert np.mean(xs) == pytest.approx(rig.sim.devices["tracker"].markers_true[0][0], abs=0.0005)


def test_loadcell_reads_the_plant_force_after_tare_offset():
    with rig_for("isbister-endoscope", seed=3) as rig:
        rig.start()
        at_tare = rig.sim.devices["lc2"].true_force_n      # the model rod's weight already loads the top tendon
        rig.config("loadcell", 1, "TARE", "", seq=1)
        rig.run(0.2)
        rig.command("motor", 1, mode=1, seq=1, position_setpoint=0.002)
        rig.command("motor", 3, mode=1, seq=1, position_setpoint=-0.004)     # antagonist slack
        rig.run(1.0)
        true = rig.sim.devices["lc2"].true_force_n
        assert true - at_tare > 0.5
        readings = [f.signals["force"] for f in rig.of("loadcell", "STATUS", 1, since=rig.clock.now() - 0.3)]
        assert np.mean(readings) == pytest.approx(true - at_tare, abs=0.01)
        assert np.std(readings) < 5 * 40 * 1.1696e-6 + 1e-6


def test_tendon_plant_single_tendon_closed_form():
    with rig_for("isbister-endoscope") as rig:
        p = rig.sim.plant
        x = 0.0004
        T, u, _ = p.tensions(np.array([0.0, x, -0.01, -0.01]))
        g = p.length_m * p.offset_m * p.k_tendon / p.EI
        theta = g * x / (1 + g * p.offset_m)
        assert u == pytest.approx(theta * p.C[1], rel=1e-9, abs=1e-12)      # bent towards tendon 2
        assert T[1] == pytest.approx(p.k_tendon * (x - p.offset_m * theta), rel=1e-9)
        assert T[1] * p.length_m * p.offset_m / p.EI == pytest.approx(theta, rel=1e-9)   # moment = EI kappa
        assert T[0] == 0.0 and T[2] == 0.0 and T[3] == 0.0


def test_rod_driven_plant_bends_module_one_by_the_constraint_and_tip_load_deflects():
    with rig_for("yang-sma") as rig:
        p = rig.sim.plant
        p.solver = "standin"
        theta, phi, r, L = 0.3, 0.4, p.rod_radius_m, p.module_length_m
        d1 = -r * theta * np.cos(p.omega[0] - phi)
        d2 = -r * theta * np.cos(p.omega[1] - phi)         # module-2 rods follow module 1: module 2 straight
        sol = p.solve(np.concatenate([d1, d2, [20.0, 20.0, 0.0, 0.0]]), np.zeros(3), None)
        rho = L / theta
        end1 = np.array([rho * (1 - math.cos(theta)) * math.cos(phi), rho * (1 - math.cos(theta)) * math.sin(phi),
                         rho * math.sin(theta)])
        tangent = np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])
        assert sol.internal["module_end_m"] == pytest.approx(end1, abs=1e-9)
        assert sol.tip_position == pytest.approx(end1 + L * tangent, abs=1e-9)
        loaded = p.solve(np.concatenate([d1, d2, [20.0, 20.0, 0.0, 0.0]]), np.array([0.5, 0.0, 0.0]), None)
        assert loaded.tip_position[0] - sol.tip_position[0] == pytest.approx(0.5 / p.tip_stiffness0, rel=1e-9)
        locked = p.solve(np.concatenate([d1, d2, [90.0, 90.0, 0.0, 0.0]]), np.array([0.5, 0.0, 0.0]), None)
        assert locked.tip_position[0] - sol.tip_position[0] == pytest.approx(
            0.5 / (p.tip_stiffness0 * p.lock_ratio), rel=1e-9)


def test_erem_lock_clamps_length_to_the_carriage():
    with rig_for("sun-erem", solver="standin") as rig:
        rig.start()
        for node in (0, 1, 2):
            rig.command("regulator", node, pressure_setpoint=100000.0, vent=0)
        rig.run(1.0)
        p = rig.sim.plant
        free = p.free_length(rig.sim.devices["reg1"].pressure_pa)
        assert p.lengths[0] == pytest.approx(free, rel=1e-6)
        v = rig.last("daq", "STATUS", 0)["ai0"]
        assert v == pytest.approx(free * p.pot_v_per_m, abs=0.01)
        rig.command("lock", 0, lock=1)
        rig.run(0.3)
        l_lock = p.lengths[0]
        rig.command("motor", 0, mode=1, seq=1, position_setpoint=0.0005)
        rig.command("regulator", 0, pressure_setpoint=150000.0, vent=0)
        rig.run(2.5)
        x = rig.sim.devices["linear1"].x
        assert x == pytest.approx(round(0.0005 / 3.175e-6) * 3.175e-6, abs=1e-9)
        assert p.lengths[0] == pytest.approx(l_lock + x, abs=2e-5)    # pressure no longer changes the length
        assert rig.sim.devices["linear1"].external_force_n > 0         # the inflated muscle pushes the carriage


def test_pam_plant_bends_towards_the_pressurised_contractile_muscle():
    with rig_for("pam-manipulator") as rig:
        rig.start()
        for node, p in ((0, 13000.0), (1, 70000.0), (2, 15000.0), (3, 15000.0)):
            rig.command("regulator", node, pressure_setpoint=p, vent=0)
        rig.run(3.0)
        tip = rig.sim.plant.truth()["tip_position"]
        assert tip[0] > 0.2 and abs(tip[1]) < 1e-3          # c1 sits at 0 deg: the arm bends towards +x
        ai0 = rig.last("daq", "STATUS", 0)["ai0"]
        assert ai0 > rig.last("daq", "STATUS", 0)["ai1"]    # PAM I contracts most


def test_rod_driven_model_plant_feeds_the_load_cells_and_tracker_from_models_rod_driven():
    from models.rod_driven import RodDrivenInputs, preset, solve

    with rig_for("yang-sma") as rig:
        assert rig.sim.plant.solver == "model"
        rig.start()
        D = (4e-3, -2e-3, -2e-3, 2e-3, -4e-3, 2e-3)          # a paper-000 style configuration (Eq. 6 holds)
        for node, d in enumerate(D):
            rig.command("motor", node, mode=1, seq=1, position_setpoint=d)
        rig.run(1.5)
        x = [rig.sim.devices[n].x for n in ("rod11", "rod12", "rod13", "rod21", "rod22", "rod23")]
        assert x == pytest.approx(D, abs=2e-6)
        ref = solve(preset("yang-sma"), RodDrivenInputs(displacements_m=tuple(x), lock_friction_n=(0.0, 0.0)))
        truth = rig.sim.plant.truth()
        assert truth["tip_position"] == pytest.approx(ref.tip_position, abs=1e-4)   # within the Newton tolerance
        forces = np.asarray(ref.internal["rod_forces_n"]).reshape(6)
        assert [rig.sim.devices[f"lc{m}{j}"].true_force_n for m in (1, 2) for j in (1, 2, 3)] == pytest.approx(
            forces, abs=0.05)
        assert rig.sim.devices["tracker"].markers_true[0] == pytest.approx(truth["tip_position"], abs=1e-12)
        assert rig.sim.plant.model_failures == 0


def test_pam_model_plant_option_uses_models_pam():
    from models.pam.manipulator import PamInputs, solve
    from models.pam.presets import pam_manipulator

    with rig_for("pam-manipulator") as rig:
        p = rig.sim.plant
        p.solver = "model"
        sol = p.solve(np.array([13e3, 70e3, 15e3, 15e3]), np.zeros(3), None)
        ref = solve(pam_manipulator(), PamInputs((13e3, 70e3, 15e3, 15e3)))
        assert sol.converged and sol.tip_position == pytest.approx(ref.tip_position, abs=1e-9)
        assert sol.internal["muscle_length_m"] == pytest.approx(np.asarray(ref.internal["muscle_lengths_m"]))


def test_tendon_model_plant_option_closes_the_tendon_spring_coupling_on_models_tendon():
    from models.tendon import preset, solve_tendon
    from protocol.bench_file import parse_bench
    from protocol.tomlfile import TomlFile

    text = (ROOT / "benches" / "isbister-endoscope.toml").read_text().replace(
        'solver = "standin"', 'solver = "model"', 1)
    with EmbeddedRig(parse_bench(TomlFile.parse(text, "isbister-model.toml"))) as rig:
        p = rig.sim.plant
        x = np.array([-0.002, 0.0015, -0.002, -0.002])       # tendon 2 drawn 1.5 mm, the others slack
        sol = p.solve(x, np.zeros(3), None)
        T = sol.internal["tension_n"]
        assert T[1] > 0.3 and T[0] == T[2] == T[3] == 0.0
        delta = np.asarray(sol.internal["tendon_displacements_m"])
        assert T[1] == pytest.approx(p.k_tendon * (x[1] - delta[1]), abs=2e-4)      # the spring closes
        ref = solve_tendon(preset("isbister-endoscope"), T)
        assert sol.tip_position == pytest.approx(ref.tip_position, abs=1e-6)
        assert sol.tip_position[0] > ref.shape[0][0] + 0.005                       # T2 lifts the tip (+x)


def test_erem_model_plant_option_locks_at_the_model_length():
    from models.erem.arm import EremInputs, solve
    from models.erem.presets import sun_erem

    with rig_for("sun-erem") as rig:
        p = rig.sim.plant
        p.solver = "model"
        free = p.solve(np.array([100e3, 100e3, 100e3, 0, 0, 0, 0, 0, 0]), np.zeros(3), None)
        ref = solve(sun_erem(), EremInputs((100e3, 100e3, 100e3)))
        assert free.tip_position == pytest.approx(ref.tip_position, abs=1e-9)
        l0 = free.internal["erem_length_m"][0]
        # lock eREM 1 at this state, then move its carriage 0.5 mm: the length follows the carriage
        locked = p.solve(np.array([100e3, 100e3, 100e3, 0.0, 0, 0, 1, 0, 0]), np.zeros(3), free)
        moved = p.solve(np.array([100e3, 100e3, 100e3, 0.0005, 0, 0, 1, 0, 0]), np.zeros(3), locked)
        assert locked.internal["erem_length_m"][0] == pytest.approx(l0, abs=2e-5)
        # the model's lock and the end cap shared with the other two eREMs are compliant: part of the travel
        assert 0.2 * 5e-4 < moved.internal["erem_length_m"][0] - l0 <= 5e-4 + 2e-5
        # more pressure: the locked eREM (rod clamped) extends less than an unlocked one would
        inflated = p.solve(np.array([150e3, 100e3, 100e3, 0.0005, 0, 0, 1, 0, 0]), np.zeros(3), moved)
        unlocked = solve(sun_erem(), EremInputs((150e3, 100e3, 100e3)))
        assert (inflated.internal["erem_length_m"][0] - moved.internal["erem_length_m"][0]
                < 0.8 * (unlocked.internal["erem_lengths_m"][0] - l0))
        assert inflated.internal["rod_force_n"][0] > 0 and inflated.internal["rod_force_n"][1] == 0.0
