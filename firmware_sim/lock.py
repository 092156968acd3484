"""Lock servo, EMAX ES08MAII-like: the horn travels at a fixed speed between the unlocked and locked
angles; ``locked`` once at the locked angle.  If a commanded move has not finished within
``lock_timeout`` (e.g. a jammed cam, injected as saturation 0) the device latches LOCK_TIMEOUT.
Safe state: holds its position (the servo is unpowered in place)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_sim.base import Firmware
from firmware_sim.params import Table


@dataclass(frozen=True)
class LockModel:
    speed_rad_s: float = 10.47        # ES08MAII: 0.10 s / 60 deg at 4.8 V (EMAX datasheet class)
    unlocked_rad: float = 0.0         # assumed cam angles
    locked_rad: float = 1.5708        # assumed 90 deg cam travel -> 0.15 s

    @classmethod
    def parse(cls, t: Table) -> "LockModel":
        return cls(speed_rad_s=t.number("speed_rad_s", 10.47, 0.01, 100.0),
                   unlocked_rad=t.number("unlocked_rad", 0.0, -3.14, 3.14),
                   locked_rad=t.number("locked_rad", 1.5708, -3.14, 3.14))


class LockFirmware(Firmware):
    device_class = "lock"
    is_actuator = True

    def _init_physics(self) -> None:
        self.position_rad = self.model.unlocked_rad

    def _reset_physics_outputs(self) -> None:
        self.commanded = False
        self.target_rad = self.position_rad
        self.move_started = None
        self.powered = False

    def safe_state(self) -> None:
        self.powered = False
        self.target_rad = self.position_rad
        self.move_started = None

    @property
    def locked(self) -> bool:
        return abs(self.position_rad - self.model.locked_rad) < 0.02

    @property
    def moving(self) -> bool:
        return self.powered and abs(self.target_rad - self.position_rad) > 1e-9

    def apply_command(self, t: float, s: dict) -> None:
        self.commanded = bool(s["lock"])
        self.target_rad = self.model.locked_rad if self.commanded else self.model.unlocked_rad
        self.powered = True
        self.move_started = t

    def physics(self, t: float, dt: float) -> None:
        if not self.moving:
            self.move_started = None
            return
        speed, _ = self.saturate(self.model.speed_rad_s, self.model.speed_rad_s)
        err = self.target_rad - self.position_rad
        self.position_rad += max(-speed * dt, min(speed * dt, err))
        if self.move_started is not None and t - self.move_started > self.config["lock_timeout"] and self.moving:
            self.raise_fault(t, "LOCK_TIMEOUT", detail=self.pid("lock_timeout"), value=self.position_rad)

    def physics_wake(self, t: float) -> float:
        # at rest (not moving, no move timed): physics changes nothing until a command or a fault
        return math.inf if not self.moving and self.move_started is None else t

    def send_status(self, t: float) -> None:
        self._queue(t, "STATUS", position=self.position_rad, locked=int(self.locked), moving=int(self.moving),
                    commanded=int(self.commanded))

    def describe(self) -> dict:
        return {**super().describe(), "position_rad": self.position_rad, "locked": self.locked}
