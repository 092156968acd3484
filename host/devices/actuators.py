"""Actuator proxies: motor, SMA driver, pressure regulator, lock servo, DAQ outputs.

Every command is checked on the host against the device's configured limits (bench initial config or
the spec default) before anything is sent; a bad value raises :class:`CommandError`.
"""
from __future__ import annotations

from host.devices.base import CommandError, DeviceProxy

MOTOR_MODES = {"DISABLE": 0, "POSITION": 1, "VELOCITY": 2, "CURRENT": 3}


class MotorProxy(DeviceProxy):
    """Slider/carriage motor: position (m), velocity (m/s), current (A)."""

    device_class = "motor"
    actuator = True

    def __init__(self, entry, node) -> None:
        super().__init__(entry, node)
        self._seq = 0

    def _send(self, mode: str, **value) -> None:
        self.send_command(mode=MOTOR_MODES[mode], seq=self._seq, **value)
        self._seq = (self._seq + 1) & 0xFF

    def position_limits(self) -> tuple[float, float]:
        return self.param("position_min"), self.param("position_max")

    def move_to(self, position_m: float) -> None:
        lo, hi = self.position_limits()
        self._send("POSITION", position_setpoint=self.check_range("position_setpoint", position_m, lo, hi, "m"))

    def set_velocity(self, velocity_m_s: float) -> None:
        vmax = self.param("max_velocity")
        self._send(
            "VELOCITY", velocity_setpoint=self.check_range("velocity_setpoint", velocity_m_s, -vmax, vmax, "m/s")
        )

    def set_current(self, current_a: float) -> None:
        imax = self.param("max_current")
        self._send("CURRENT", current_setpoint=self.check_range("current_setpoint", current_a, -imax, imax, "A"))

    def disable(self) -> None:
        self._send("DISABLE")

    def safe(self) -> None:
        self.set_velocity(0.0)

    @property
    def position(self) -> float | None:
        return self.status.get("position")

    @property
    def force_target_position(self) -> float | None:
        cmd = self.last_command or {}
        return cmd.get("position_setpoint")


class SmaProxy(DeviceProxy):
    """SMA current driver: current (A), temperature (degC)."""

    device_class = "sma"
    actuator = True

    def set_current(self, current_a: float) -> None:
        imax = self.param("max_current")
        i = self.check_range("current_setpoint", current_a, 0.0, imax, "A")
        self.send_command(current_setpoint=i, enable=1 if i > 0 else 0)

    def off(self) -> None:
        self.send_command(current_setpoint=0.0, enable=0)

    def safe(self) -> None:
        self.off()

    @property
    def temperature_c(self) -> float | None:
        return self.status.get("temperature")

    @property
    def current_a(self) -> float | None:
        return self.status.get("current")


class RegulatorProxy(DeviceProxy):
    """Pressure regulator: gauge pressure (Pa)."""

    device_class = "regulator"
    actuator = True

    def set_pressure(self, pressure_pa: float) -> None:
        pmax = self.param("max_pressure")
        self.send_command(pressure_setpoint=self.check_range("pressure_setpoint", pressure_pa, 0.0, pmax, "Pa"),
                          vent=0)

    def vent(self) -> None:
        self.send_command(pressure_setpoint=0.0, vent=1)

    def safe(self) -> None:
        # the device's own safe state holds or vents as configured; the host asks for its present setpoint
        if self.last_command is None:
            return
        if self.param("safe_vent") >= 0.5:
            self.vent()

    @property
    def pressure_pa(self) -> float | None:
        return self.status.get("pressure")


class LockProxy(DeviceProxy):
    """Lock servo: lock()/unlock(); ``locked`` from its status."""

    device_class = "lock"
    actuator = True

    def lock(self) -> None:
        self.send_command(lock=1)

    def unlock(self) -> None:
        self.send_command(lock=0)

    @property
    def locked(self) -> bool | None:
        v = self.status.get("locked")
        return None if v is None else bool(v)


class DaqProxy(DeviceProxy):
    """DAQ card: analog inputs ai0..ai7 (V), outputs ao0..ao3 (V)."""

    device_class = "daq"
    actuator = True

    def set_outputs(self, volts) -> None:
        values = list(volts) + [0.0] * (4 - len(volts))
        if len(values) != 4:
            raise CommandError(f"{self.name}: at most 4 analog outputs, got {len(volts)}")
        self.send_command(**{f"ao{i}": self.check_range(f"ao{i}", v, -10.0, 10.0, "V") for i, v in enumerate(values)})

    def safe(self) -> None:
        if self.last_command is not None:
            self.set_outputs([0.0] * 4)

    def analog_input(self, index: int) -> float | None:
        key = f"ai{index}"
        return self.status.get(key, self.status2.get(key))
