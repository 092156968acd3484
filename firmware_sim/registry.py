"""Device class -> firmware, with its ``[devices.model]`` table validated (file:line errors)."""
from __future__ import annotations

import numpy as np

from firmware_sim.daq import DaqFirmware, DaqModel
from firmware_sim.loadcell import LoadCellFirmware, LoadCellModel
from firmware_sim.lock import LockFirmware, LockModel
from firmware_sim.motor import DcMotorFirmware, DcMotorModel, StepperFirmware, parse_motor_model
from firmware_sim.params import Table
from firmware_sim.regulator import RegulatorFirmware, RegulatorModel
from firmware_sim.sma import SmaDriverFirmware, SmaDriverModel
from firmware_sim.tracker import TrackerFirmware, TrackerModel

PARSERS = {"motor": parse_motor_model, "daq": DaqModel.parse, "loadcell": LoadCellModel.parse,
           "regulator": RegulatorModel.parse, "sma": SmaDriverModel.parse, "lock": LockModel.parse,
           "tracker": TrackerModel.parse}
FIRMWARE = {"daq": DaqFirmware, "loadcell": LoadCellFirmware, "regulator": RegulatorFirmware,
            "sma": SmaDriverFirmware, "lock": LockFirmware, "tracker": TrackerFirmware}


def make_firmware(bench, entry, spec, codec, seed: int, t0: float = 0.0):
    """The firmware object of one bench device; its RNG stream depends only on (seed, device index)."""
    table = Table(bench.source, ("devices", entry.index, "model"), entry.model)
    driver = getattr(entry, "driver", "vsbench")
    host_side = None
    if driver == "natnet":
        from firmware_sim.natnet_tracker import NatNetModel, NatNetTrackerFirmware
        host_side = (NatNetModel, NatNetTrackerFirmware)
    elif driver == "ndi":
        from firmware_sim.ndi_tracker import NdiModel, NdiTrackerFirmware
        host_side = (NdiModel, NdiTrackerFirmware)
    elif driver == "qtm":
        from firmware_sim.qtm_tracker import QtmModel, QtmTrackerFirmware
        host_side = (QtmModel, QtmTrackerFirmware)
    model = host_side[0].parse(table) if host_side else PARSERS[entry.device_class](table)
    table.done()
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(entry.index)]))
    if host_side:
        return host_side[1](entry, spec, codec, rng, model, t0, bench=bench)
    if getattr(entry, "driver", "vsbench") in ("cia402", "cia401"):     # a CANopen device: its own firmware
        from firmware_sim.canopen.factory import canopen_firmware_class

        cls = canopen_firmware_class(entry, model)
    elif entry.device_class == "motor":
        cls = DcMotorFirmware if isinstance(model, DcMotorModel) else StepperFirmware
    else:
        cls = FIRMWARE[entry.device_class]
    return cls(entry, spec, codec, rng, model, t0)
