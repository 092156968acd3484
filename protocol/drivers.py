"""Which driver may speak for which device class of a bench entry (``driver = "..."``).

``vsbench`` is the project's own protocol (``bench.dbc``) for the lab's own boards and exists for every
class; the others are commercial devices reached through a library: CiA 402 drives and CiA 401 I/O
modules through ``canopen``, position trackers through their vendors' streaming protocols.  The bench
loader refuses a driver not listed for the entry's class, naming the file and line.
"""
from __future__ import annotations

ALL_CLASSES = ("motor", "daq", "loadcell", "regulator", "sma", "lock", "tracker")

DRIVERS: dict[str, tuple[str, ...]] = {
    "vsbench": ALL_CLASSES,
    "cia402": ("motor",),
    "cia401": ("daq", "loadcell", "regulator", "sma"),
    "natnet": ("tracker",),      # OptiTrack Motive's NatNet stream (UDP, unicast)
    "ndi": ("tracker",),         # NDI Aurora / Polaris over USB serial (scikit-surgerynditracker)
    "qtm": ("tracker",),         # Qualisys Track Manager's real-time protocol (qtm-rt)
}

DEFAULT_DRIVER = "vsbench"
CANOPEN_DRIVERS = ("cia402", "cia401")
HOST_TRACKER_DRIVERS = ("natnet", "ndi", "qtm")   # trackers that are no CAN node: the host reads them directly


def drivers_for(device_class: str) -> list[str]:
    """The driver names a bench entry of ``device_class`` may name."""
    return sorted(name for name, classes in DRIVERS.items() if device_class in classes)
