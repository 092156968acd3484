"""The sequence runner: arm the bench, run the validated steps on the control loop, stop safely.

    runner = Runner(bench, sequence, node, rundir, operator)
    result = runner.run()          # RunResult(ok, aborted, reason, step, exit_code)
    runner.request_stop("SIGINT")  # from a signal handler: safe stop at the next cycle, data kept

The control loop runs at the bench's ``control_rate_hz`` on the injected clock (the node's tick hook steps
the embedded simulator).  Each cycle: service the bus, react to supervision events (any latching fault,
refused command, heartbeat loss, reboot, bus silence or unexpected state -> abort), step the background
loops (tension PID, SMA schedule), record one signals.csv row, advance the current step.  Steps are
generators that yield once per cycle.  Abort and stop: every actuator to its safe state (SMA off, motors
velocity 0, regulators as configured), NMT STOP to every device, a few heartbeat periods to record the
confirmation, then everything is flushed and summary.json says why and at which step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from host.control.sma_schedule import SmaScheduleConfig
from host.control.uncertainty import SE_METHOD_STIFFNESS, SE_METHOD_TIP, stiffness_with_se
from host.devices import CommandError, ConfigError
from host.run.loops import DEFAULT_TENSION_SIGN, SmaBoostLoop, TensionLoop
from host.run.sma_monitor import SmaMonitor, sma_metrics
from host.run.sma_thermal_model import sma_host_thermal
from host.run.stiffness_metrics import stiffness_tables
from host.run.traces import TensionTrace, length_metrics, tension_metrics
from host.sequence.schema import Ref
from host.sequence.validate import find_device, paired_loadcell, paired_motor
from models.sma_thermal import current_for_temperature_a

ABORT_EMCY = {"OUT_OF_RANGE", "WRONG_STATE", "CONFIG_REJECTED", "REBOOTED"}   # plus every latching fault


class RunAborted(Exception):
    def __init__(self, reason: str, code: int = 1) -> None:
        super().__init__(reason)
        self.reason, self.code = reason, code


@dataclass
class RunResult:
    ok: bool
    aborted: bool
    reason: str
    step: str | None
    exit_code: int
    summary: dict = field(default_factory=dict)


class Runner:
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
        self.by_role = {d.role: node.proxies[d.name] for d in bench.devices}
        self.actuators = [p for p in node.proxies.values() if p.actuator]
        self.tension_sign = float(bench.operator.get("tension_sign", DEFAULT_TENSION_SIGN))
        self.tension_loops: dict[str, TensionLoop] = {}
        self.sma_loops: dict[str, SmaBoostLoop] = {}
        self.pam_base: dict[str, float] = {}
        self.armed = False
        self.stop_reason: str | None = None
        self.t0 = self.clock.now()
        self.t_next = self.t0
        self.cycles = 0
        self.late_cycles = 0
        self.step_stack: list = []
        self.step_records: list[dict] = []
        self.measurements: list[dict] = []
        self.poses: list[dict] = []
        self.tension_responses: list[dict] = []
        self.length_results: list[dict] = []
        self.sma_monitors: list[SmaMonitor] = []          # every SMA heating of the run, in order
        self.sma_active: dict[str, SmaMonitor] = {}       # role -> the heating not yet released
        self.tip_tracks: list[dict] = []
        self._tip_model = None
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
        """Heavy set-up before any device is commanded: the tip model (imports, Jacobian solves) of a
        sequence with track_tip steps, which would otherwise stall the loop at the step's start."""
        if _has_step(self.sequence.steps, "track_tip"):
            self.tip_model()

    def tip_model(self):
        """The rod-driven tip model of this bench (built once)."""
        if self._tip_model is None:
            from host.run.tip_tracking import RodDrivenTipModel

            self._tip_model = RodDrivenTipModel(self.bench.preset)
        return self._tip_model

    def while_cycling(self, fn, *args):
        """``fn(*args)`` without starving the bus (use with ``yield from``).  In real time it runs in a worker
        thread while this loop keeps cycling (command refresh inside the devices' watchdog, heartbeats,
        logging); on the simulated clock it runs directly, since no device time passes meanwhile."""
        if not self.clock.is_real_time:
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
        for loop in [m for m in self.sma_monitors if not m.done] + list(self.tension_loops.values()) + \
                list(self.sma_loops.values()):
            for ev in loop.step(t):
                abort = ev.pop("abort", False)
                self.event(ev.pop("type"), **ev)
                if abort:
                    raise RunAborted(f"sensor problem on {ev['device']}: {ev['status']} ({ev['detail']})")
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
            first_reason = self.abort_reason(ev)
        if first_reason:
            raise RunAborted(first_reason)

    def abort_reason(self, ev) -> str | None:
        d = ev.detail
        if ev.kind == "foreign_nmt" and d.get("command") in ("STOP", "RESET", "PREOP"):
            return f"operator stop: NMT {d['command']} from another host"
        if ev.kind == "emcy":
            if d.get("fault") == "WRONG_STATE" and d.get("state") in ("STOPPED", "FAULT", "PREOP"):
                return f"{ev.device} left OPERATIONAL: now {d.get('state')} (it refused a command: WRONG_STATE)"
            if d.get("latching") or d.get("fault") in ABORT_EMCY:
                return f"fault on {ev.device}: {d.get('fault')} (EMCY, state {d.get('state')}, value {d.get('value')})"
            return None
        if ev.kind == "heartbeat_lost":
            return f"heartbeat lost: {ev.device} (none for {d.get('limit_s')} s)"
        if ev.kind == "reboot":
            return f"device rebooted: {ev.device}"
        if ev.kind == "bus_silence":
            return f"bus silent for {d.get('silent_for_s')} s"
        if ev.kind == "bus_off":
            return f"CAN bus-off: {d.get('detail')} (error class {d.get('error_class')})"
        if ev.kind == "tracker_lost" and d.get("action") == "abort":
            return (
                f"tracker stream lost: {ev.device} (no frame for {d.get('silent_for_s')} s, limit {d.get('limit_s')} s)"
            )
        if ev.kind == "state_change" and d.get("to") != "OPERATIONAL":
            return f"{ev.device} left OPERATIONAL: now {d.get('to')} (fault {d.get('fault')})"
        return None

    # -- safe stop ---------------------------------------------------------------------------
    def safe_stop(self, why: str) -> None:
        node = self.node
        node.set_host_state("STOPPING")
        self.event("safe_stop", reason=why)
        for loop in list(self.sma_loops.values()):
            loop.schedule.release(self.clock.now())
        self.sma_loops.clear()
        self.tension_loops.clear()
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
        t_end = self.rel()
        self.rundir.signals.close()
        # an embedded simulator's model plant that failed to solve (set by cmd_run: Plant.failure_report)
        plant = self.plant_report() if getattr(self, "plant_report", None) is not None else None
        for e in (plant or {}).get("first", []):
            self.rundir.events.write({"t": round(self.rel(e["t_s"]), 6), "type": "plant_model_failure",
                                      "fallback": e["fallback"], "error": e["error"]})
        self.rundir.events.write({"t": round(t_end, 6), "type": "run_end", "aborted": aborted, "reason": reason})
        self.rundir.events.close()
        self.rundir.frames.close()
        summary = {
            "sequence": self.sequence.name, "sequence_file": self.sequence.path, "bench": self.bench.name,
            "robot": self.bench.robot, "mode": self.mode, "completed": not aborted, "aborted": aborted,
            "reason": reason, "duration_s": round(t_end, 6), "control_rate_hz": self.bench.control_rate_hz,
            "cycles": self.cycles, "late_cycles": self.late_cycles,
            "frames": self.rundir.frames.count, "frames_sent": self.node.frames_sent,
            "frames_received": self.node.frames_received, "malformed_frames": self.node.malformed,
            "signals_rows": self.rundir.signals.rows, "events": self.rundir.events.count,
            "devices_after_stop": getattr(self, "stopped", {}),
            "steps": self.step_records,
            "metrics": self.metrics(),
        }
        if plant is not None:   # a run whose plant fell back or held is marked: its numbers are not the model's
            summary["model_failures"] = plant["count"]
            summary["plant_model_failures"] = {k: v for k, v in plant.items() if k != "first"}
            summary["plant_fell_back"] = plant["count"] > 0
        if aborted:
            summary["aborted_step"] = ({"label": step.label, "type": step.type, "name": step.name,
                                        "where": step.where} if step is not None else
                                       {"label": None, "type": "arm", "name": "arm", "where": None})
        self.rundir.write_summary(summary)
        return summary

    def metrics(self) -> dict:
        m: dict = {"stiffness": self.measurements}
        m.update(stiffness_tables(self.measurements, _tag))
        m.update(tension_metrics(self.tension_responses))
        m.update(length_metrics(self.length_results))
        m.update(sma_metrics([mon.record() for mon in self.sma_monitors]))
        if self.tip_tracks:
            m["tip_tracking"] = self.tip_tracks
            ff = [r for r in self.tip_tracks if r["feedforward"]]
            fb = [r for r in self.tip_tracks if not r["feedforward"]]
            if ff:
                m["tip_error_ff_fb_mm"] = ff[0]["tip_error_mm"]
            if fb:
                m["tip_error_fb_only_mm"] = fb[0]["tip_error_mm"]
        if self.poses:
            m["poses"] = self.poses
            m["tip_m_by_step"] = {_tag(r): r["tip_m"] for r in self.poses}
            m["tip_se_m_by_step"] = {_tag(r): r["tip_se_m"] for r in self.poses}
        return m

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
        handler = getattr(self, f"step_{step.type}")
        result = yield from handler(step, _resolve_fields(step.fields, bindings), bindings)
        record["t_end_s"] = round(self.rel(), 6)
        record["result"] = result or {}
        if not step.children:
            self.step_records.append(record)
            self.leaf_done += 1
        self.event("step_end", step=step.label, step_type=step.type, name=step.name, result=result or {})
        self.step_stack.pop()

    def wait(self, seconds: float):
        end = self.clock.now() + seconds
        while self.clock.now() < end - 1e-9:
            yield

    def wait_until(self, predicate, timeout_s: float, step, what: str):
        end = self.clock.now() + timeout_s
        while not predicate():
            if self.clock.now() >= end:
                raise RunAborted(f"{step.describe()} at {step.where}: timeout after {timeout_s:g} s: {what()}")
            yield

    def step_move(self, step, f, bindings):
        targets = dict(f["setpoints"] or f["tip_setpoints"])   # tip: solved by the model inverse at validation
        motors = {role: self.by_role[role] for role in targets}
        for role, sp in targets.items():
            loadcell = paired_loadcell(self.bench, self.by_role[role].entry)
            if loadcell is not None:
                self.tension_loops.pop(loadcell.role, None)
            motors[role].move_to(sp)
        tol = f["tolerance_m"]

        def reached():
            return all(m.position is not None and abs(m.position - targets[r]) <= tol for r, m in motors.items())

        def where():
            return ", ".join(f"{r} at {m.position} m (target {targets[r]:g})" for r, m in motors.items()
                             if m.position is None or abs(m.position - targets[r]) > tol)
        yield from self.wait_until(reached, f["timeout_s"], step, where)
        yield from self.wait(f["settle_s"])
        result = {"positions_m": {r: m.position for r, m in motors.items()}}
        if f["tip"] is not None:
            result.update(tip_target_m=f["tip"], feedforward=f["tip_inverse"])
        return result

    def step_set_tensions(self, step, f, bindings):
        t = self.clock.now()
        loops = {}
        listed = set()
        for role in f["tensions"]:
            entry = find_device(self.bench, role)
            listed.add(entry.role if entry.device_class == "loadcell" else paired_loadcell(self.bench, entry).role)
        if f["release_others"]:
            for r in [r for r in self.tension_loops if r not in listed]:
                self.tension_loops.pop(r).stop()
                self.event("tension_released", device=r)
        for role, target in f["tensions"].items():
            entry = find_device(self.bench, role)
            loadcell = entry if entry.device_class == "loadcell" else paired_loadcell(self.bench, entry)
            motor = paired_motor(self.bench, loadcell)
            loop = self.tension_loops.get(loadcell.role)
            if loop is None:
                loop = TensionLoop(self.node.proxies[motor.name], self.node.proxies[loadcell.name], target, t,
                                   f["ramp_s"], self.tension_sign, f["pid"], f["output"], f["gain_m_per_n"],
                                   f["gain_m_s_per_n"])
                self.tension_loops[loadcell.role] = loop
            else:
                loop.retarget(target, t, f["ramp_s"])
            loops[loadcell.role] = loop
        tol = f["tolerance_n"]
        settled_since = [None]

        def settled():
            now = self.clock.now()
            if all(lp.ramp_done(now) and abs(lp.error_n()) <= tol for lp in loops.values()):
                settled_since[0] = settled_since[0] if settled_since[0] is not None else now
                return now - settled_since[0] >= f["settle_s"]
            settled_since[0] = None
            return False

        def where():
            return ", ".join(f"{r} {lp.force_n()} N (target {lp.target_n:g})" for r, lp in loops.items())
        traces = {r: TensionTrace(lp, self.clock.now()) for r, lp in loops.items()}

        def settled_and_traced():
            now = self.clock.now()
            for tr in traces.values():
                tr.sample(now)
            return settled()
        yield from self.wait_until(settled_and_traced, f["timeout_s"], step, where)
        responses = {r: tr.response(f["settle_s"]) for r, tr in traces.items()}
        responses = {r: v for r, v in responses.items() if v is not None}
        if responses:
            self.tension_responses.append({"label": step.label, "name": step.name, "bindings": dict(bindings),
                                           "report": f["report_step_response"], "responses": responses,
                                           "pid": f["pid"], "output": f["output"]})
        result = {"tensions_n": {r: lp.force_n() for r, lp in loops.items()},
                  "raw_tensions_n": {r: lp.loadcell.force_n for r, lp in loops.items()}}
        if responses:
            result["step_response"] = responses
        return result

    def step_tare(self, step, f, bindings):
        roles = f["roles"] or [d.role for d in self.bench.of_class("loadcell")]
        for r in roles:
            self.by_role[r].tare(f["averaging"])
        self.event("tare", roles=roles)
        yield from self.wait(f["settle_s"])
        return {"force_n": {r: self.by_role[r].force_n for r in roles}}

    def step_set_lengths(self, step, f, bindings):
        """Paper 001 threshold mode switching per eREM: pressure PID while far, lock within 5 mm, then fine
        linear-motor steps; muscle length = (DAQ ai[I-1] - offset) / sensor_v_per_m."""
        from host.control.erem_mode import EremModeConfig, EremModeController

        daq = self.node.proxies[self.bench.of_class("daq")[0].name]
        muscles = []
        t = self.clock.now()
        for role, target in f["lengths"].items():
            suffix = role.split(":", 1)[1]
            reg, motor, lock = self.by_role[role], self.by_role[f"linear:{suffix}"], self.by_role[f"lock:{suffix}"]
            start_p = reg.pressure_pa or 0.0
            cfg = EremModeConfig(pressure_max_pa=min(EremModeConfig().pressure_max_pa, reg.param("max_pressure")))
            ctl = EremModeController(cfg, target_m=target, pressure_pa=start_p)
            x_ref = motor.position if motor.position is not None else 0.0
            muscles.append({"role": role, "index": int(suffix) - 1, "reg": reg, "motor": motor, "lock": lock,
                            "ctl": ctl, "x_ref": x_ref, "last": {}, "cmd": None})

        def length(m):
            v = daq.analog_input(m["index"])
            return math.nan if v is None else (v - f["sensor_offset_v"]) / f["sensor_v_per_m"]

        end = t + f["timeout_s"]
        while True:
            now = self.clock.now()
            for m in muscles:
                cmd = m["ctl"].step(now, length(m), bool(m["lock"].locked))
                m["cmd"] = cmd
                for tr in m["ctl"].drain_transitions():
                    self.event("mode_switch", what="erem", device=m["role"], **{k: v for k, v in tr.as_event().items()
                                                                               if k not in ("t", "event")})
                if cmd.fault:
                    raise RunAborted(f"{step.describe()} at {step.where}: eREM {m['role']}: {cmd.fault}")
                last = m["last"]
                if last.get("p") is None or abs(cmd.pressure_pa - last["p"]) > 20.0:
                    m["reg"].set_pressure(cmd.pressure_pa)
                    last["p"] = cmd.pressure_pa
                if last.get("lock") != cmd.lock:
                    m["lock"].lock() if cmd.lock else m["lock"].unlock()
                    last["lock"] = cmd.lock
                if last.get("steps") != cmd.motor_target_steps:
                    m["motor"].move_to(m["x_ref"] + cmd.motor_target_steps * m["ctl"].config.motor_step_m)
                    last["steps"] = cmd.motor_target_steps
            if all(m["cmd"].done for m in muscles):
                break
            if now >= end:
                raise RunAborted(f"{step.describe()} at {step.where}: timeout after {f['timeout_s']:g} s: " + ", ".join(
                    f"{m['role']} {m['cmd'].mode.value} error {m['cmd'].error_m * 1e3:.2f} mm" for m in muscles))
            yield
        for m in muscles:
            self.length_results.append({"label": step.label, "name": step.name, "bindings": dict(bindings),
                                        "role": m["role"], "target_m": f["lengths"][m["role"]],
                                        "final_m": length(m), "error_m": length(m) - f["lengths"][m["role"]],
                                        "lock_cycles": m["cmd"].lock_cycles, "converged": m["cmd"].converged})
        return {"lengths_m": {m["role"]: length(m) for m in muscles},
                "converged": {m["role"]: m["cmd"].converged for m in muscles},
                "lock_cycles": {m["role"]: m["cmd"].lock_cycles for m in muscles}}

    def _pressures(self, step, targets: dict, tol: float, settle_s: float, timeout_s: float):
        regs = {r: self.by_role[r] for r in targets}
        for r, p in targets.items():
            regs[r].set_pressure(p)

        def reached():
            return all(g.pressure_pa is not None and abs(g.pressure_pa - targets[r]) <= tol for r, g in regs.items())

        def where():
            return ", ".join(f"{r} {g.pressure_pa} Pa (target {targets[r]:g})" for r, g in regs.items())
        yield from self.wait_until(reached, timeout_s, step, where)
        yield from self.wait(settle_s)
        return {"pressures_pa": {r: g.pressure_pa for r, g in regs.items()}}

    def step_set_pressures(self, step, f, bindings):
        return (yield from self._pressures(step, f["pressures"], f["tolerance_pa"], f["settle_s"], f["timeout_s"]))

    def step_stiffen(self, step, f, bindings):
        method = f["method"]
        if method == "sma":
            current = f["current_a"]
            try:
                config = SmaScheduleConfig(lock_temperature_c=f["lock_temperature_c"],
                                           hold_temperature_c=f["hold_temperature_c"],
                                           max_temperature_c=f["max_temperature_c"],
                                           unlock_temperature_c=f["unlock_temperature_c"],
                                           driver_max_current_a=max(current, 2.0),
                                           thermal=sma_host_thermal(self.bench, f["roles"]))
            except ValueError as exc:
                raise RunAborted(f"{step.describe()} at {step.where}: {exc}") from None
            if f["schedule"] == "safe_constant":
                current = min(current, current_for_temperature_a(config.thermal, f["max_temperature_c"]))
            now = self.clock.now()
            for role in f["roles"]:
                proxy = self.by_role[role]
                self.sma_loops.pop(role, None)
                monitor = SmaMonitor(proxy, config, f["schedule"], now, step.name)
                monitor.nominal_current_a = current
                previous = self.sma_active.pop(role, None)
                if previous is not None:
                    previous.closed = True
                self.sma_monitors.append(monitor)
                self.sma_active[role] = monitor
                if f["schedule"] == "boost_hold" and current > 0:
                    self.sma_loops[role] = SmaBoostLoop(proxy, current, now, config, monitor)
                else:
                    proxy.set_current(current)
            self.event("mode_switch", what="sma", roles=f["roles"], current_a=current, schedule=f["schedule"])
            yield from self.wait(f["settle_s"])
            return {"current_a": current,
                    "measured_current_a": {r: self.by_role[r].current_a for r in f["roles"]},
                    "temperature_c": {r: self.by_role[r].temperature_c for r in f["roles"]}}
        if method == "erem_lock":
            locks = {r: self.by_role[r] for r in f["roles"]}
            for lk in locks.values():
                lk.lock()
            self.event("mode_switch", what="erem_lock", roles=f["roles"], to="locked")
            yield from self.wait_until(lambda: all(lk.locked for lk in locks.values()), f["timeout_s"], step,
                                       lambda: ", ".join(f"{r} locked={lk.locked}" for r, lk in locks.items()))
            yield from self.wait(f["settle_s"])
            return {"locked": {r: lk.locked for r, lk in locks.items()}}
        # PAM co-contraction
        if f["pressures"] is not None:
            targets = dict(f["pressures"])
        else:
            targets = {}
            for d in self.bench.of_class("regulator"):
                if d.role.startswith("pam:c"):
                    proxy = self.node.proxies[d.name]
                    base = (proxy.last_command or {}).get("pressure_setpoint", 0.0)
                    targets[d.role] = base + f["delta_pa"]
        for r in targets:
            proxy = self.by_role[r]
            self.pam_base.setdefault(r, (proxy.last_command or {}).get("pressure_setpoint", 0.0))
        self.event("mode_switch", what="pam_cocontraction", pressures_pa=targets)
        return (yield from self._pressures(step, targets, f["tolerance_pa"], f["settle_s"], f["timeout_s"]))

    def step_release(self, step, f, bindings):
        method, roles = f["method"], f["roles"]
        done = {}
        if method in ("sma", "all"):
            smas = [r for r in (roles or [d.role for d in self.bench.of_class("sma")])
                    if self.by_role[r].entry.device_class == "sma"]
            for r in smas:
                loop = self.sma_loops.pop(r, None)
                if loop is not None:
                    loop.schedule.release(self.clock.now())
                self.by_role[r].off()
                monitor = self.sma_active.pop(r, None)
                if monitor is not None:
                    monitor.release(self.clock.now())
            done["sma"] = smas
            if smas:
                self.event("mode_switch", what="sma", roles=smas, current_a=0.0)
            limit = f["until_temperature_c"]
            if limit is not None and smas:
                yield from self.wait_until(
                    lambda: all((self.by_role[r].temperature_c or math.inf) < limit for r in smas), f["timeout_s"],
                    step, lambda: ", ".join(f"{r} {self.by_role[r].temperature_c} degC" for r in smas))
        if method in ("erem_lock", "all"):
            locks = [r for r in (roles or [d.role for d in self.bench.of_class("lock")])
                     if self.by_role[r].entry.device_class == "lock"]
            for r in locks:
                self.by_role[r].unlock()
            if locks:
                self.event("mode_switch", what="erem_lock", roles=locks, to="unlocked")
                yield from self.wait_until(lambda: all(self.by_role[r].locked is False for r in locks),
                                           f["timeout_s"], step, lambda: "locks still locked")
            done["erem_lock"] = locks
        if method in ("pam_cocontraction", "all") and self.pam_base:
            base = dict(self.pam_base)
            self.pam_base.clear()
            self.event("mode_switch", what="pam_cocontraction", pressures_pa=base)
            yield from self._pressures(step, base, 2000.0, 0.0, f["timeout_s"])
            done["pam_cocontraction"] = sorted(base)
        if method in ("tensions", "all"):
            released = []
            for r, loop in list(self.tension_loops.items()):
                if roles is None or r in roles or loop.motor.entry.role in roles:
                    loop.stop()
                    del self.tension_loops[r]
                    released.append(r)
            done["tensions"] = released
        yield from self.wait(f["settle_s"])
        return {"released": done}

    def step_apply_load(self, step, f, bindings):
        done = self.operator.apply_load(f["force_n"], f["prompt"])
        self.event("load", force_n=f["force_n"])
        while not done():
            yield
        yield from self.wait(f["settle_s"])
        return {"force_n": f["force_n"]}

    def step_await_load(self, step, f, bindings):
        done = self.operator.confirm(f["prompt"])
        yield from self.wait_until(done, f["timeout_s"], step, lambda: "operator did not confirm")
        return {}

    def step_hold(self, step, f, bindings):
        yield from self.wait(f["duration_s"])
        return {"duration_s": f["duration_s"]}

    def step_wait_until(self, step, f, bindings):
        role, sig = f["signal"].split(".", 1)
        proxy = self.by_role[role]
        op, value = f["op"], f["value"]

        def reading():
            if proxy.entry.device_class == "tracker":
                marker, axis = sig.split(".")
                pos = proxy.position(int(marker[1:]))
                return None if pos is None else pos["xyz".index(axis)]
            return proxy.status.get(sig, proxy.status2.get(sig))

        def holds():
            r = reading()
            return r is not None and {"<": r < value, "<=": r <= value, ">": r > value, ">=": r >= value}[op]
        end = self.clock.now() + f["timeout_s"]
        while not holds():
            if self.clock.now() >= end:
                if f["on_timeout"] == "continue":
                    self.event("wait_timeout", step=step.label, signal=f["signal"], reading=reading())
                    return {"timed_out": True, "reading": reading()}
                raise RunAborted(f"{step.describe()} at {step.where}: timeout after {f['timeout_s']:g} s waiting "
                                 f"for {f['signal']} {op} {value:g} (reading {reading()})")
            yield
        return {"timed_out": False, "reading": reading()}

    def _tip_average(self, tracker, marker: int, seconds: float):
        """(mean tip, fixes, standard error per axis) over ``seconds`` of the tracker's marker: the mean of
        the fresh fixes a host.control.tracker_filter accepts (a fresh, quasi-static filter per window gates
        jumps and outliers), and its standard error by ``host.control.uncertainty.mean_and_se``."""
        from host.control.uncertainty import mean_and_se
        from host.run.tip_tracking import tracker_filter

        smoother = tracker_filter(self.bench, 1)
        samples = []
        last_stamp = None
        end = self.clock.now() + seconds
        while True:
            pos = tracker.position(marker)
            now = self.clock.now()
            stamp = tracker.markers.get(marker, (None,))[0]
            if pos is not None and tracker.marker_age(marker, now) < 0.5 and stamp != last_stamp:
                last_stamp = stamp
                est = smoother.step(now, [pos])
                if est.valid[0] and not est.rejected[0]:
                    samples.append([float(v) for v in pos])
            if self.clock.now() >= end and len(samples) >= 2:
                break
            if self.clock.now() >= end + 1.0:
                raise RunAborted(f"no tracker data for marker {marker} from {tracker.name}")
            yield
        mean, se = mean_and_se(samples)
        return mean, len(samples), se

    def step_measure_stiffness(self, step, f, bindings):
        tracker = self.node.proxies[self.bench.of_class("tracker")[0].name]
        force = f["force_n"]
        before, n0, se0 = yield from self._tip_average(tracker, f["marker"], f["average_s"])
        done = self.operator.apply_load(force, None)
        self.event("load", force_n=force, step=step.label)
        while not done():
            yield
        yield from self.wait(f["settle_s"])
        after, n1, se1 = yield from self._tip_average(tracker, f["marker"], f["average_s"])
        if f["remove_after"]:
            done = self.operator.apply_load([0.0, 0.0, 0.0], None)
            self.event("load", force_n=[0.0, 0.0, 0.0], step=step.label)
            while not done():
                yield
        deflection = [a - b for a, b in zip(after, before)]
        fmag = math.sqrt(sum(v * v for v in force))
        if f["axis"] == "force":
            axis = [v / fmag for v in force]
        else:
            axis = [1.0 if a == f["axis"] else 0.0 for a in "xyz"]
        stiffness, stiffness_se, along, along_se = stiffness_with_se(force, axis, before, se0, after, se1)
        inputs = {
            "sma_current_a": {p.entry.role: p.current_a for p in self.node.proxies.values()
                              if p.entry.device_class == "sma"},
            "locked": {p.entry.role: p.locked for p in self.node.proxies.values() if p.entry.device_class == "lock"},
            "pressure_pa": {p.entry.role: p.pressure_pa for p in self.node.proxies.values()
                            if p.entry.device_class == "regulator"},
        }
        rec = {"label": step.label, "name": f["label"] or step.name, "bindings": dict(bindings), "force_n": force,
               "tip_before_m": before, "tip_loaded_m": after, "deflection_m": deflection,
               "deflection_along_m": along, "deflection_along_se_m": along_se, "stiffness_n_per_m": stiffness,
               "stiffness_se_n_per_m": stiffness_se, "tip_before_se_m": se0, "tip_loaded_se_m": se1,
               "se_method": SE_METHOD_STIFFNESS, "samples": [n0, n1],
               "inputs": {k: v for k, v in inputs.items() if v}}
        self.measurements.append(rec)
        self.event("stiffness", step=step.label, stiffness_n_per_m=stiffness, stiffness_se_n_per_m=stiffness_se,
                   deflection_m=deflection, bindings=dict(bindings))
        return {"stiffness_n_per_m": stiffness, "deflection_m": deflection}

    def step_measure_pose(self, step, f, bindings):
        tracker = self.node.proxies[self.bench.of_class("tracker")[0].name]
        tip, n, se = yield from self._tip_average(tracker, f["marker"], f["average_s"])
        rec = {"label": step.label, "name": f["label"] or step.name, "bindings": dict(bindings), "marker": f["marker"],
               "tip_m": tip, "tip_se_m": se, "se_method": SE_METHOD_TIP, "samples": n,
               "load_n": list(getattr(self.operator, "load_n", [0.0, 0.0, 0.0]))}
        self.poses.append(rec)
        self.event("pose", step=step.label, tip_m=tip, tip_se_m=se, bindings=dict(bindings))
        return {"tip_m": tip}

    def step_track_tip(self, step, f, bindings):
        """Hold the tip at a target: feedforward (model inverse) + PID trim on the tracker's smoothed tip,
        or the trim alone (host.run.tip_tracking); the final tip error is averaged over average_s."""
        from host.run.tip_tracking import RESEND_M, TRACKING_PROCESS_Q, make_tip_controller, tracker_filter

        model = self.tip_model()
        motors = [self.by_role[r] for r in model.roles]
        lo = max(m.position_limits()[0] for m in motors)
        hi = min(m.position_limits()[1] for m in motors)
        ctl = make_tip_controller(model, f["feedforward"], 0.999 * lo, 0.999 * hi)
        target = [float(v) for v in f["tip"]]
        try:
            ff = yield from self.while_cycling(ctl.set_target, target)
        except Exception as exc:
            raise RunAborted(f"{step.describe()} at {step.where}: feedforward: {exc}") from None
        for r in model.roles:
            loadcell = paired_loadcell(self.bench, self.by_role[r].entry)
            if loadcell is not None:
                self.tension_loops.pop(loadcell.role, None)
        self.event("tip_tracking", step=step.label, target_m=target, feedforward=f["feedforward"],
                   feedforward_m=[float(v) for v in model.full(ff)])
        marker, t_start = f["marker"], self.clock.now()
        t_avg = t_start + f["duration_s"] - f["average_s"]
        sent = [None] * len(motors)
        errors, tips = [], []
        tracker = self.node.proxies[self.bench.of_class("tracker")[0].name]
        smoother = tracker_filter(self.bench, 1, TRACKING_PROCESS_Q)
        while self.clock.now() < t_start + f["duration_s"] - 1e-9:
            now = self.clock.now()
            pos = tracker.position(marker)
            fresh = pos is not None and tracker.marker_age(marker, now) < 0.5
            est = smoother.step(now, [pos if fresh else (math.nan,) * 3])
            tip = [float(v) for v in est.positions_m[0]] if est.valid[0] else None
            if tip is not None:
                cmd = ctl.step(now, tip)
                full = np.clip(model.full(cmd.setpoints), 0.999 * lo, 0.999 * hi)
                for i, m in enumerate(motors):
                    if sent[i] is None or abs(full[i] - sent[i]) > RESEND_M:
                        m.move_to(float(full[i]))
                        sent[i] = float(full[i])
                if now >= t_avg:
                    tips.append(tip)
                    errors.append(math.dist(tip, target))
            yield
        if not tips:
            raise RunAborted(f"{step.describe()} at {step.where}: no tracker data for marker {marker}")
        mean_tip = [sum(p[i] for p in tips) / len(tips) for i in range(3)]
        rec = {"label": step.label, "name": f["label"] or step.name, "bindings": dict(bindings),
               "feedforward": f["feedforward"], "target_m": target, "tip_m": mean_tip,
               "tip_error_mm": math.dist(mean_tip, target) * 1e3,
               "mean_abs_error_mm": sum(errors) / len(errors) * 1e3,
               "feedforward_m": [float(v) for v in model.full(ff)], "final_setpoints_m": sent}
        self.tip_tracks.append(rec)
        self.event("tip_error", step=step.label, feedforward=f["feedforward"], tip_error_mm=rec["tip_error_mm"])
        return {k: rec[k] for k in ("feedforward", "tip_m", "tip_error_mm", "final_setpoints_m")}

    def step_register_tracker(self, step, f, bindings):
        """Fit the tracker's frame to the base frame and apply it (host.run.tracker_registration)."""
        from host.run.tracker_registration import register_tracker

        def abort(reason):
            raise RunAborted(reason)
        return (yield from register_tracker(self, step, f, abort))

    def step_sweep(self, step, f, bindings):
        for value in f["values"]:
            inner = {**bindings, f["variable"]: value}
            self.event("sweep", step=step.label, variable=f["variable"], value=value)
            yield from self.run_steps(step.children, inner)
        return {"values": f["values"]}

    def step_repeat(self, step, f, bindings):
        for i in range(int(f["count"])):
            inner = dict(bindings)
            if f["variable"]:
                inner[f["variable"]] = float(i)
            yield from self.run_steps(step.children, inner)
        return {"count": f["count"]}


def _has_step(steps, step_type: str) -> bool:
    """Whether ``step_type`` occurs anywhere in ``steps`` (sweep and repeat bodies included)."""
    return any(s.type == step_type or _has_step(s.children or (), step_type) for s in steps)


def _tag(rec: dict) -> str:
    """``name`` plus its sweep bindings, e.g. ``tip-1N current=0.5``."""
    return rec["name"] + "".join(f" {k}={v:g}" for k, v in rec["bindings"].items())


def _resolve(value, bindings):
    if isinstance(value, Ref):
        return float(bindings[value.name])
    if isinstance(value, list):
        return [_resolve(v, bindings) for v in value]
    if isinstance(value, dict):
        return {k: _resolve(v, bindings) for k, v in value.items()}
    return value


def _resolve_fields(fields: dict, bindings: dict) -> dict:
    return {k: _resolve(v, bindings) for k, v in fields.items()}


def _count_leaves(steps) -> int:
    n = 0
    for s in steps:
        if s.type == "sweep":
            n += len(s.fields["values"]) * _count_leaves(s.children)
        elif s.type == "repeat":
            n += int(s.fields["count"]) * _count_leaves(s.children)
        else:
            n += 1
    return n
