"""How the live view builds a bench's plant to draw the model's backbone from measured signals.

The view (``host.view``) does not import the simulator; the commands that start it (``vsbench view``,
``vsbench run --view``) are composition roots and hand it this builder: the bench's simulated firmware
objects (never stepped, never on a bus) and the plant over them, the same model the simulator solves.
"""
from __future__ import annotations


def build_plant(bench) -> tuple[dict, object]:
    """(firmware objects by device name, plant) of ``bench``, for re-solving the model at measured values."""
    from firmware_sim.plant import make_plant
    from firmware_sim.registry import make_firmware
    from protocol.codec import get_codec
    from protocol.spec import load_spec

    spec, codec = load_spec(), get_codec()
    devices = {e.name: make_firmware(bench, e, spec, codec, 0) for e in bench.devices}
    return devices, make_plant(bench, devices)


def install() -> None:
    """Give the view this builder."""
    from host.view.shape import use_plant_builder

    use_plant_builder(build_plant)
