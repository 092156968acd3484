"""What a running step sees (``StepContext``): the bench and its device proxies by role, the injected clock,
the operator, the run's event log and directory, the background loops steps start and stop (tension PID,
SMA schedule and heating monitors, stepped every cycle by the runner and stopped by its safe stop), the
records the summary is built from, and the waits a step's generator is made of.
"""
from __future__ import annotations

from host.run.loops import DEFAULT_TENSION_SIGN, SmaBoostLoop, TensionLoop
from host.run.sma_monitor import SmaMonitor
from host.run.summary import Records
from host.run.supervision import RunAborted


def while_cycling(clock, fn, *args):
    """``fn(*args)`` without starving the bus (use with ``yield from``).  In real time it runs in a worker
    thread while the loop keeps cycling (command refresh inside the devices' watchdog, heartbeats, logging);
    on the simulated clock it runs directly, since no device time passes meanwhile."""
    if not clock.is_real_time:
        return fn(*args)
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="vsbench-model")
    try:
        future = pool.submit(fn, *args)
        while not future.done():
            yield
        return future.result()
    finally:
        pool.shutdown(wait=False, cancel_futures=True)   # an abort must not wait for the computation


class StepContext:
    """The run as a step sees it.  ``event(kind, **detail)`` writes events.jsonl; ``run_steps(steps,
    bindings)`` runs a nested body (a generator); ``state(key, factory)`` keeps a step family's own per-run
    state (the SMA heatings not yet released, the PAM base pressures, the tip model)."""

    def __init__(self, bench, node, operator, rundir, event, run_steps) -> None:
        self.bench, self.node, self.operator, self.rundir = bench, node, operator, rundir
        self.clock = node.clock
        self.event = event
        self.run_steps = run_steps
        self.by_role = {d.role: node.proxies[d.name] for d in bench.devices}
        self.tension_sign = float(bench.operator.get("tension_sign", DEFAULT_TENSION_SIGN))
        self.tension_loops: dict[str, TensionLoop] = {}     # load-cell role -> its closed tension loop
        self.sma_loops: dict[str, SmaBoostLoop] = {}        # SMA role -> its boost-hold schedule
        self.sma_monitors: list[SmaMonitor] = []            # every SMA heating of the run, in order
        self.records = Records()
        self._state: dict = {}

    def state(self, key: str, factory):
        """The per-run value ``key`` of a step family (``factory()`` on first use)."""
        if key not in self._state:
            self._state[key] = factory()
        return self._state[key]

    def tracker(self):
        """The bench's (first) tracker proxy."""
        return self.node.proxies[self.bench.of_class("tracker")[0].name]

    def wait(self, seconds: float):
        """Yield for ``seconds`` of the clock."""
        end = self.clock.now() + seconds
        while self.clock.now() < end - 1e-9:
            yield

    def wait_until(self, predicate, timeout_s: float, step, what):
        """Yield until ``predicate()``; after ``timeout_s`` abort naming the step and ``what()``."""
        end = self.clock.now() + timeout_s
        while not predicate():
            if self.clock.now() >= end:
                raise RunAborted(f"{step.describe()} at {step.where}: timeout after {timeout_s:g} s: {what()}")
            yield

    def while_cycling(self, fn, *args):
        """``fn(*args)`` while the loop keeps cycling (see :func:`while_cycling`)."""
        return while_cycling(self.clock, fn, *args)
