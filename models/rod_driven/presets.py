"""Presets of the rod-driven robot.

``yang-sma``: paper 000's prototype, Table 2 values, with the unknowns calibrated on the 3 N tip-load
series (``models.rod_driven.calibration.calibrate(..., MEASURED_3N)``; report in
docs/validation/yang-sma.md).  ``yang-sma-table2``: Table 2 values only, uncalibrated (unknowns at
their assumed defaults, no lock calibration).
"""
from __future__ import annotations

import math

from .params import RodDrivenRobot


def _disk_mass_from_total(total_kg: float = 0.137) -> float:
    """Disk mass making the model's total mass equal the stated 137 g (§5.5), kg."""
    base = RodDrivenRobot()
    rho, seg_len, S = base.density_kg_m3, base.segment_length_m, base.segments
    backbone = rho * math.pi / 4 * base.backbone_diameter_m ** 2 * seg_len * S
    rods = rho * math.pi / 4 * base.rod_diameter_m ** 2 * seg_len * base.disks_per_module * sum(
        3 * (base.modules - m) for m in range(base.modules))
    return (total_kg - backbone - rods) / S


# Values fitted by calibration.calibrate(yang_sma_uncalibrated(), MEASURED_3N); see docs/validation/yang-sma.md.
CALIBRATED_3N = {
    "modulus_scale": 0.530523,
    "sma_extension_m": 0.254129,
    "sma_thermal.h_w_m2k": 68.2214,
    "sma_austenite_start_c": -59.9993,
    "friction_smoothing_m": 2.99999e-3,
}

_SOURCES = {
    "disk_mass_kg": "assumed, because Table 2's 5 g per disk gives a 173 g robot while §5.5 states 137 g: "
                    "disk mass set so the total is 137 g",
    "modulus_scale": "calibrated on the 3 N, 0 A deflection (287 mm, §5.5); docs/validation/yang-sma.md",
    "sma_extension_m": "calibrated on the 3 N heated series (l1/l2 = 1 assumed); docs/validation/yang-sma.md",
    "sma_thermal.h_w_m2k": "calibrated: effective h of Eq. (19) (Table 2's 6.3 W/m^2K gives 973 degC at 2 A)",
    "sma_austenite_start_c": "calibrated (ends at its -60 degC bound: the data want a transition that starts "
                             "at the first heating); docs/validation/yang-sma.md",
    "friction_smoothing_m": "calibrated: clamp pre-sliding width (ends at its 3 mm bound)",
}


def yang_sma_uncalibrated() -> RodDrivenRobot:
    """Table 2 values, disk mass from the 137 g total, unknowns at their assumed defaults."""
    return RodDrivenRobot(disk_mass_kg=_disk_mass_from_total())


def yang_sma() -> RodDrivenRobot:
    """Paper 000 prototype (Table 2) with the unknowns calibrated on the 3 N series, and the two-node SMA
    thermal model ``models.sma_thermal.YANG_SMA_THERMAL`` (the object the simulator's drivers use): its
    steady conductance is the calibrated h A, so the statics are those of the calibration."""
    import dataclasses

    from models.sma_thermal import YANG_SMA_THERMAL

    from .params import with_params  # not .calibration: that imports scipy.optimize (0.7 s)
    calibrated = with_params(yang_sma_uncalibrated(), CALIBRATED_3N)
    g_cal = calibrated.sma_thermal.conductance_w_k
    if abs(YANG_SMA_THERMAL.conductance_w_k - g_cal) > 1e-6 * g_cal:
        raise AssertionError(f"YANG_SMA_THERMAL's steady conductance {YANG_SMA_THERMAL.conductance_w_k:.6g} W/K "
                             f"differs from the calibrated h A {g_cal:.6g} W/K")
    return dataclasses.replace(calibrated, sma_thermal=YANG_SMA_THERMAL)


def yang_sma_table2() -> RodDrivenRobot:
    """Table 2 values as printed (5 g disks), no calibration."""
    return RodDrivenRobot()


PRESETS = {"yang-sma": yang_sma, "yang-sma-table2": yang_sma_table2}


def preset(name: str) -> RodDrivenRobot:
    """Robot of a named preset; KeyError names the known ones."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise KeyError(f"unknown rod-driven preset {name!r}; known: {', '.join(sorted(PRESETS))}") from None


def preset_sources(name: str) -> dict:
    """Field -> source for a preset: the dataclass citations overridden by the preset's own."""
    from .params import citations
    out = citations(preset(name))
    if name == "yang-sma":
        out.update(_SOURCES)
    return out


__all__ = ["yang_sma", "yang_sma_table2", "yang_sma_uncalibrated", "preset", "preset_sources", "PRESETS",
           "CALIBRATED_3N"]
