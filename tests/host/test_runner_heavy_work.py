"""Heavy model work inside a step must not starve the bus: in real time it runs in a worker thread while the
loop keeps cycling (the devices' command watchdog is 0.1 s on the benches); on the simulated clock it runs
directly (no device time passes).  Found in HIL: the track_tip feedforward stalled the loop > 0.5 s."""
from __future__ import annotations

import threading
import time
from types import SimpleNamespace

import pytest

from host.run import Runner
from host.run.runner import _has_step
from protocol.clock import RealClock, SimClock

pytestmark = pytest.mark.realtime   # wall clock, processes or real sockets: run serially (see pyproject)


def _drive(gen):
    """Exhaust a step-style generator; return (its return value, number of yields)."""
    n = 0
    try:
        while True:
            next(gen)
            n += 1
    except StopIteration as stop:
        return stop.value, n


def _slow(seconds: float, value: str) -> tuple[str, str]:
    time.sleep(seconds)
    return value, threading.current_thread().name


def test_real_time_work_runs_in_a_worker_while_the_loop_keeps_yielding():
    fake = SimpleNamespace(clock=RealClock())
    (value, thread), yields = _drive(Runner.while_cycling(fake, _slow, 0.2, "done"))
    assert value == "done" and thread.startswith("vsbench-model")
    assert yields > 100          # the caller's loop ran on (each yield is a cycle: refresh, heartbeat, log)


def test_simulated_clock_work_runs_directly_without_yielding():
    fake = SimpleNamespace(clock=SimClock())
    (value, thread), yields = _drive(Runner.while_cycling(fake, _slow, 0.0, "done"))
    assert value == "done" and thread == threading.current_thread().name and yields == 0


def test_an_error_in_the_worker_reaches_the_step():
    def boom():
        raise RuntimeError("model inverse: unreachable")
    with pytest.raises(RuntimeError, match="unreachable"):
        _drive(Runner.while_cycling(SimpleNamespace(clock=RealClock()), boom))


def test_closing_the_step_mid_computation_does_not_wait_for_it():
    gen = Runner.while_cycling(SimpleNamespace(clock=RealClock()), _slow, 1.0, "late")
    next(gen)
    t = time.perf_counter()
    gen.close()                  # what an abort does to the running step
    assert time.perf_counter() - t < 0.2


def test_track_tip_found_at_any_depth():
    leaf = SimpleNamespace(type="track_tip", children=())
    sweep = SimpleNamespace(type="sweep", children=(SimpleNamespace(type="hold", children=()), leaf))
    assert _has_step([SimpleNamespace(type="move", children=()), sweep], "track_tip")
    assert not _has_step([SimpleNamespace(type="move", children=())], "track_tip")
