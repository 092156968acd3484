"""The sequence runner: arm the bench, run the validated steps on the control loop, stop safely.

    runner = Runner(bench, sequence, node, rundir, operator)
    result = runner.run()          # RunResult(ok, aborted, reason, step, exit_code)
    runner.request_stop("SIGINT")  # from a signal handler: safe stop at the next cycle, data kept

The control loop runs at the bench's ``control_rate_hz`` on the injected clock (the node's tick hook steps
the embedded simulator).  Each cycle: service the bus, react to supervision events (any latching fault,
refused command, heartbeat loss, reboot, bus silence or unexpected state -> abort), step the background
loops (tension PID, SMA schedule), record one signals.csv row, advance the current step.  Steps are
generators that yield once per cycle, found in the step registry (``host.sequence.registry``; the built-in
types in ``host.run.steps``); the abort rules are ``host.run.supervision``, summary.json
``host.run.summary``.  Abort and stop: every actuator to its safe state (SMA off, motors velocity 0,
regulators as configured), NMT STOP to every device, a few heartbeat periods to record the confirmation,
then everything is flushed and summary.json says why and at which step.
"""
from __future__ import annotations

import contextlib
import gc
from dataclasses import dataclass, field

import host.run.steps  # noqa: F401  (registers the built-in step types)
import host.run.summary as run_summary
import host.sequence.registry as registry
from host.devices import CommandError, ConfigError
from host.run.steps.context import StepContext, while_cycling
from host.run.supervision import ABORT_EMCY, RunAborted, abort_reason, sensor_abort_reason

__all__ = ["ABORT_EMCY", "RunAborted", "RunResult", "Runner"]


@dataclass
class RunResult:
    """How a run ended: completed or aborted (why, at which step label), its exit status and summary.json."""

    ok: bool
    aborted: bool
    reason: str
    step: str | None
    exit_code: int
    summary: dict = field(default_factory=dict)



