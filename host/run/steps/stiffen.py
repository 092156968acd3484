"""Stiffening steps, one per method, and ``release``.

``stiffen`` method ``sma``: heat the SMA springs (paper 000) with a constant current, a boost-hold schedule
(``host.control.sma_schedule``) or the constant current whose steady temperature is the configured maximum;
every heating is monitored (``host.run.sma_monitor``) until released.  ``erem_lock``: the eREMs' lock servos
(paper 001).  ``pam_cocontraction``: raise the contractile PAMs' pressures (co-contraction), their base
pressures kept for the release.  ``release`` undoes any of them (and stops tension loops).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from host.control.sma_schedule import SmaScheduleConfig
from host.run.loops import SmaBoostLoop
from host.run.sma_monitor import SmaMonitor
from host.run.sma_thermal_model import sma_host_thermal
from host.run.steps.pneumatic import reach_pressures
from host.run.supervision import RunAborted
from host.sequence.registry import StepType
from host.sequence.schema import F, StepFields, spec
from host.sequence.validate import device_param, find_device
from models.sma_thermal import current_for_temperature_a


def _sma_active(ctx) -> dict[str, SmaMonitor]:
    """SMA role -> its heating not yet released."""
    return ctx.state("sma_active", dict)


def _pam_base(ctx) -> dict[str, float]:
    """Regulator role -> its pressure setpoint before co-contraction (restored by release)."""
    return ctx.state("pam_base", dict)


class Stiffen(StepType):
    """``type = "stiffen"``: one registered class per ``method``."""

    type = "stiffen"
    method_kind = "stiffening method"


@dataclass(frozen=True, kw_only=True)
class StiffenSmaFields(StepFields):
    method: str = spec("text", choices=("sma",))
    current_a: float = spec("number", unit="A", lo=0.0, limit="sma_current")
    roles: list | None = spec("roles", None, classes=("sma",), help="default: every SMA driver")
    schedule: str = spec("text", "constant", choices=("constant", "boost_hold", "safe_constant"),
                         help="constant: current_a; boost_hold: host.control BoostHoldSchedule capped at current_a "
                              "(fastest to lock without exceeding max_temperature_c); safe_constant: the Eq. 19 "
                              "current whose steady temperature is max_temperature_c (at most current_a)")
    lock_temperature_c: float = spec("number", 80.0, "degC", 0.0, 600.0, help="paper 000: G constant from 80 degC")
    hold_temperature_c: float = spec("number", 85.0, "degC", 0.0, 600.0, help="boost_hold aim (assumed lock + 5 K)")
    max_temperature_c: float = spec("number", 100.0, "degC", 0.0, 600.0, help="configured maximum (assumed)")
    unlock_temperature_c: float = spec("number", 70.0, "degC", 0.0, 600.0,
                                       help="below this after switch-off the spring counts as unlocked (assumed)")
    settle_s: float = spec("number", 5.0, "s", 0.0, 3600.0)


class StiffenSma(Stiffen):
    method = "sma"
    Fields = StiffenSmaFields

    def check(self, f: StiffenSmaFields, c) -> StiffenSmaFields:
        b = c.bench
        roles = f.roles or [d.role for d in b.of_class("sma")]
        if not roles:
            raise c.error(f"bench {b.name} has no SMA driver", "method")
        hi = min(device_param(b, find_device(b, r), "max_current") for r in roles)
        c.number(c.raw["current_a"], f"{c.what}: field current_a", F("number", unit="A", lo=0.0, hi=hi), "current_a")
        return replace(f, roles=roles)

    def run(self, ctx, step, f: StiffenSmaFields, bindings):
        current = f.current_a
        try:
            config = SmaScheduleConfig(lock_temperature_c=f.lock_temperature_c,
                                       hold_temperature_c=f.hold_temperature_c,
                                       max_temperature_c=f.max_temperature_c,
                                       unlock_temperature_c=f.unlock_temperature_c,
                                       driver_max_current_a=max(current, 2.0),
                                       thermal=sma_host_thermal(ctx.bench, f.roles))
        except ValueError as exc:
            raise RunAborted(f"{step.describe()} at {step.where}: {exc}") from None
        if f.schedule == "safe_constant":
            current = min(current, current_for_temperature_a(config.thermal, f.max_temperature_c))
        now = ctx.clock.now()
        active = _sma_active(ctx)
        for role in f.roles:
            proxy = ctx.by_role[role]
            ctx.sma_loops.pop(role, None)
            monitor = SmaMonitor(proxy, config, f.schedule, now, step.name)
            monitor.nominal_current_a = current
            previous = active.pop(role, None)
            if previous is not None:
                previous.closed = True
            ctx.sma_monitors.append(monitor)
            active[role] = monitor
            if f.schedule == "boost_hold" and current > 0:
                ctx.sma_loops[role] = SmaBoostLoop(proxy, current, now, config, monitor)
            else:
                proxy.set_current(current)
        ctx.event("mode_switch", what="sma", roles=f.roles, current_a=current, schedule=f.schedule)
        yield from ctx.wait(f.settle_s)
        return {"current_a": current,
                "measured_current_a": {r: ctx.by_role[r].current_a for r in f.roles},
                "temperature_c": {r: ctx.by_role[r].temperature_c for r in f.roles}}


@dataclass(frozen=True, kw_only=True)
class StiffenEremLockFields(StepFields):
    method: str = spec("text", choices=("erem_lock",))
    roles: list | None = spec("roles", None, classes=("lock",), help="default: every lock servo")
    timeout_s: float = spec("number", 2.0, "s", 0.01, 60.0)
    settle_s: float = spec("number", 0.0, "s", 0.0, 600.0)


class StiffenEremLock(Stiffen):
    method = "erem_lock"
    Fields = StiffenEremLockFields

    def check(self, f: StiffenEremLockFields, c) -> StiffenEremLockFields:
        roles = f.roles or [d.role for d in c.bench.of_class("lock")]
        if not roles:
            raise c.error(f"bench {c.bench.name} has no lock servo", "method")
        return replace(f, roles=roles)

    def run(self, ctx, step, f: StiffenEremLockFields, bindings):
        locks = {r: ctx.by_role[r] for r in f.roles}
        for lk in locks.values():
            lk.lock()
        ctx.event("mode_switch", what="erem_lock", roles=f.roles, to="locked")
        yield from ctx.wait_until(lambda: all(lk.locked for lk in locks.values()), f.timeout_s, step,
                                  lambda: ", ".join(f"{r} locked={lk.locked}" for r, lk in locks.items()))
        yield from ctx.wait(f.settle_s)
        return {"locked": {r: lk.locked for r, lk in locks.items()}}


@dataclass(frozen=True, kw_only=True)
class StiffenPamFields(StepFields):
    method: str = spec("text", choices=("pam_cocontraction",))
    pressures: dict | None = spec("role_table", None, "Pa", classes=("regulator",), limit="pressure")
    delta_pa: float | None = spec("number", None, "Pa", 0.0, 9e5,
                                  help="added to every contractile regulator (roles pam:c*)")
    tolerance_pa: float = spec("number", 2000.0, "Pa", 1.0, 1e5)
    settle_s: float = spec("number", 0.5, "s", 0.0, 600.0)
    timeout_s: float = spec("number", 10.0, "s", 0.01, 3600.0)


class StiffenPam(Stiffen):
    method = "pam_cocontraction"
    Fields = StiffenPamFields

    def check(self, f: StiffenPamFields, c) -> None:
        if (f.pressures is None) == (f.delta_pa is None):
            raise c.error("give exactly one of 'pressures' or 'delta_pa'")
        if f.delta_pa is not None and not [d for d in c.bench.of_class("regulator") if d.role.startswith("pam:c")]:
            raise c.error("field delta_pa: bench has no contractile regulator (roles pam:c*)", "delta_pa")

    def run(self, ctx, step, f: StiffenPamFields, bindings):
        if f.pressures is not None:
            targets = dict(f.pressures)
        else:
            targets = {}
            for d in ctx.bench.of_class("regulator"):
                if d.role.startswith("pam:c"):
                    proxy = ctx.node.proxies[d.name]
                    base = (proxy.last_command or {}).get("pressure_setpoint", 0.0)
                    targets[d.role] = base + f.delta_pa
        pam_base = _pam_base(ctx)
        for r in targets:
            proxy = ctx.by_role[r]
            pam_base.setdefault(r, (proxy.last_command or {}).get("pressure_setpoint", 0.0))
        ctx.event("mode_switch", what="pam_cocontraction", pressures_pa=targets)
        return (yield from reach_pressures(ctx, step, targets, f.tolerance_pa, f.settle_s, f.timeout_s))


@dataclass(frozen=True, kw_only=True)
class ReleaseFields(StepFields):
    method: str = spec("text", "all", choices=("sma", "erem_lock", "pam_cocontraction", "tensions", "all"))
    roles: list | None = spec("roles", None, classes=("sma", "lock", "regulator", "loadcell", "motor"))
    until_temperature_c: float | None = spec("number", None, "degC", -50.0, 600.0,
                                             help="sma: wait until every released driver reads below this")
    timeout_s: float = spec("number", 60.0, "s", 0.01, 3600.0)
    settle_s: float = spec("number", 0.0, "s", 0.0, 3600.0)


class Release(StepType):
    """Undo stiffening (SMA off, locks open, PAM base pressures back) and stop tension loops."""

    type = "release"
    Fields = ReleaseFields

    def run(self, ctx, step, f: ReleaseFields, bindings):
        method = f.method
        done = {}
        if method in ("sma", "all"):
            done["sma"] = yield from self._sma(ctx, step, f)
        if method in ("erem_lock", "all"):
            done["erem_lock"] = yield from self._locks(ctx, step, f)
        pam_base = _pam_base(ctx)
        if method in ("pam_cocontraction", "all") and pam_base:
            base = dict(pam_base)
            pam_base.clear()
            ctx.event("mode_switch", what="pam_cocontraction", pressures_pa=base)
            yield from reach_pressures(ctx, step, base, 2000.0, 0.0, f.timeout_s)
            done["pam_cocontraction"] = sorted(base)
        if method in ("tensions", "all"):
            released = []
            for r, loop in list(ctx.tension_loops.items()):
                if f.roles is None or r in f.roles or loop.motor.entry.role in f.roles:
                    loop.stop()
                    del ctx.tension_loops[r]
                    released.append(r)
            done["tensions"] = released
        yield from ctx.wait(f.settle_s)
        return {"released": done}

    @staticmethod
    def _sma(ctx, step, f: ReleaseFields):
        """SMA drivers off (their heating monitors told), then optionally wait until they are cool."""
        smas = [r for r in (f.roles or [d.role for d in ctx.bench.of_class("sma")])
                if ctx.by_role[r].entry.device_class == "sma"]
        active = _sma_active(ctx)
        for r in smas:
            loop = ctx.sma_loops.pop(r, None)
            if loop is not None:
                loop.schedule.release(ctx.clock.now())
            ctx.by_role[r].off()
            monitor = active.pop(r, None)
            if monitor is not None:
                monitor.release(ctx.clock.now())
        if smas:
            ctx.event("mode_switch", what="sma", roles=smas, current_a=0.0)
        limit = f.until_temperature_c
        if limit is not None and smas:
            yield from ctx.wait_until(
                lambda: all((ctx.by_role[r].temperature_c or math.inf) < limit for r in smas), f.timeout_s,
                step, lambda: ", ".join(f"{r} {ctx.by_role[r].temperature_c} degC" for r in smas))
        return smas

    @staticmethod
    def _locks(ctx, step, f: ReleaseFields):
        """eREM locks open, waiting until each reads unlocked."""
        locks = [r for r in (f.roles or [d.role for d in ctx.bench.of_class("lock")])
                 if ctx.by_role[r].entry.device_class == "lock"]
        for r in locks:
            ctx.by_role[r].unlock()
        if locks:
            ctx.event("mode_switch", what="erem_lock", roles=locks, to="unlocked")
            yield from ctx.wait_until(lambda: all(ctx.by_role[r].locked is False for r in locks),
                                      f.timeout_s, step, lambda: "locks still locked")
        return locks
