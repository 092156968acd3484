"""Parameters of the SMA-locked rod-driven robot (paper 000), SI units.

Every field carries its source in ``metadata["source"]``: a table/equation of paper 000, or
"assumed, because ..." / "calibrated, ..." for values the paper does not give.  ``citations(robot)``
returns them all; tests check that none is missing.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields

from models.sma_thermal import SmaThermalParams


def _p(default, source: str):
    return field(default=default, metadata={"source": source})


@dataclass(frozen=True)
class RodDrivenRobot:
    """Geometry, materials and lock chain of an M-module, N-disk rod-driven robot."""

    modules: int = _p(2, "paper 000 §4.1 (two modules)")
    disks_per_module: int = _p(11, "paper 000 §4.1, Eq. (3) (T_{1,1}..T_{1,11})")
    segment_length_m: float = _p(0.040, "paper 000 Table 2 (l = 40 mm)")
    youngs_modulus_pa: float = _p(160e9, "paper 000 Table 2 (E, NiTi)")
    modulus_scale: float = _p(1.0, "calibrated: effective-modulus factor on E (1.0 = Table 2 value)")
    backbone_inertia_m4: float = _p(0.78e-12, "paper 000 Table 2 (I_ba = 0.78 mm^4)")
    rod_inertia_m4: float = _p(0.25e-12, "paper 000 Table 2 (I_ro = 0.25 mm^4)")
    backbone_diameter_m: float = _p(2.0e-3, "paper 000 Table 2 (d_ba)")
    rod_diameter_m: float = _p(1.5e-3, "paper 000 Table 2 (d_ro)")
    density_kg_m3: float = _p(6500.0, "paper 000 Table 2 (rho = 6.5 g/cm^3)")
    disk_mass_kg: float = _p(5.0e-3, "paper 000 Table 2 (G = 5e-3 kg, read as a mass)")
    rod_radius_m: float = _p(0.015, "paper 000 Table 2 (r = 15 mm, rods and SMA)")
    rod_angle_11_rad: float = _p(0.0, "paper 000 Table 2 (omega_{1,1} = 0)")
    rod_angle_21_rad: float = _p(math.pi / 3, "paper 000 Table 2 (omega_{2,1} = pi/3)")
    rods_of_distal_modules_bend: bool = _p(
        True, "paper 000 Eq. (8): rods u >= m bend in segment m (all rods passing through it)")
    gravity_m_s2: float = _p(9.81, "assumed, because paper 000 never states g")
    gravity_direction: tuple = _p((-1.0, 0.0, 0.0), "paper 000 §5 (inferred: sag toward -x; notes §2.4)")
    # --- friction lock (Eqs. 17, 19, 21, 22) ---
    friction_coefficient: float = _p(1.0, "paper 000 Table 2 (mu = 1)")
    winding_angle_rad: float = _p(math.pi / 3, "paper 000 Table 2 (alpha = pi/3)")
    lever_ratio: float = _p(1.0, "assumed, because l1/l2 of Eq. (22) is not given; its product with "
                                 "sma_extension_m is what calibration fits")
    locked_pairs: tuple = _p((1, 2, 3, 4, 5), "assumed, because the number of stiffening units is not "
                                               "stated; Eq. (21) sums over every even n: pairs (1,2)..(9,10)")
    sma_wire_diameter_m: float = _p(0.5e-3, "paper 000 Table 2 (D_s = 4.5 mm with k = 9 -> d_s = 0.5 mm; notes §2.5)")
    sma_spring_index: float = _p(9.0, "paper 000 Table 2 (k)")
    sma_turns: float = _p(30.0, "paper 000 Table 2 (N_s)")
    sma_shear_austenite_pa: float = _p(35e9, "paper 000 Table 2 (G_T = 35 GPa, constant for T >= 80 degC)")
    sma_shear_martensite_pa: float = _p(10e9, "assumed, because G_T below 80 degC is not given "
                                                "(handbook NiTi martensite shear modulus)")
    sma_austenite_start_c: float = _p(30.0, "calibrated (or assumed): start of the martensite->austenite "
                                              "transition; the paper gives only A_f")
    sma_austenite_finish_c: float = _p(80.0, "paper 000 Table 2 / §3.2 (G_T constant above 80 degC)")
    sma_extension_m: float = _p(0.010, "calibrated (default assumed 10 mm): spring extension l - l_SMA of "
                                        "Eq. (17) with the thread just taut at room temperature")
    sma_angle_offset_rad: float = _p(math.pi / 6, "assumed, because the 2*pi/3 of §3.2 would put the SMA "
                                                   "anchor on another rod; the paper says its effect is small")
    sma_thermal: SmaThermalParams = _p(SmaThermalParams(), "paper 000 Table 2 / Eq. (19) via models.sma_thermal; "
                                                           "h may be calibrated (see presets)")
    # --- input ranges ---
    rod_travel_m: float = _p(0.05, "assumed, because the paper gives no slider travel: +/- 50 mm, the bench's "
                                   "slider range (the paper's D values stay within +/- 30 mm)")
    sma_max_current_a: float = _p(3.0, "assumed, because the paper gives no driver rating: 3 A, above the "
                                       "paper's 2 A maximum; a 0.5 mm NiTi wire overheats past it")
    # --- numerics ---
    friction_smoothing_m: float = _p(2.0e-5, "assumed: width of the regularised |D| (numerical, not physical)")
    tolerance: float = _p(1e-9, "numerical: max generalized-force residual (N m) and constraint residual (m)")

    @property
    def segments(self) -> int:
        return self.modules * self.disks_per_module

    @property
    def length_m(self) -> float:
        return self.segments * self.segment_length_m


def citations(robot) -> dict:
    """Field name -> source text of a parameter dataclass (paper table/equation or assumption)."""
    return {f.name: f.metadata.get("source", "") for f in fields(robot)}


def with_params(robot: RodDrivenRobot, values: dict) -> RodDrivenRobot:
    """Copy of ``robot`` with fields set; ``"sma_thermal.h_w_m2k"`` style names reach nested params."""
    top, nested = {}, {}
    for name, v in values.items():
        if "." in name:
            outer, inner = name.split(".", 1)
            nested.setdefault(outer, {})[inner] = v
        else:
            top[name] = v
    for outer, inner in nested.items():
        top[outer] = dataclasses.replace(getattr(robot, outer), **inner)
    return dataclasses.replace(robot, **top)
