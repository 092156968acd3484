"""A board from a bench: the bench's vsbench-protocol devices of the classes the firmware implements,
as the host build's board file and as the C table a cross build compiles in.

    board = board_from_bench(load_bench("benches/isbister-endoscope.toml"), names=None)
    write_board_file(board, path)          # read by the host build (fw_host_board BOARD_FILE)
    board_c_source(board)                  # const fw_device_desc_t table for an MCU build

Device periods, the power-on configuration ([devices.params]) and the model constants ([devices.model],
validated by the simulator's own parsers, with file:line errors) come from the bench entry, so the
firmware boots exactly as the simulator would.  The plant values (host build only) are the simulator's
model values where the bench has them and named assumptions below where it has none.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass, field

FIRMWARE_CLASSES = ("motor", "loadcell", "sma", "lock", "tracker")

# Plant-stub assumptions (host build only; a real board has the real axis, spring and wire):
AXIS_TIME_CONSTANT_S = 0.005        # assumed: carriage follows the steps with a 5 ms lag (belt/screw compliance)
TENDON_STIFFNESS_N_M = 5000.0       # assumed when a bench's [plant] gives no tendon_stiffness_n_m


class BoardError(ValueError):
    """A bench that cannot become a board; the text names the file, line and device."""


@dataclass
class BoardDevice:
    entry: object
    class_id: int
    model_words: tuple[int, int, int]
    init: list[tuple[int, float]]          # (parameter index, SI value)
    plant: dict[int, float] = field(default_factory=dict)


@dataclass
class Board:
    name: str
    devices: list[BoardDevice]
    skipped: list[str]                     # bench devices not on the board, with the reason


def f32_bits(value: float) -> int:
    return struct.unpack("<I", struct.pack("<f", float(value)))[0]


def _error(bench, entry, key: tuple, text: str) -> BoardError:
    err = bench.source.error(("devices", entry.index, *key), text)
    return BoardError(str(err))


def board_from_bench(bench, names: list[str] | None = None) -> Board:
    """The board of ``bench``'s firmware devices (only ``names`` when given, in bench order)."""
    from firmware_sim.motor import StepperModel
    from firmware_sim.params import Table
    from firmware_sim.registry import PARSERS
    from protocol.spec import load_spec

    spec = load_spec()
    known = {d.name for d in bench.devices}
    if names is not None:
        unknown = [n for n in names if n not in known]
        if unknown:
            raise BoardError(f"{bench.source.path}: no device named {', '.join(unknown)} (devices: "
                             f"{', '.join(sorted(known))})")
    chosen, skipped = [], []
    for e in bench.devices:
        if names is not None and e.name not in names:
            continue
        driver = getattr(e, "driver", "vsbench")
        if driver != "vsbench":
            reason = f"{e.name}: driver {driver!r} is not the vsbench protocol"
        elif e.device_class not in FIRMWARE_CLASSES:
            reason = f"{e.name}: class {e.device_class} has no firmware here (firmware classes: " \
                     f"{', '.join(FIRMWARE_CLASSES)})"
        else:
            chosen.append(e)
            continue
        if names is not None:
            raise _error(bench, e, ("class",), f"device {reason}")
        skipped.append(reason)
    if not chosen:
        raise BoardError(f"{bench.source.path}: no device of a firmware class ({', '.join(FIRMWARE_CLASSES)}) "
                         f"on this bench")
    from firmware.tools.generate import ROOT  # noqa: F401  (the repo root is on sys.path from here on)

    devices: list[BoardDevice] = []
    for e in chosen:
        table = Table(bench.source, ("devices", e.index, "model"), e.model)
        model = PARSERS[e.device_class](table)
        table.done()
        cls = spec.classes[e.device_class]
        index = {name: i for i, name in enumerate(cls.params)}
        init = [(index[n], v) for n, v in e.params.items()]
        words, plant = (0, 0, 0), {}
        if e.device_class == "motor":
            if not isinstance(model, StepperModel):
                raise _error(bench, e, ("model",), f"device {e.name}: the firmware's motor class is a stepper axis; "
                                                  f"this entry is a DC drive (set [devices.model] type = \"stepper\")")
            words = (round(model.step_m * 1e12), round(model.max_step_rate_hz), round(model.holding_current_a * 1e6))
            if model.lead_m_per_rev > 0:
                init.append((index["lead"], model.lead_m_per_rev))
            plant = {0: AXIS_TIME_CONSTANT_S, 1: model.step_m, 2: model.stall_force_n}
        elif e.device_class == "loadcell":
            words = (int(model.tare_samples), 0, 0)
            p = bench.plant
            plant = {0: model.true_scale_n_per_count, 1: model.zero_offset_counts, 2: model.noise_counts,
                     3: model.drift_counts_per_s, 4: float(p.get("tendon_stiffness_n_m", TENDON_STIFFNESS_N_M)),
                     5: float(p.get("slack_m", 0.0)), 6: -1.0}
        elif e.device_class == "sma":
            th = model.thermal
            plant = {0: th.resistance_ohm, 1: _lumped_heat_capacity(th), 2: th.conductance_w_k, 3: th.ambient_c,
                     4: model.initial_temperature_c if model.initial_temperature_c is not None else th.ambient_c,
                     5: model.supply_voltage_v, 6: model.current_time_constant_s}
        elif e.device_class == "lock":
            words = (round(model.speed_rad_s * 1e6), round(model.unlocked_rad * 1e6), round(model.locked_rad * 1e6))
        elif e.device_class == "tracker":
            words = (int(model.marker_count), int(model.stream_on_boot), 0)
            init.append((index["marker_count"], float(model.marker_count)))
            plant = {0: 0.0, 1: 0.0, 2: float(bench.plant.get("length_m", 0.0))}
        devices.append(BoardDevice(e, cls.id, words, init, plant))
    _pair_load_cells(devices)
    return Board(bench.name, devices, skipped)


