"""What the page draws for a bench: the plot groups (signals by quantity) and the device list."""
from __future__ import annotations

# (title, unit, device class, signal names); a group appears when the bench has one of its devices
PLOT_GROUPS = (
    ("tensions", "N", "loadcell", ("force",)),
    ("positions", "m", "motor", ("position",)),
    ("pressures", "Pa", "regulator", ("pressure",)),
    ("currents", "A", "motor", ("current",)),
    ("currents", "A", "sma", ("current",)),
    ("temperatures", "degC", "sma", ("temperature",)),
    ("locks", "rad", "lock", ("position",)),
    ("DAQ inputs", "V", "daq", ("ai0", "ai1", "ai2", "ai3", "ai4", "ai5", "ai6", "ai7")),
)
TRACKER_MARKERS_SHOWN = 2      # plotted markers of the first tracker (x, y, z each); all are drawn in 3D


def plot_groups(bench) -> list[dict]:
    """``[{"title", "unit", "columns": ["<device>.<signal>", ...]}]`` in PLOT_GROUPS order, groups of the same
    title merged; the tracker's markers last (``tracker.m0.x`` ...)."""
    groups: dict[str, dict] = {}
    for title, unit, cls, signals in PLOT_GROUPS:
        cols = [f"{d.name}.{s}" for d in bench.of_class(cls) for s in signals]
        if cols:
            groups.setdefault(title, {"title": title, "unit": unit, "columns": []})["columns"].extend(cols)
    trackers = bench.of_class("tracker")
    if trackers:
        t = trackers[0]
        cols = [f"{t.name}.m{m}.{a}" for m in range(TRACKER_MARKERS_SHOWN) for a in "xyz"]
        groups["tracker"] = {"title": "tracker markers", "unit": "m", "columns": cols}
    return list(groups.values())


def device_list(bench) -> list[dict]:
    return [{"name": d.name, "class": d.device_class, "node": d.node, "role": d.role,
             "heartbeat_period_s": d.heartbeat_period_s} for d in bench.devices]


def meta(bench, mode: str, **extra) -> dict:
    """The page's static description of a source: mode ("run", "bus", "replay"), bench, devices, plots."""
    return {"mode": mode, "bench": bench.name, "robot": bench.robot, "devices": device_list(bench),
            "plots": plot_groups(bench), **extra}
