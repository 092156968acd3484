"""The master-rig fixture of the simulated CANopen device tests (closed after each test)."""
from __future__ import annotations

import pytest

from firmware_sim.canopen.testing import MasterRig


@pytest.fixture
def make_rig():
    rigs = []

    def make(bench, seed: int = 0, **kwargs) -> MasterRig:
        rig = MasterRig(bench, seed=seed, **kwargs)
        rigs.append(rig)
        return rig

    yield make
    for rig in rigs:
        rig.close()
