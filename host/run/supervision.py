"""Supervision: which node events abort a run, and the reason written to summary.json.

Any latching fault, a refused command that left a device out of OPERATIONAL, a lost heartbeat, a reboot,
bus silence or bus-off, a lost tracker stream (when the bench says abort), an unexpected state change, or
another host's NMT STOP/RESET/PREOP aborts the run; everything else is only logged.
"""
from __future__ import annotations

ABORT_EMCY = {"OUT_OF_RANGE", "WRONG_STATE", "CONFIG_REJECTED", "REBOOTED"}   # plus every latching fault


class RunAborted(Exception):
    """The run stops here (safely): ``reason`` goes to summary.json, ``code`` is the exit status."""

    def __init__(self, reason: str, code: int = 1) -> None:
        super().__init__(reason)
        self.reason, self.code = reason, code


def abort_reason(ev) -> str | None:
    """Why the node event ``ev`` (``host.events.NodeEvent``) aborts a running sequence, or None."""
    d = ev.detail
    if ev.kind == "foreign_nmt" and d.get("command") in ("STOP", "RESET", "PREOP"):
        return f"operator stop: NMT {d['command']} from another host"
    if ev.kind == "emcy":
        return _emcy_reason(ev)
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


def _emcy_reason(ev) -> str | None:
    d = ev.detail
    if d.get("fault") == "WRONG_STATE" and d.get("state") in ("STOPPED", "FAULT", "PREOP"):
        return f"{ev.device} left OPERATIONAL: now {d.get('state')} (it refused a command: WRONG_STATE)"
    if d.get("latching") or d.get("fault") in ABORT_EMCY:
        return f"fault on {ev.device}: {d.get('fault')} (EMCY, state {d.get('state')}, value {d.get('value')})"
    return None


def sensor_abort_reason(ev: dict) -> str:
    """The abort reason of a background loop's event flagged ``abort`` (a sensor problem)."""
    return f"sensor problem on {ev['device']}: {ev['status']} ({ev['detail']})"
