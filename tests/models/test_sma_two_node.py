"""The two-node SMA thermal model (models.sma_thermal.TwoNodeSmaThermal) and its yang-sma preset:
the exact update against an independent ODE integration, Eq. 19 at steady state, paper 000 §5.5's times
(fitted: in-sample), one parameter object shared by the simulator's drivers, the rod-driven plant and the
lock chain, and ``vsbench solve sma-thermal``."""
from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import pytest
from scipy.integrate import solve_ivp

from models.rod_driven import sma_lock
from models.rod_driven.presets import yang_sma
from models.sma_thermal import (
    PRESETS,
    YANG_SMA_STEADY_H_W_M2K,
    YANG_SMA_THERMAL,
    SmaThermalParams,
    TwoNodeSmaThermal,
    current_for_temperature_a,
    steady_temperature_c,
)
from models.sma_thermal_fit import times

ROOT = Path(__file__).resolve().parents[2]


def test_exact_update_matches_an_independent_integration_of_the_odes():
    p = TwoNodeSmaThermal(wire_capacity_j_k=0.05, body_capacity_j_k=3.0, wire_body_w_k=0.06, body_ambient_w_k=0.3)
    cw, cb, gw, gb, t0 = 0.05, 3.0, 0.06, 0.3, p.ambient_c

    def rhs(_t, x, current):
        tw, tb = x
        return [(current ** 2 * p.resistance_ohm - gw * (tw - tb)) / cw, (gw * (tw - tb) - gb * (tb - t0)) / cb]

    sol = solve_ivp(rhs, (0, 40), [t0, t0], args=(1.5,), rtol=1e-10, atol=1e-10, dense_output=True)
    state = (t0, t0)
    for k in range(1, 401):                         # 400 ZOH steps of 0.1 s
        state = p.step_c(state, 1.5, 0.1)
        want = sol.sol(0.1 * k)
        assert state[0] == pytest.approx(want[0], abs=1e-6) and state[1] == pytest.approx(want[1], abs=1e-6)
    cool = solve_ivp(rhs, (0, 30), list(state), args=(0.0,), rtol=1e-10, atol=1e-10)
    assert p.response_c(state, 0.0, 30.0)[0] == pytest.approx(cool.y[0, -1], abs=1e-6)
    # steady state: Eq. (19) with the series conductance
    g = 1 / (1 / gw + 1 / gb)
    assert p.steady_state_c(1.5)[0] == pytest.approx(t0 + 1.5 ** 2 / g)
    assert steady_temperature_c(p, 1.5) == pytest.approx(t0 + 1.5 ** 2 / g)
    assert current_for_temperature_a(p, t0 + 1.5 ** 2 / g) == pytest.approx(1.5)
    assert p.time_to_wire_c((t0, t0), 1.5, 60.0) == pytest.approx(
        next(t for t in (i * 1e-3 for i in range(100000)) if sol.sol(t)[0] >= 60.0), abs=2e-3)


def test_yang_sma_preset_meets_paper_000_times_and_keeps_the_calibrated_statics():
    robot = yang_sma()
    t = times(robot, robot.sma_thermal, 2.0)
    # fitted to these two (in-sample): 1-2 s to the transition at 2 A, 22-29 s to cool and unload
    assert 1.0 <= t.time_to_transition_s <= 2.0
    assert 22.0 <= t.time_to_unlock_s <= 29.0
    # not fitted: the lock chain's friction reaches 90 % of its steady 2 A value "within 5-6 s"
    assert t.time_to_stiffness_90_s <= 6.0
    # the steady temperature, hence every calibrated stiffness, is that of the one-node calibration
    one_node = SmaThermalParams(h_w_m2k=YANG_SMA_STEADY_H_W_M2K)
    for current in (0.5, 1.0, 2.0):
        assert sma_lock.temperature_c(robot, current) == pytest.approx(steady_temperature_c(one_node, current),
                                                                       rel=1e-6)
    assert sma_lock.temperature_c(robot, 2.0) == pytest.approx(108.0, abs=0.1)   # docs/validation/yang-sma.md


