"""``Firmware.next_wake`` against its definition with ``min``: the earliest of STATUS, HEARTBEAT, the
physics' wake and (OPERATIONAL) the watchdog deadline, for every order of those times, equal ones, infinities
and NaNs (``min`` keeps its first argument unless a later one is smaller)."""
from __future__ import annotations

import itertools
import math
from types import SimpleNamespace

from firmware_sim.base import BOOT_TIME_S, Firmware

BOOT, PREOP, OPERATIONAL = 0, 1, 2


def _definition(fw, t: float) -> float:
    if fw.state == BOOT:
        return fw.boot_t + BOOT_TIME_S
    due = fw.physics_wake(t)
    if due <= t:
        return due
    due = min(fw.next_status_t, fw.next_hb_t, due)
    if fw.state == OPERATIONAL:
        due = min(due, fw.last_host_t + fw.config["watchdog_timeout"])
    return due


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) == math.copysign(1, b))


def test_next_wake_is_the_earliest_due_time_as_min_gives_it():
    times = (1.0, 1.5, 2.0, 2.0, math.inf, -math.inf, math.nan, 0.5, -0.0, 0.0)
    checked = 0
    for state in (BOOT, PREOP, OPERATIONAL):
        for status, hb, physics, host in itertools.product(times, repeat=4):
            fw = SimpleNamespace(state=state, _boot_state=BOOT, _operational_state=OPERATIONAL, boot_t=0.25,
                                 next_status_t=status, next_hb_t=hb, last_host_t=host,
                                 config={"watchdog_timeout": 0.5}, physics_wake=lambda t, p=physics: p)
            got, want = Firmware.next_wake(fw, 1.0), _definition(fw, 1.0)
            assert _same(got, want), (state, status, hb, physics, host, got, want)
            checked += 1
    assert checked == 3 * len(times) ** 4
