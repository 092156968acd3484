"""The sequence language as data: every step type, its fields, their types, units, defaults and limits.

A sequence file (TOML, never executed as code)::

    [sequence]
    name = "yang-sma-stiffening"
    bench = "../benches/yang-sma.toml"          # relative to this file; `vsbench run --bench` overrides

    [[steps]]
    type = "move"
    name = "conf-1.1"
    setpoints = { "rod:1:1" = 0.004, "rod:1:2" = -0.002, ... }   # motor role -> slider position, m

    [[steps]]
    type = "sweep"
    variable = "current"
    values = [0.0, 0.5, 1.0, 2.0]
      [[steps.steps]]
      type = "stiffen"
      method = "sma"
      current_a = "$current"                    # a sweep variable, checked for every value of the list

Roles name devices by what they do (``rod:1:2``, ``sma:1``, ``pam:c1``; a device name works too).
Numbers are SI with the unit in the field name's suffix (``_s``, ``_a``, ``_n``, ``_m``, ``_pa``, ``_c``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

REQUIRED = object()


@dataclass(frozen=True)
class F:
    """One field.  kind: number, int, text, bool, vec3, numbers, roles, role_table, signal, steps."""

    kind: str
    default: object = REQUIRED
    unit: str = ""
    lo: float = -math.inf
    hi: float = math.inf
    choices: tuple = ()
    classes: tuple = ()          # roles / role_table: device classes allowed
    limit: str | None = None     # role_table / number: name of a device-limit rule (see validate.LIMITS)
    help: str = ""


COMMON = {"type": F("text"), "name": F("text", default=None, help="label used in events and summary")}

STEPS: dict[str, dict[str, F]] = {
    "move": {
        "setpoints": F("role_table", default=None, unit="m", classes=("motor",), limit="motor_position",
                       help="actuator setpoints: motor role -> slider/carriage position"),
        "tip": F("vec3", default=None, unit="m", lo=-3.2, hi=3.2, help="tip target through the model inverse"),
        "tolerance_m": F("number", 5e-4, "m", 1e-6, 0.01),
        "timeout_s": F("number", 20.0, "s", 0.01, 3600.0),
        "settle_s": F("number", 0.0, "s", 0.0, 3600.0),
    },
    "set_tensions": {
        "tensions": F("role_table", unit="N", classes=("loadcell", "motor"), limit="tension",
                      help="load-cell (or its motor's) role -> tension, closed loop by switching PID"),
        "tolerance_n": F("number", 0.1, "N", 1e-4, 100.0),
        "settle_s": F("number", 0.5, "s", 0.0, 600.0),
        "timeout_s": F("number", 30.0, "s", 0.01, 3600.0),
        "ramp_s": F("number", 0.0, "s", 0.0, 600.0, help="ramp each setpoint from its present value"),
        "release_others": F("bool", False, help="stop the tension loops of tendons not listed (they hold "
                                                "their position): the combination alone is tensioned"),
        "pid": F("text", "paper_002", choices=("paper_002", "single_002", "pi"),
                 help="paper_002: two-stage switching PID (002 §4); single_002: the paper's one-stage "
                      "Ziegler-Nichols gains Kp 0.15, Ki 3, Kd 0.15; pi: one-stage Kp 1, Ki 1 per N"),
        "output": F("text", "position", choices=("position", "velocity"),
                    help="position: carriage = start + gain_m_per_n * u (the stepper's pulse count); "
                         "velocity: carriage velocity = gain_m_s_per_n * u"),
        "gain_m_per_n": F("number", 1e-4, "m", 1e-7, 0.1,
                          help="carriage travel per controller unit (paper 002 gives no output unit)"),
        "gain_m_s_per_n": F("number", 2e-3, "m/s", 1e-6, 1.0, help="velocity output: m/s per controller unit"),
        "report_step_response": F("bool", False,
                                  help="put this step's response (rise_time_s, overshoot_pct, gain_switches, "
                                       "steady_state_error_n, loadcell_noise_std_n) at the top of summary "
                                       "metrics (every stepped tension is also listed in tension_steps)"),
    },
    "set_lengths": {
        "lengths": F("role_table", unit="m", classes=("regulator",), limit="erem_length",
                     help="eREM regulator role (pressure:I) -> muscle length, by paper-001 mode switching"),
        "sensor_v_per_m": F("number", 10.0 / 0.3, "V/m", 1e-3, 1e5,
                            help="membrane potentiometer scale on the DAQ (assumed 0-300 mm -> 0-10 V)"),
        "sensor_offset_v": F("number", 0.0, "V", -10.0, 10.0),
        "timeout_s": F("number", 60.0, "s", 0.01, 3600.0),
    },
    "tare": {
        "roles": F("roles", default=None, classes=("loadcell",), help="default: every load cell"),
        "averaging": F("int", 8, "", 1, 64),
        "settle_s": F("number", 0.2, "s", 0.0, 60.0),
    },
    "set_pressures": {
        "pressures": F("role_table", unit="Pa", classes=("regulator",), limit="pressure"),
        "tolerance_pa": F("number", 2000.0, "Pa", 1.0, 1e5),
        "settle_s": F("number", 0.2, "s", 0.0, 600.0),
        "timeout_s": F("number", 10.0, "s", 0.01, 3600.0),
    },
    "stiffen.sma": {
        "method": F("text", choices=("sma",)),
        "current_a": F("number", unit="A", lo=0.0, limit="sma_current"),
        "roles": F("roles", default=None, classes=("sma",), help="default: every SMA driver"),
        "schedule": F("text", "constant", choices=("constant", "boost_hold", "safe_constant"),
                      help="constant: current_a; boost_hold: host.control BoostHoldSchedule capped at current_a "
                           "(fastest to lock without exceeding max_temperature_c); safe_constant: the Eq. 19 "
                           "current whose steady temperature is max_temperature_c (at most current_a)"),
        "lock_temperature_c": F("number", 80.0, "degC", 0.0, 600.0, help="paper 000: G constant from 80 degC"),
        "hold_temperature_c": F("number", 85.0, "degC", 0.0, 600.0, help="boost_hold aim (assumed lock + 5 K)"),
        "max_temperature_c": F("number", 100.0, "degC", 0.0, 600.0, help="configured maximum (assumed)"),
        "unlock_temperature_c": F("number", 70.0, "degC", 0.0, 600.0,
                                  help="below this after switch-off the spring counts as unlocked (assumed)"),
        "settle_s": F("number", 5.0, "s", 0.0, 3600.0),
    },
    "stiffen.erem_lock": {
        "method": F("text", choices=("erem_lock",)),
        "roles": F("roles", default=None, classes=("lock",), help="default: every lock servo"),
        "timeout_s": F("number", 2.0, "s", 0.01, 60.0),
        "settle_s": F("number", 0.0, "s", 0.0, 600.0),
    },
    "stiffen.pam_cocontraction": {
        "method": F("text", choices=("pam_cocontraction",)),
        "pressures": F("role_table", default=None, unit="Pa", classes=("regulator",), limit="pressure"),
        "delta_pa": F("number", default=None, unit="Pa", lo=0.0, hi=9e5,
                      help="added to every contractile regulator (roles pam:c*)"),
        "tolerance_pa": F("number", 2000.0, "Pa", 1.0, 1e5),
        "settle_s": F("number", 0.5, "s", 0.0, 600.0),
        "timeout_s": F("number", 10.0, "s", 0.01, 3600.0),
    },
    "release": {
        "method": F("text", "all", choices=("sma", "erem_lock", "pam_cocontraction", "tensions", "all")),
        "roles": F("roles", default=None, classes=("sma", "lock", "regulator", "loadcell", "motor")),
        "until_temperature_c": F("number", default=None, unit="degC", lo=-50.0, hi=600.0,
                                 help="sma: wait until every released driver reads below this"),
        "timeout_s": F("number", 60.0, "s", 0.01, 3600.0),
        "settle_s": F("number", 0.0, "s", 0.0, 3600.0),
    },
    "apply_load": {
        "force_n": F("vec3", unit="N", lo=-100.0, hi=100.0, help="tip force, base frame; [0,0,0] removes it"),
        "prompt": F("text", default=None),
        "settle_s": F("number", 1.0, "s", 0.0, 600.0),
    },
    "await_load": {
        "prompt": F("text", "confirm the load is in place"),
        "timeout_s": F("number", 300.0, "s", 0.01, 36000.0),
    },
    "hold": {"duration_s": F("number", unit="s", lo=0.0, hi=36000.0)},
    "measure_stiffness": {
        "force_n": F("vec3", unit="N", lo=-100.0, hi=100.0, help="load applied for the measurement"),
        "settle_s": F("number", 3.0, "s", 0.0, 600.0),
        "average_s": F("number", 0.5, "s", 0.0, 60.0),
        "marker": F("int", 0, "", 0, 15),
        "axis": F("text", "force", choices=("force", "x", "y", "z")),
        "remove_after": F("bool", True),
        "label": F("text", default=None),
    },
    "measure_pose": {
        "average_s": F("number", 0.5, "s", 0.0, 60.0),
        "marker": F("int", 0, "", 0, 15),
        "label": F("text", default=None),
    },
    "wait_until": {
        "signal": F("signal", help="role.signal, e.g. sma:1.temperature or tracker.m0.x"),
        "op": F("text", choices=("<", "<=", ">", ">=")),
        "value": F("number"),
        "timeout_s": F("number", 30.0, "s", 0.01, 36000.0),
        "on_timeout": F("text", "abort", choices=("abort", "continue")),
    },
    "track_tip": {
        "tip": F("vec3", unit="m", lo=-3.2, hi=3.2, help="tip target (base frame), held by closed-loop tracking"),
        "feedforward": F("bool", True, help="true: model inverse + PID trim on the tracker's tip error; "
                                            "false: the PID trim alone from the home position"),
        "duration_s": F("number", 6.0, "s", 0.1, 3600.0, help="tracking time; the error is averaged at its end"),
        "average_s": F("number", 1.0, "s", 0.0, 60.0),
        "marker": F("int", 0, "", 0, 15),
        "label": F("text", default=None),
    },
    "register_tracker": {
        "using": F("text", "base_markers", choices=("base_markers", "tip_poses"),
                   help="base_markers: the base rigid body's markers against their base-frame positions "
                        "([devices.tracker]); tip_poses: the tip at each pose against the model's tip at the "
                        "measured tensions"),
        "average_s": F("number", 1.0, "s", 0.05, 60.0, help="markers (or the tip at each pose) averaged over this"),
        "fit_scale": F("bool", False, help="fit a scale too (a tracker calibrated in other units)"),
        "max_residual_m": F("number", 0.002, "m", 1e-6, 0.1, help="abort if any point's residual exceeds this"),
        "roles": F("roles", default=None, classes=("motor",), help="tip_poses: the motors moved"),
        "pose_setpoints_m": F("numbers", default=None, unit="m",
                              help="tip_poses: one setpoint per role for each pose, pose after pose (>= 3 poses)"),
        "settle_s": F("number", 0.5, "s", 0.0, 600.0, help="tip_poses: wait at each pose before averaging"),
        "timeout_s": F("number", 20.0, "s", 0.01, 3600.0, help="tip_poses: to reach each pose"),
    },
    "sweep": {
        "variable": F("text"),
        "values": F("numbers"),
        "steps": F("steps"),
    },
    "repeat": {
        "count": F("int", unit="", lo=1, hi=10000),
        "variable": F("text", default=None, help="bound to the iteration index 0..count-1"),
        "steps": F("steps"),
    },
}

STEP_TYPES = (
    "move",
    "tare",
    "set_tensions",
    "set_lengths",
    "set_pressures",
    "stiffen",
    "release",
    "apply_load",
    "await_load",
    "hold",
    "measure_stiffness",
    "measure_pose",
    "track_tip",
    "wait_until",
    "register_tracker",
    "sweep",
    "repeat",
)
STIFFEN_METHODS = ("sma", "erem_lock", "pam_cocontraction")


def fields_of(step_type: str, method: str | None = None) -> dict[str, F]:
    key = f"stiffen.{method}" if step_type == "stiffen" else step_type
    return {**COMMON, **STEPS[key]}


@dataclass(frozen=True)
class Ref:
    """A reference to a sweep/repeat variable (``"$name"`` in the file)."""

    name: str


@dataclass
class Step:
    """A validated step.  ``fields`` holds every field (defaults filled; numbers may be :class:`Ref`),
    ``where`` is ``path:line`` of its table, ``label`` its position (``"3"``, ``"3.2"``)."""

    type: str
    name: str
    fields: dict
    where: str
    label: str
    keypath: tuple
    children: list = field(default_factory=list)

    def describe(self) -> str:
        return f"step {self.label} ({self.type} {self.name!r})"


@dataclass
class Sequence:
    name: str
    description: str
    bench_path: str | None
    steps: list
    path: str


def reference() -> str:
    """The step reference as text (``vsbench run --steps``), generated from ``STEPS``."""
    lines = ["Sequence steps ([[steps]] tables; type = one of these).  Fields: name (unit) [default] - help.", ""]
    for key, fields in STEPS.items():
        lines.append(key.replace(".", "  method = ") if "." in key else key)
        for fname, f in fields.items():
            if fname == "method":
                continue
            unit = f" ({f.unit})" if f.unit else ""
            if f.default is REQUIRED:
                default = " [required]"
            elif f.default is None:
                default = " [optional]"
            else:
                default = f" [{f.default!r}]"
            rng = f" in [{f.lo:g}, {f.hi:g}]" if f.kind in ("number", "int", "vec3") and \
                (math.isfinite(f.lo) or math.isfinite(f.hi)) else ""
            choices = f" one of {', '.join(f.choices)}" if f.choices else ""
            help_text = f" - {f.help}" if f.help else ""
            lines.append(f"    {fname}{unit}{default}{rng}{choices}{help_text}")
        lines.append("")
    lines.append("Numbers may be \"$name\" of an enclosing sweep/repeat variable (checked for every value).")
    return "\n".join(lines) + "\n"
