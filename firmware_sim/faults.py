"""Fault injection, per run: from a bench's ``[faults]`` table, a ``--faults FILE`` or a dict.

    [faults]
    time_base = "simulator"     # fault times from the simulator's start (default) or "host_start": from
                                # the first NMT START the simulator receives (a fault lands at the same
                                # point of the run however long the host takes to start and arm)
    drop_rate = 0.01            # probability that any frame the simulator sends is lost
    delay_s = 0.002             # extra latency of every frame, s
    jitter_s = 0.001            # plus a uniform 0..jitter_s, s (frames may reorder, as on a loaded bus)
    [[faults.silence]]          # every device stops sending (bus cable pulled)
    start_s = 5.0
    end_s = 6.0
    [[faults.reboot]]           # the device reboots (BOOT -> PREOP, REBOOTED EMCY) at this time
    device = "rod11"
    at_s = 3.0
    [[faults.sensor]]           # stuck | nan | noise (noise_std in the sensor's SI unit) | stop (trackers)
    device = "lc11"
    mode = "noise"
    start_s = 2.0
    end_s = 2.5                 # default: to the end of the run
    noise_std = 0.5
    [[faults.saturation]]       # the actuator's output is capped at fraction x full scale
    device = "sma1"
    start_s = 1.0
    end_s = 4.0
    fraction = 0.3
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from firmware_sim.params import Table
from protocol.tomlfile import FileError, TomlFile

SENSOR_MODES = ("stuck", "nan", "noise", "stop")   # stop: a tracker's stream stops (trackers only)
TIME_BASES = ("simulator", "host_start")
SENSOR_CLASSES = ("loadcell", "daq", "tracker", "regulator")


@dataclass(frozen=True)
class FaultEvent:
    t: float
    kind: str              # "reboot", "sensor", "saturation"
    device: str
    mode: str | None = None
    value: float = 0.0     # noise_std or fraction; < 0 means "end of the fault"


@dataclass(frozen=True)
class FaultPlan:
    drop_rate: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    silence: tuple[tuple[float, float], ...] = ()
    events: tuple[FaultEvent, ...] = field(default_factory=tuple)
    time_base: str = "simulator"    # "simulator" | "host_start" (see the module docstring)

    @property
    def active(self) -> bool:
        return bool(self.drop_rate or self.delay_s or self.jitter_s or self.silence or self.events)

    def silent(self, t: float) -> bool:
        return any(a <= t < b for a, b in self.silence)

    @classmethod
    def parse(cls, table: Table, devices: dict) -> "FaultPlan":
        """``devices``: name -> device class (to check names and what each fault applies to)."""
        time_base = table.choice("time_base", "simulator", TIME_BASES)
        drop = table.number("drop_rate", 0.0, 0.0, 1.0)
        delay = table.number("delay_s", 0.0, 0.0, 1.0)
        jitter = table.number("jitter_s", 0.0, 0.0, 1.0)
        silence = []
        for w in table.tables("silence"):
            a = w.number("start_s", None, 0.0)
            b = w.number("end_s", None, a)
            w.done()
            silence.append((a, b))
        events: list[FaultEvent] = []

        def device(w: Table, allowed: tuple[str, ...] | None = None) -> str:
            name = w.text("device", None)
            if name not in devices:
                raise w.error("device", f"{w.label}.device: no device {name!r} on this bench "
                                        f"(devices: {', '.join(devices)})")
            if allowed and devices[name] not in allowed:
                raise w.error("device", f"{w.label}.device: {name} is a {devices[name]}; this fault applies to "
                                        f"{', '.join(allowed)}")
            return name

        for w in table.tables("reboot"):
            name = device(w)
            events.append(FaultEvent(w.number("at_s", None, 0.0), "reboot", name))
            w.done()
        for w in table.tables("sensor"):
            name = device(w, SENSOR_CLASSES)
            mode = w.choice("mode", None, SENSOR_MODES)
            if mode == "stop" and devices[name] != "tracker":
                raise w.error("mode", f"{w.label}.mode: 'stop' is a tracker's stream stopping; {name} is a "
                                      f"{devices[name]}")
            a = w.number("start_s", None, 0.0)
            b = w.number("end_s", math.inf, a)
            std = w.number("noise_std", 0.0 if mode != "noise" else None, 0.0)
            w.done()
            events.append(FaultEvent(a, "sensor", name, mode, std))
            if math.isfinite(b):
                events.append(FaultEvent(b, "sensor", name, None, 0.0))
        for w in table.tables("saturation"):
            name = device(w, ("motor", "regulator", "sma", "lock", "daq"))
            a = w.number("start_s", None, 0.0)
            b = w.number("end_s", math.inf, a)
            frac = w.number("fraction", None, 0.0, 1.0)
            w.done()
            events.append(FaultEvent(a, "saturation", name, None, frac))
            if math.isfinite(b):
                events.append(FaultEvent(b, "saturation", name, None, -1.0))
        table.done()
        events.sort(key=lambda e: e.t)
        return cls(drop, delay, jitter, tuple(silence), tuple(events), time_base)


def plan_from(source, bench, devices: dict) -> FaultPlan:
    """A FaultPlan from: None (the bench's [faults]), a FaultPlan, a dict, or a TOML path with [faults]."""
    if isinstance(source, FaultPlan):
        return source
    if source is None:
        return FaultPlan.parse(Table(bench.source, ("faults",), bench.faults), devices)
    if isinstance(source, dict):
        return FaultPlan.parse(Table(None, ("faults",), source), devices)
    doc = TomlFile.load(source)
    for key in doc.data:
        if key != "faults":
            raise doc.error((key,), f"unknown section {key!r} in a faults file (expected [faults])")
    if "faults" not in doc.data:
        raise FileError(doc.path, 1, "a faults file needs a [faults] table")
    return FaultPlan.parse(Table(doc, ("faults",), doc.data["faults"]), devices)
