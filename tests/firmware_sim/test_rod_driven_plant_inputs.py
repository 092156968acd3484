"""The rod-driven plant's model arguments against the model's own definitions: slider positions projected onto
Eq. (6) as ``check_displacements`` demands, and the clamp friction of the model's lock chain."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from firmware_sim.testing import EmbeddedRig
from models.rod_driven import check_displacements, sma_lock
from models.rod_driven.model import assemble
from protocol.bench_file import load_bench

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def plant():
    with EmbeddedRig(load_bench(ROOT / "benches" / "yang-sma.toml"), seed=1, stepping="event") as rig:
        yield rig.sim.plant


def test_projected_sliders_satisfy_eq_6_and_the_mismatch_is_what_was_removed(plant):
    robot = plant._robot()
    red = assemble(robot).redundancy
    sliders = [2e-3, -1e-3, -0.4e-3, 1e-3, -2e-3, 1.3e-3]
    d, mismatch = plant._projected_displacements(sliders)
    check_displacements(robot, d)                               # raises if Eq. (6) is broken
    for u in range(2):
        want = red[u, 0] * sliders[3 * u] + red[u, 1] * sliders[3 * u + 1]
        assert d[3 * u + 2] == want and mismatch[u] == sliders[3 * u + 2] - want
        assert d[3 * u: 3 * u + 2] == sliders[3 * u: 3 * u + 2]


def test_clamp_friction_follows_the_model_lock_chain_over_the_austenite_ramp(plant):
    robot = plant._robot()
    temps = np.linspace(20.0, 120.0, 41)
    got = [plant._clamp_friction([T, 20.0]) for T in temps]
    want = [sma_lock.clamp_friction_at_temperature_n(robot, T) for T in temps]
    np.testing.assert_allclose([g[0] for g in got], want, rtol=1e-12, atol=0)
    assert all(g[1] == 0.0 for g in got)                      # ambient: the thread is slack
    assert got[0][0] == 0.0 and got[-1][0] > 0.0
