"""The simulator's Qualisys for a bench tracker with ``driver = "qtm"``: no CAN node, a QTM real-time server.

Like firmware_sim.ndi_tracker (the plant's tip and the robot's base seen in a frame turned
``frame_rotation_deg`` and offset ``frame_offset_m`` from the base, white noise ``noise_m``), but served by
firmware_sim.qtm_server on 127.0.0.1 TCP as 6DOF bodies 1 (tip) and 2 (base) at the entry's status period.
``attach_tcp(port)`` (``vsbench sim``) starts it.  Embedded runs have no QTM: use natnet there.
"""
from __future__ import annotations

from firmware_sim.ndi_tracker import NdiModel, NdiTrackerFirmware


class QtmModel(NdiModel):
    """[devices.model] of a simulated QTM: noise_m, frame_rotation_deg, frame_offset_m."""


class QtmTrackerFirmware(NdiTrackerFirmware):
    serves = "qtm"

    def attach_tcp(self, port: int | None = None) -> int:
        """Serve on 127.0.0.1 TCP (the bench's command_port unless ``port``); returns the port bound."""
        from firmware_sim.qtm_server import QtmServer

        self.server = QtmServer(self.body_poses, 1.0 / self.entry.status_period_s,
                                self.host_config.command_port if port is None else port)
        return self.server.port

    def body_poses(self) -> list:
        """[(x, y, z mm, 9 rotation floats column by column) or None] of the tip and base bodies, now."""
        rot = tuple(float(v) for v in self.rotation.flatten(order="F"))
        return [None if p is None else (*p[1], *rot) for p in self.tool_poses()]

    def close(self) -> None:
        server = getattr(self, "server", None)
        if server is not None:
            server.close()
