"""Which simulator firmware class plays a bench entry with a CANopen driver."""
from __future__ import annotations

from firmware_sim.motor import DcMotorModel


def canopen_config(entry):
    """The entry's ``[devices.canopen]`` table (``CanopenConfig``; the bench loader requires one)."""
    cfg = getattr(entry, "canopen", None)
    if cfg is None:
        raise ValueError(f"device {entry.name}: driver {entry.driver!r} needs a [devices.canopen] table")
    return cfg


def canopen_firmware_class(entry, model):
    """The firmware class for ``entry.driver`` ("cia402" or "cia401") over the entry's class physics."""
    driver = entry.driver
    if driver == "cia402":
        from firmware_sim.canopen.cia402 import Cia402DcDrive, Cia402StepperDrive

        return Cia402DcDrive if isinstance(model, DcMotorModel) else Cia402StepperDrive
    if driver == "cia401":
        from firmware_sim.canopen.cia401 import CHANNEL_CLASSES

        if entry.device_class not in CHANNEL_CLASSES:
            raise ValueError(f"device {entry.name}: a {entry.device_class} cannot sit on a CiA 401 module "
                             f"(known: {', '.join(CHANNEL_CLASSES)})")
        return CHANNEL_CLASSES[entry.device_class]
    raise ValueError(f"device {entry.name}: driver {driver!r} has no simulator firmware")
