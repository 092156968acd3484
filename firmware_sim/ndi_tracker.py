"""The simulator's NDI Aurora for a bench tracker with ``driver = "ndi"``: no CAN node, an Aurora on a pty.

The plant writes the tip into ``markers_true`` as for the CAN tracker.  ``attach_pty()`` (``vsbench sim``)
starts firmware_sim.ndi_aurora's emulator in this process and returns the pty's path; the host's NDI source
(scikit-surgerynditracker, another process) opens it as the Aurora's serial port.  Tool 1 is the tip sensor,
tool 2 a sensor fixed to the robot's base; both are seen in the field generator's frame, turned
``frame_rotation_deg`` and offset ``frame_offset_m`` from the base (firmware_sim.natnet_server's convention),
with white noise ``noise_m`` per axis.  The fault plan's ``stop`` mode makes every tool MISSING; ``nan``
the tip only.  Embedded runs (one process, simulated clock) have no serial line: use natnet there.
``[devices.model]``: noise_m, frame_rotation_deg, frame_offset_m.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_sim.params import Table
from firmware_sim.tracker import TrackerFirmware
from protocol.tracker_config import euler_xyz_deg, parse_tracker_config, quaternion_of


@dataclass(frozen=True)
class NdiModel:
    marker_count: int = 1
    noise_m: float = 0.48e-3            # assumed: Aurora 6DOF sensor, 0.48 mm RMS (NDI's cube volume figure)
    frame_rotation_deg: tuple = (0.0, 0.0, 0.0)
    frame_offset_m: tuple = (0.0, 0.0, 0.0)
    stream_on_boot: bool = True

    @classmethod
    def parse(cls, t: Table) -> NdiModel:
        return cls(noise_m=t.number("noise_m", 0.48e-3, 0.0, 0.1),
                   frame_rotation_deg=t.vector("frame_rotation_deg", (0.0, 0.0, 0.0), 3),
                   frame_offset_m=t.vector("frame_offset_m", (0.0, 0.0, 0.0), 3))


class NdiTrackerFirmware(TrackerFirmware):
    """Holds the tracker's truth for the plant and serves it as an Aurora; sends nothing on the CAN bus."""

    serves = "ndi"         # what vsbench sim starts for it

    def __init__(self, entry, spec, codec, rng, model, t0: float = 0.0, *, bench=None) -> None:
        self.host_config = parse_tracker_config(bench, entry)
        super().__init__(entry, spec, codec, rng, model, t0)
        self.rotation = euler_xyz_deg(model.frame_rotation_deg)
        self.offset_m = np.array(model.frame_offset_m)
        self._noise_rng = np.random.default_rng(rng.integers(2**32))   # the emulator's thread draws its own
        self.aurora = None

    def attach_pty(self) -> str:
        from firmware_sim.ndi_aurora import AuroraEmulator

        self.aurora = AuroraEmulator(self.tool_poses)
        return self.aurora.path

    def tool_poses(self) -> list:
        """[(q (qw, qx, qy, qz), position mm) or None] of the tip and base tools, now (the emulator's thread)."""
        tip = np.array(self.markers_true[0], float)     # a copy: the plant writes the row on the simulator's thread
        mode = self.sensor.mode
        if mode == "stop":
            return [None, None]
        qx, qy, qz, qw = quaternion_of(self.rotation)
        q = (qw, qx, qy, qz)

        def seen(p):
            return tuple(1e3 * (self.rotation @ p + self.offset_m + self._noise_rng.normal(0.0, self.model.noise_m, 3)))
        tip_pose = None if mode == "nan" or not np.all(np.isfinite(tip)) else (q, seen(tip))
        return [tip_pose, (q, seen(np.zeros(3)))]

    def _queue(self, t: float, kind: str, **signals) -> None:
        """Not a CAN node: no heartbeat, status or EMCY frame ever leaves."""

    def tick(self, t: float, dt: float) -> None:
        """Nothing to do on the simulator's substeps: the emulator reads the truth when the host asks (TX)."""

    def next_wake(self, t: float) -> float:
        return float("inf")

    def close(self) -> None:
        if self.aurora is not None:
            self.aurora.close()


def link_serial_port(link: str, pty_path: str) -> None:
    """Make ``link`` (the bench's serial_port) a symbolic link to the emulator's pty.  A path that exists and
    is not such a link (a real serial device, a file) is never replaced: OSError."""
    import os

    if os.path.lexists(link):
        if not (os.path.islink(link) and os.readlink(link).startswith("/dev/pts/")):
            raise OSError(f"{link} exists and is not a link to a pty: not replaced (is a real Aurora plugged in?)")
        os.unlink(link)
    os.symlink(pty_path, link)


def unlink_serial_port(link: str, pty_path: str) -> None:
    """Remove ``link`` if it still points to ``pty_path``."""
    import os

    if os.path.islink(link) and os.readlink(link) == pty_path:
        os.unlink(link)