@contextlib.contextmanager
def _long_lived_objects_frozen():
    """The objects alive when the control loop starts (modules, the bench, caches) moved out of the garbage
    collector's generations for the loop (``gc.freeze``), so that its collections walk only what the loop
    allocated; back in the oldest generation afterwards (``gc.unfreeze``), so nothing is kept for good."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()

class Runner:
    """One sequence on one bench: arming, the control cycle, the steps (from the registry) and the safe stop."""

    def __init__(self, bench, sequence, node, rundir, operator, *, progress=None, configure: bool = True,
                 arm_timeout_s: float | None = None, stop_record_s: float = 0.3, mode: str = "embedded",
                 device_wait_s: float | None = None) -> None:
        self.bench, self.sequence, self.node, self.rundir, self.operator = bench, sequence, node, rundir, operator
        self.clock = node.clock
        self.dt = 1.0 / bench.control_rate_hz
        self.progress = progress
        self.configure = configure
        self.arm_timeout_s = arm_timeout_s if arm_timeout_s is not None else \
            max(1.0, 5 * max(d.heartbeat_period_s for d in bench.devices), getattr(node, "arming_allowance_s", 0.0))
        self.device_wait_s = device_wait_s if device_wait_s is not None else self.arm_timeout_s
        self.stop_record_s = stop_record_s
        self.mode = mode
        self.actuators = [p for p in node.proxies.values() if p.actuator]
        self.ctx = StepContext(bench, node, operator, rundir, self.event, self.run_steps)
        self.armed = False
        self.stop_reason: str | None = None
        self.t0 = self.clock.now()
        self.t_next = self.t0
        self.cycles = 0
        self.late_cycles = 0
        self.step_stack: list = []
        self.step_records: list[dict] = []
        self.leaf_total = _count_leaves(sequence.steps)
        self.leaf_done = 0
        self.progress_label = ""
        self.view = None        # optional observer called once per cycle and after the safe stop (host.view)

    # -- public ------------------------------------------------------------------------------
    def request_stop(self, reason: str) -> None:
        if self.stop_reason is None:
            self.stop_reason = reason

    def rel(self, t: float | None = None) -> float:
        return (self.clock.now() if t is None else t) - self.t0

    def event(self, kind: str, **detail) -> None:
        self.rundir.events.write({"t": round(self.rel(), 6), "type": kind, **detail})

    def run(self) -> RunResult:
        aborted, reason, code = False, "completed", 0
        step_at_stop = None
        self.event("run_start", sequence=self.sequence.name, bench=self.bench.name, mode=self.mode,
                   control_rate_hz=self.bench.control_rate_hz)
        try:
            self.prepare()
            self.arm()
            with _long_lived_objects_frozen():
                for _ in self.run_steps(self.sequence.steps, {}):
                    self.cycle()
        except RunAborted as exc:
            aborted, reason, code = True, exc.reason, exc.code
        except (CommandError, ConfigError) as exc:
            aborted, reason, code = True, f"refused: {exc}", 1
        except Exception as exc:  # a bug must still stop the bench safely and keep the data
            aborted, reason, code = True, f"internal error: {type(exc).__name__}: {exc}", 1
            import traceback
            self.event("internal_error", traceback=traceback.format_exc())
        finally:
            if self.step_stack:
                step_at_stop = self.step_stack[-1]
            self.safe_stop(reason if aborted else "sequence complete")
        summary = self.finish(aborted, reason, step_at_stop)
        return RunResult(
            not aborted,
            aborted,
            reason,
            summary.get("aborted_step", {}).get("label") if aborted else None,
            code,
            summary,
        )

    # -- before arming -------------------------------------------------------------------------
    def prepare(self) -> None:
        """Heavy set-up before any device is commanded, by each step type the sequence uses (e.g. the tip
        model of track_tip: imports, Jacobian solves, which would otherwise stall the loop at the step's start)."""
        for step_type in registry.registered():
            if _has_step(self.sequence.steps, step_type.type):
                step_type.prepare(self.ctx)

    def while_cycling(self, fn, *args):
        """``fn(*args)`` without starving the bus (see ``host.run.steps.context.while_cycling``)."""
        return while_cycling(self.clock, fn, *args)

    # -- arming ------------------------------------------------------------------------------
    def arm(self) -> None:
        node = self.node
        node.set_host_state("IDLE")
        self.event("arming")
        node.wait_for(lambda: all(p.heartbeat_t is not None for p in node.proxies.values()), self.device_wait_s)
        missing = [p.name for p in node.proxies.values() if p.heartbeat_t is None]
        if not missing:
            node.wait_for(lambda: all(p.state != "BOOT" for p in node.proxies.values()), self.arm_timeout_s)
        self.log_node_events(arming=True)
        if missing:
            raise RunAborted(f"arm: no heartbeat from {', '.join(missing)} within {self.device_wait_s:g} s")
        faulted = [f"{p.name} ({p.fault})" for p in node.proxies.values() if p.state == "FAULT"]
        if faulted:
            raise RunAborted(f"arm: device in FAULT: {', '.join(faulted)}; clear the fault first")
        if self.configure:
            for p in node.proxies.values():
                for pname, value in p.entry.params.items():
                    if p.state == "PREOP":
                        # generous at arming (a loaded PC, a lossy or serial link): 0.25 s, 8 attempts; a WRITE
                        # is idempotent, so a lost request or response is simply sent again
                        got = p.write_param(pname, value, timeout_s=max(0.25, 5 * node.spec.config_response_timeout_s),
                                            retries=7)
                        self.event("config", device=p.name, param=pname, value=got)
        booting = [p.name for p in node.proxies.values() if p.state == "BOOT"]
        if booting:
            raise RunAborted(f"arm: still booting after {self.arm_timeout_s:g} s: {', '.join(booting)}")
        node.set_host_state("ARMED")
        ok = False
        end = self.clock.now() + self.arm_timeout_s
        while not ok and self.clock.now() < end:       # START repeated every 0.2 s (a lost frame is not fatal)
            node.nmt("START")
            ok = node.wait_for(lambda: all(p.state == "OPERATIONAL" for p in node.proxies.values()),
                               min(0.2, max(0.0, end - self.clock.now())))
        self.log_node_events(arming=True)
        if not ok:
            bad = [f"{p.name} ({p.state})" for p in node.proxies.values() if p.state != "OPERATIONAL"]
            raise RunAborted(f"arm: not OPERATIONAL after NMT START: {', '.join(bad)}")
        for p in node.proxies.values():
            if p.entry.device_class == "tracker":
                p.stream(True)
            if hasattr(p, "attach_run"):         # a host-side tracker: its frames to tracker.csv
                p.attach_run(self.rundir.path, self.t0)
        # a moment of data so that every signal (and tracker marker) has a first value
        node.wait_for(lambda: False, max(0.05, 3 * max(d.status_period_s for d in self.bench.devices)))
        self.log_node_events(arming=True)
        columns = []
        for p in node.proxies.values():
            columns.extend(p.columns())
        self.rundir.signals.set_columns(columns)
        node.set_host_state("RUNNING")
        self.armed = True
        self.t_next = self.clock.now()
        self.event("armed", devices={p.name: p.state for p in node.proxies.values()})

    # -- the cycle ---------------------------------------------------------------------------
    def cycle(self) -> None:
        self.t_next += self.dt
        now = self.clock.now()
        if now > self.t_next + self.dt:      # overran: skip ahead rather than bursting
            self.late_cycles += 1
            self.t_next = now
        self.node.spin_until(self.t_next)
        self.cycles += 1
        self.log_node_events()
        if self.stop_reason is not None:
            raise RunAborted(f"stopped by {self.stop_reason}", 130 if self.stop_reason == "SIGINT" else 143)
        t = self.clock.now()
        ctx = self.ctx
        for loop in [m for m in ctx.sma_monitors if not m.done] + list(ctx.tension_loops.values()) + \
                list(ctx.sma_loops.values()):
            for ev in loop.step(t):
                abort = ev.pop("abort", False)
                self.event(ev.pop("type"), **ev)
                if abort:
                    raise RunAborted(sensor_abort_reason(ev))
        for p in self.actuators:
            p.refresh(t, 0.1)
        values = {}
        for p in self.node.proxies.values():
            values.update(p.row())
        self.rundir.signals.write(self.rel(t), values)
        if self.progress is not None:
            self.progress(self.leaf_done, self.leaf_total, self.progress_label)
        if self.view is not None:
            self.view(self)

    def log_node_events(self, arming: bool = False) -> None:
        """Write every pending node event to events.jsonl, then abort on the first that calls for it
        (the whole batch is logged first: when every device faults at once, every fault is on record)."""
        first_reason = None
        for ev in self.node.take_events():
            record = ev.as_dict()
            record["t"] = round(ev.t - self.t0, 6)
            self.rundir.events.write(record)
            if arming or not self.armed or first_reason:
                continue
            first_reason = abort_reason(ev)
        if first_reason:
            raise RunAborted(first_reason)

    # -- safe stop ---------------------------------------------------------------------------
    def safe_stop(self, why: str) -> None:
        node = self.node
        node.set_host_state("STOPPING")
        self.event("safe_stop", reason=why)
        for loop in list(self.ctx.sma_loops.values()):
            loop.schedule.release(self.clock.now())
        self.ctx.sma_loops.clear()
        self.ctx.tension_loops.clear()
        for p in self.actuators:
            if p.state == "OPERATIONAL":
                try:
                    p.safe()
                except Exception as exc:  # keep going: every other device must still stop
                    self.event("safe_error", device=p.name, error=str(exc))
        node.nmt("STOP")
        end = self.clock.now() + self.stop_record_s
        try:
            while self.clock.now() < end:
                node.spin_until(min(end, self.clock.now() + self.dt))
                for ev in node.take_events():
                    record = ev.as_dict()
                    record["t"] = round(ev.t - self.t0, 6)
                    self.rundir.events.write(record)
        except Exception as exc:
            self.event("safe_error", error=str(exc))
        self.stopped = {p.name: p.state for p in node.proxies.values()}
        self.event("stopped", devices=self.stopped)
        if self.view is not None:
            self.view(self)

    def finish(self, aborted: bool, reason: str, step) -> dict:
        """Close the run's files and write summary.json (``host.run.summary.finish``)."""
        return run_summary.finish(self, aborted, reason, step)

    def metrics(self) -> dict:
        """summary.json ``metrics`` so far (``host.run.summary.metrics``)."""
        return run_summary.metrics(self.ctx.records, self.ctx.sma_monitors)

    # -- steps -------------------------------------------------------------------------------
    def run_steps(self, steps, bindings: dict):
        for step in steps:
            yield from self.run_step(step, bindings)

    def run_step(self, step, bindings: dict):
        self.step_stack.append(step)
        t_start = self.rel()
        record = {"label": step.label, "type": step.type, "name": step.name, "where": step.where,
                  "bindings": dict(bindings), "t_start_s": round(t_start, 6)}
        self.event("step_start", step=step.label, step_type=step.type, name=step.name, bindings=dict(bindings))
        if not step.children:
            self.progress_label = f"{step.label} {step.name}" + "".join(f" {k}={v:g}" for k, v in bindings.items())
        step_type = registry.of(step)
        result = yield from step_type.run(self.ctx, step, step.fields.resolved(bindings), bindings)
        record["t_end_s"] = round(self.rel(), 6)
        record["result"] = result or {}
        if not step.children:
            self.step_records.append(record)
            self.leaf_done += 1
        self.event("step_end", step=step.label, step_type=step.type, name=step.name, result=result or {})
        self.step_stack.pop()


def _has_step(steps, step_type: str) -> bool:
    """Whether ``step_type`` occurs anywhere in ``steps`` (sweep and repeat bodies included)."""
    return any(s.type == step_type or _has_step(s.children or (), step_type) for s in steps)


def _count_leaves(steps) -> int:
    n = 0
    for s in steps:
        if s.children:
            n += registry.of(s).iterations(s.fields) * _count_leaves(s.children)
        else:
            n += 1
    return n
