"""Sensor proxies: load cell (force N) and tracker (marker positions m, base frame)."""
from __future__ import annotations

from host.devices.base import DeviceProxy


class LoadcellProxy(DeviceProxy):
    device_class = "loadcell"

    def tare(self, averaging: int = 1) -> None:
        self.send_command(action=1, averaging=int(averaging))

    @property
    def force_n(self) -> float | None:
        return self.status.get("force")


class TrackerProxy(DeviceProxy):
    """Keeps the latest valid position of each marker: ``markers[i] = (t, (x, y, z))``."""

    device_class = "tracker"

    def __init__(self, entry, node) -> None:
        super().__init__(entry, node)
        self.markers: dict[int, tuple[float, tuple[float, float, float]]] = {}
        self._marker_columns: dict = {None: self.name}     # marker -> its x, y, z column names (None: the device)

    def on_status(self, s: dict, t: float) -> None:
        if int(s.get("valid", 0)):
            self.markers[int(s["marker"])] = (t, (float(s["x"]), float(s["y"]), float(s["z"])))

    def position(self, marker: int = 0) -> tuple[float, float, float] | None:
        entry = self.markers.get(marker)
        return None if entry is None else entry[1]

    def marker_age(self, marker: int, now: float) -> float:
        entry = self.markers.get(marker)
        return float("inf") if entry is None else now - entry[0]

    def stream(self, on: bool = True) -> None:
        self.send_command(streaming=1 if on else 0)

    def columns(self) -> list[tuple[str, str]]:
        out = [(f"{self.name}.state", "")]
        for m in sorted(self.markers) or [0]:
            out += [(f"{self.name}.m{m}.x", "m"), (f"{self.name}.m{m}.y", "m"), (f"{self.name}.m{m}.z", "m")]
        return out

    def row(self) -> dict:
        """The state, then x, y, z of every marker (in the order markers were first seen)."""
        name = self.name
        columns = self._marker_columns
        if columns.get(None) != name:
            columns.clear()
            columns[None] = name
        values = {f"{name}.state": self.state or ""}
        for m, (_, xyz) in self.markers.items():
            keys = columns.get(m)
            if keys is None:
                keys = columns[m] = (f"{name}.m{m}.x", f"{name}.m{m}.y", f"{name}.m{m}.z")
            values.update(zip(keys, xyz))
        return values