def _lumped_heat_capacity(thermal) -> float:
    """The plant stub's one thermal node (J/K): the model's heat capacity, or for a multi-node network its
    slowest time constant times its steady conductance (same steady temperature, same slow response)."""
    if hasattr(thermal, "heat_capacity_j_k"):
        return float(thermal.heat_capacity_j_k)
    return float(max(thermal.time_constants_s()) * thermal.conductance_w_k)


def _pair_load_cells(devices: list[BoardDevice]) -> None:
    """Each load cell on the spring of its axis: role "tension:N" <-> "tendon:N" (else the k-th cell with the
    k-th axis)."""
    axes = [i for i, d in enumerate(devices) if d.entry.device_class == "motor"]
    cells = [i for i, d in enumerate(devices) if d.entry.device_class == "loadcell"]
    by_suffix = {devices[i].entry.role.split(":", 1)[-1]: i for i in axes}
    for k, i in enumerate(cells):
        suffix = devices[i].entry.role.split(":", 1)[-1]
        axis = by_suffix.get(suffix, axes[k] if k < len(axes) else -1)
        devices[i].plant[6] = float(axis)


def write_board_file(board: Board, path) -> None:
    lines = [f"# board {board.name}: written by firmware/tools/board.py", f"board {board.name}"]
    for d in board.devices:
        e = d.entry
        lines.append(f"device {d.class_id} {e.node} {f32_bits(e.heartbeat_period_s):08x} "
                     f"{f32_bits(e.status_period_s):08x} {f32_bits(e.watchdog_timeout_s):08x} "
                     f"{d.model_words[0]} {d.model_words[1]} {d.model_words[2]}  # {e.name}")
        for idx, value in d.init:
            lines.append(f"init {idx} {f32_bits(value):08x}")
        for key, value in sorted(d.plant.items()):
            lines.append(f"plant {key} {value!r}")
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


def board_c_source(board: Board) -> str:
    """The board's device table for an MCU build (in flash on an AVR)."""
    rows = []
    for d in board.devices:
        e = d.entry
        inits = ", ".join(f"{{{i}u, 0x{f32_bits(v):08X}ul}}" for i, v in d.init) or "{0u, 0ul}"
        rows.append(f"    {{{d.class_id}u, {e.node}u, {len(d.init)}u, {{0x{f32_bits(e.heartbeat_period_s):08X}ul, "
                    f"0x{f32_bits(e.status_period_s):08X}ul, 0x{f32_bits(e.watchdog_timeout_s):08X}ul}}, {{{inits}}}, "
                    f"{{{d.model_words[0]}l, {d.model_words[1]}l, {d.model_words[2]}l}}}},  /* {e.name} */")
    return "\n".join([
        f"/* Board {board.name}: generated by firmware/tools/board.py from its bench file; do not edit. */",
        '#include "fw_board_table.h"', "",
        f"const FW_ROM fw_device_desc_t fw_board_descs[{len(board.devices)}] = {{", *rows, "};",
        f"const uint8_t fw_board_n = {len(board.devices)}u;", ""])
