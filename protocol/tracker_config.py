"""The ``[devices.tracker]`` table of a tracker the host reads itself (``driver = "natnet" | "ndi" | "qtm"``),
and the tracker <- base transform both the host and the simulator use.

    [[devices]]
    name = "tracker"
    class = "tracker"
    node = 0                       # unused on the bus (no CAN node), kept so roles and names stay unique
    role = "tracker"
    driver = "natnet"
    status_period_s = 0.01         # the stream's frame period: 100 Hz in Motive's camera settings
    [devices.tracker]
    server = "127.0.0.1"           # natnet: the Motive PC (its "Local Interface"); qtm: the QTM PC
    command_port = 1510            # natnet: Motive's command port (frames come back unicast to the client);
                                   # qtm: QTM's little-endian real-time port (default 22223)
    data_port = 1511               # natnet: Motive's data port
    local = "127.0.0.1"            # natnet: this PC's address on the tracker's network
    tip_body = 1                   # streamed rigid-body id (natnet, qtm: body index + 1; ndi: port handle order)
    base_body = 2                  # rigid body on the robot's base (0: none)
    base_markers_m = [[...], ...]  # the base body's markers in the robot's base frame, m (for registration)
    on_lost = "abort"              # "abort" | "hold": what a stale stream does to the run
    hold_timeout_s = 2.0           # hold: abort if the stream is not back within this time
    lost_after_periods = 3.0       # stale after this many frame periods without a frame
    serial_port = "/dev/ttyUSB0"   # ndi: the Aurora / Polaris on USB serial
    tool_roms = []                 # ndi (Polaris): the tools' .rom files
    [devices.tracker.frame]        # optional fixed registration: a base-frame point p is seen at s R p + o
    rotation_deg = [0, 0, 30]      # x-y-z angles about the fixed axes (R = Rz Ry Rx), degrees
    offset_m = [0.05, -0.02, 0.01] # the base origin in tracker coordinates, m
    scale = 1.0

Every value is checked with ``file:line`` errors (exit 2 on the CLI, nothing sent).
"""
from __future__ import annotations

import ipaddress
import math
from dataclasses import dataclass

import numpy as np

from protocol.toml_table import Table

ON_LOST = ("abort", "hold")


def euler_xyz_deg(angles) -> np.ndarray:
    """R = Rz(c) Ry(b) Rx(a) for ``angles = (a, b, c)`` in degrees (rotations about the fixed x, y, z axes)."""
    a, b, c = (math.radians(float(v)) for v in angles)
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return rz @ ry @ rx


def quaternion_of(r) -> tuple[float, float, float, float]:
    """(qx, qy, qz, qw) of a rotation matrix (qw >= 0)."""
    r = np.asarray(r, float).reshape(3, 3)
    w = math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    x = math.copysign(math.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2])) / 2.0, r[2, 1] - r[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - r[0, 0] + r[1, 1] - r[2, 2])) / 2.0, r[0, 2] - r[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - r[0, 0] - r[1, 1] + r[2, 2])) / 2.0, r[1, 0] - r[0, 1])
    return (x, y, z, w)


@dataclass(frozen=True)
class TrackerFrame:
    """A fixed tracker <- base transform: a base-frame point p is seen by the tracker at ``s R p + o``."""

    rotation: np.ndarray
    offset_m: np.ndarray
    scale: float = 1.0

    def to_base(self, p_tracker) -> np.ndarray:
        return self.rotation.T @ (np.asarray(p_tracker, float) - self.offset_m) / self.scale

    def to_tracker(self, p_base) -> np.ndarray:
        return self.scale * self.rotation @ np.asarray(p_base, float) + self.offset_m

    def as_dict(self) -> dict:
        return {"rotation": self.rotation.tolist(), "offset_m": self.offset_m.tolist(), "scale": self.scale}


@dataclass(frozen=True)
class HostTrackerConfig:
    driver: str
    period_s: float
    server: str
    command_port: int
    data_port: int
    local: str
    tip_body: int
    base_body: int
    base_markers_m: np.ndarray | None
    on_lost: str
    hold_timeout_s: float
    lost_after_periods: float
    serial_port: str
    tool_roms: tuple[str, ...]
    frame: TrackerFrame | None


def _address(t: Table, key: str, default: str) -> str:
    text = t.text(key, default)
    try:
        ipaddress.IPv4Address(text)
    except ValueError:
        raise t.error(key, f"{t.label}.{key}: {text!r} is not an IPv4 address") from None
    return text


def parse_tracker_config(bench, entry) -> HostTrackerConfig:
    """The validated ``[devices.tracker]`` of ``entry`` (FileError with file:line)."""
    t = Table(bench.source, ("devices", entry.index, "tracker"), entry.tracker)
    server = _address(t, "server", "127.0.0.1")
    command_port = t.integer("command_port", 22223 if entry.driver == "qtm" else 1510, 1, 65535)
    data_port = t.integer("data_port", 1511, 1, 65535)
    local = _address(t, "local", "127.0.0.1")
    tip_body = t.integer("tip_body", 1, 1, 65535)
    base_body = t.integer("base_body", 0, 0, 65535)
    if base_body == tip_body:
        raise t.error("base_body", f"{t.label}.base_body: {base_body} is the tip body too")
    base_markers = None
    raw = t.get("base_markers_m", None)
    if raw is not None:
        ok = isinstance(raw, list) and len(raw) >= 3 and all(
            isinstance(m, list) and len(m) == 3 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                       and math.isfinite(v) for v in m) for m in raw)
        if not ok:
            raise t.error("base_markers_m", f"{t.label}.base_markers_m: expected at least 3 points [x, y, z] in m")
        base_markers = np.array(raw, float)
        if np.linalg.matrix_rank(base_markers - base_markers.mean(axis=0), tol=1e-4) < 2:
            raise t.error("base_markers_m", f"{t.label}.base_markers_m: the markers are collinear (no rotation fit)")
        if base_body == 0:
            raise t.error("base_markers_m", f"{t.label}.base_markers_m: given without a base_body")
    on_lost = t.choice("on_lost", "abort", ON_LOST)
    hold = t.number("hold_timeout_s", 2.0, 0.0, 600.0)
    lost_after = t.number("lost_after_periods", 3.0, 1.0, 100.0)
    serial_port = t.text("serial_port", "-") if "serial_port" in entry.tracker else ""
    t.read.add("serial_port")
    roms = t.get("tool_roms", [])
    if not isinstance(roms, list) or not all(isinstance(r, str) and r for r in roms):
        raise t.error("tool_roms", f"{t.label}.tool_roms: expected a list of .rom file paths")
    frame = None
    if "frame" in entry.tracker:
        f = t.table("frame")
        rot = f.vector("rotation_deg", (0.0, 0.0, 0.0), 3)
        off = f.vector("offset_m", (0.0, 0.0, 0.0), 3)
        scale = f.number("scale", 1.0, 1e-3, 1e3)
        f.done()
        frame = TrackerFrame(euler_xyz_deg(rot), np.array(off), scale)
    t.done()
    if entry.driver == "ndi" and not serial_port:
        raise t.error((), f"{t.label}: an ndi tracker needs serial_port (e.g. /dev/ttyUSB0)")
    return HostTrackerConfig(entry.driver, entry.status_period_s, server, command_port, data_port, local, tip_body,
                             base_body, base_markers, on_lost, hold, lost_after, serial_port, tuple(roms), frame)
