"""The events the host node raises for the runner (supervision, NMT, bus state), as one plain type.

Device proxies, the CANopen master and the tracker sources create them; the node collects them; the runner
reacts to them and writes them to ``events.jsonl``.  A module of its own so that the proxies need not import
the node that owns them.
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class NodeEvent:
    """Something the runner must know: ``kind`` is one of heartbeat_lost, heartbeat_back, emcy,
    state_change, reboot, bus_silence, nmt (ours), foreign_nmt (another host's), send_error, bus_error,
    bus_off, tracker_lost, tracker_back, ...; ``device`` the bench device name (or None)."""

    t: float
    kind: str
    device: str | None
    detail: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"t": round(self.t, 6), "type": self.kind, "device": self.device, **self.detail}
