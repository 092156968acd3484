"""Acceptance over a real bus for the other benches: every configured device's heartbeat at its period
(within 10 %) and every frame decodable by cantools, seen by a plain python-can listener."""
from __future__ import annotations

import pytest
from test_sim_udp_acceptance import (
    test_independent_listener_sees_every_heartbeat_at_its_period_and_decodes_every_frame as check,
)

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)


@pytest.mark.parametrize("bench_name", ["isbister-endoscope", "twin-pivot", "pam-manipulator"])
def test_heartbeats_of_every_device_at_their_period(bench_name):
    check(bench_name)