def test_one_parameter_object_for_simulator_plant_and_lock_chain():
    pytest.importorskip("firmware_sim.simulator")
    import can

    from firmware_sim.simulator import Simulator
    from protocol.bench_file import load_bench
    from protocol.clock import SimClock

    bench = load_bench(ROOT / "benches" / "yang-sma.toml")
    bus = can.Bus(interface="virtual", channel="sma-two-node-identity")
    try:
        sim = Simulator(bench, bus, SimClock(), seed=0)
        drivers = [fw for fw in sim.devices.values() if fw.device_class == "sma"]
        assert len(drivers) == 2
        for fw in drivers:
            assert fw.model.thermal is YANG_SMA_THERMAL
        assert sim.plant._robot().sma_thermal is YANG_SMA_THERMAL
        assert yang_sma().sma_thermal is YANG_SMA_THERMAL is PRESETS["yang-sma"]
    finally:
        bus.shutdown()


def test_the_simulated_driver_follows_the_two_node_response(virtual_channel):
    pytest.importorskip("firmware_sim.simulator")
    from firmware_sim.testing import EmbeddedRig
    from protocol.bench_file import parse_bench
    from protocol.tomlfile import TomlFile

    text = ('[bench]\nname = "sma-two-node"\nrobot = "none"\n[[devices]]\nname = "sma1"\nclass = "sma"\n'
            'node = 0\nrole = "sma:1"\nstatus_period_s = 0.02\n[devices.params]\novertemp_limit = 300.0\n'
            '[devices.model]\nthermal_preset = "yang-sma"\n')
    bench = parse_bench(TomlFile.parse(text, "sma-two-node.toml"))
    p = YANG_SMA_THERMAL
    with EmbeddedRig(bench, channel=virtual_channel, seed=1, tick_s=0.01) as rig:
        rig.start()
        t_on = rig.clock.now()
        rig.command("sma", 0, current_setpoint=2.0, enable=1)
        rig.run(4.0)
        samples = rig.of("sma", "STATUS", 0, since=t_on + 0.05)
        assert len(samples) > 150
        for f in samples:
            want = p.response_c((p.ambient_c, p.ambient_c), 2.0, f.timestamp - t_on)[0]
            assert f.signals["temperature"] == pytest.approx(want, abs=0.02 * (want - p.ambient_c) + 0.05)
        assert samples[-1].signals["temperature"] > p.transition_c       # past 80 degC within 4 s at 2 A


def test_bad_thermal_preset_is_refused_with_file_and_line():
    from firmware_sim.params import Table
    from firmware_sim.sma import SmaDriverModel
    from protocol.tomlfile import FileError, TomlFile

    doc = TomlFile.parse('[model]\nthermal_preset = "nope"\n', "b.toml")
    with pytest.raises(FileError) as info:
        SmaDriverModel.parse(Table(doc, ("model",), doc.data["model"]))
    assert "b.toml:2" in str(info.value) and "'nope' is not one of yang-sma" in str(info.value)
    doc = TomlFile.parse('[model]\nthermal_preset = "yang-sma"\nh_w_m2k = 7.0\n', "b.toml")
    with pytest.raises(FileError) as info:
        SmaDriverModel.parse(Table(doc, ("model",), doc.data["model"]))
    assert "b.toml:3" in str(info.value) and "not with thermal_preset" in str(info.value)


def test_cli_prints_the_times_and_the_trace(capsys):
    from host.cli.main import main

    assert main(["solve", "sma-thermal", "--preset", "yang-sma", "--current", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert 1.0 <= out["time_to_transition_s"] <= 2.0 and 22.0 <= out["time_to_unlock_s"] <= 29.0
    assert out["transition_temperature_c"] == 80.0
    heat, cool = out["trace"]["heating"], out["trace"]["cooling_from_steady"]
    assert out["trace"]["columns"] == ["t_s", "wire_c", "body_c"]
    assert heat[0] == [0.0, 20.0, 20.0] and all(b[1] >= a[1] for a, b in itertools.pairwise(heat))
    crossing = next(r[0] for r in heat if r[1] >= 80.0)
    assert crossing == pytest.approx(out["time_to_transition_s"], abs=0.1)
    below = next(r[0] for r in cool if r[1] <= out["unlock_temperature_c"])
    assert below == pytest.approx(out["time_to_unlock_s"], abs=0.1)
    assert out["parameters"]["wire_capacity_j_k"] == YANG_SMA_THERMAL.wire_capacity_j_k
    assert main(["solve", "sma-thermal", "--current", "-1"]) == 2
    assert "--current -1" in capsys.readouterr().err
    assert main(["solve", "sma-thermal", "--preset", "yang-sma-table2"]) == 2
    assert main(["solve", "sma-thermal", "--preset", "nope"]) == 2
    assert math.isfinite(out["steady_body_c"])
