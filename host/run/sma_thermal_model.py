"""The thermal model a host schedules and estimates an SMA driver with.

A bench whose SMA drivers name ``thermal_preset`` in ``[devices.model]`` (e.g. ``"yang-sma"``) gets that
preset's one-node equivalent (``models.sma_thermal.TwoNodeSmaThermal.one_node_equivalent``: Eq. 19 exact
at steady state, the wire's fast time constant); otherwise paper 000's Table 2 one-node model, as
before.  The host knows only what the bench file states, never the simulator's objects.
"""
from __future__ import annotations

from models.sma_thermal import PRESETS, SmaThermalParams


def sma_host_thermal(bench, roles) -> SmaThermalParams:
    """One-node thermal model for the SMA drivers of ``roles`` (the first one naming a preset wins; drivers
    naming different presets in one step are refused with ValueError)."""
    names = {d.model.get("thermal_preset") for d in bench.of_class("sma") if d.role in set(roles)}
    names.discard(None)
    if len(names) > 1:
        raise ValueError(f"SMA drivers {', '.join(roles)} name different thermal presets: {', '.join(sorted(names))}")
    if not names:
        return SmaThermalParams()
    return PRESETS[names.pop()].one_node_equivalent()
