"""Every SDO write the host makes to a CANopen device at arming, in order, with the object and the reason.

    for w in drive_writes(entry, bench, spec): print(w)      # 0x6060:0 = 8  modes of operation (csp)

The list is a pure function of the bench entry (and the spec defaults of its ``[devices.params]``), so
``vsbench budget --sdo`` can print it without a bus (a dry run for bringing up real hardware), and the
host writes exactly these values.  Values are encoded with the EDS's data types by the ``canopen``
object dictionary (``ODVariable.encode_raw``): a value out of an object's range is refused when the bench
is loaded (``protocol.bench_canopen``), before anything is sent.

PDO mapping follows CiA 301's procedure: disable the PDO (COB-ID bit 31), mapping count 0, the entries
(index << 16 | subindex << 8 | bit length), the count, transmission type (and TPDO event timer), enable.
"""
from __future__ import annotations

from dataclasses import dataclass

from protocol import canopen_ids as ids
from protocol.canopen_config import CIA402_MODES
from protocol.canopen_od import DRIVE_PDOS, load_od, module_pdos, od_variable, pdo_indices

PDO_DISABLED = 0x8000_0000
TX_SYNC, TX_EVENT = 1, 255                      # TPDO transmission types: after every SYNC / on event timer
ABORT_CONNECTION_QUICK_STOP = 3                 # 0x6007: a lost host heartbeat -> quick stop
QUICK_STOP_STAY = 6                             # 0x605A: quick-stop ramp, then stay in QUICK STOP ACTIVE
# Assumed: the bench gives a speed limit but no acceleration; the profile ramps reach it in 0.1 s.
ACCELERATION_TIME_S = 0.1


class ConfigValueError(ValueError):
    """A configuration value that the device's object cannot hold (text: device, object, value, range)."""


@dataclass(frozen=True)
class SdoWrite:
    index: int
    subindex: int
    value: int
    what: str

    def __str__(self) -> str:
        cob_id = 0x1400 <= self.index < 0x1C00 and self.subindex == 1 and self.index & 0x200 == 0
        value = f"0x{self.value:08X}" if cob_id or (self.index < 0x2000 and self.value > 0xFFFF) else str(self.value)
        return f"0x{self.index:04X}:{self.subindex:<2} = {value:<12} {self.what}"


def _param(entry, spec, name: str) -> float:
    if name in entry.params:
        return float(entry.params[name])
    return float(spec.classes[entry.device_class].params[name].default)


def _pdo_writes(od, name: str, entries, cob_id: int, tx_type: int, event_ms: int | None) -> list[SdoWrite]:
    comm, mapping = pdo_indices(name)
    out = [SdoWrite(comm, 1, cob_id | PDO_DISABLED, f"{name} disabled for remapping"),
           SdoWrite(mapping, 0, 0, f"{name} mapping cleared")]
    for i, (index, sub) in enumerate(entries):
        var = od_variable(od, index, sub)
        out.append(SdoWrite(mapping, i + 1, index << 16 | sub << 8 | len(var), f"{name} maps {var.name}"))
    out += [SdoWrite(mapping, 0, len(entries), f"{name} {len(entries)} objects"),
            SdoWrite(comm, 2, tx_type, f"{name} transmission type ({'SYNC' if tx_type == TX_SYNC else 'event'})")]
    if event_ms is not None:
        out.append(SdoWrite(comm, 5, event_ms, f"{name} event timer (ms)"))
    out.append(SdoWrite(comm, 1, cob_id, f"{name} enabled on 0x{cob_id:03X}"))
    return out


def _heartbeat_writes(cfg, host_node_id: int) -> list[SdoWrite]:
    return [SdoWrite(0x1017, 0, cfg.heartbeat_producer_ms, "producer heartbeat time (ms)"),
            SdoWrite(0x1016, 1, host_node_id << 16 | cfg.heartbeat_consumer_ms,
                     f"consume the host's heartbeat (node {host_node_id}, {cfg.heartbeat_consumer_ms} ms)")]


def drive_writes(entry, bench, spec) -> list[SdoWrite]:
    """SDO writes configuring the CiA 402 drive of ``entry``."""
    cfg = entry.canopen
    od = load_od(cfg.eds, cfg.node_id)
    counts, vel = cfg.counts_per_m, cfg.velocity_scale
    vmax = _param(entry, spec, "max_velocity")
    window = cfg.following_error_window_m if cfg.following_error_window_m is not None else \
        _param(entry, spec, "max_following_error")
    acc = round(vmax / ACCELERATION_TIME_S * vel)
    writes = _heartbeat_writes(cfg, bench.host_node_id) + [
        SdoWrite(0x6007, 0, ABORT_CONNECTION_QUICK_STOP, "abort connection option: quick stop on host loss"),
        SdoWrite(0x605A, 0, QUICK_STOP_STAY, "quick stop option: ramp, stay in QUICK STOP ACTIVE"),
        SdoWrite(0x6060, 0, CIA402_MODES[cfg.mode], f"modes of operation ({cfg.mode})"),
        SdoWrite(0x6065, 0, round(window * counts), f"following error window ({window:g} m)"),
        SdoWrite(0x607D, 1, round(_param(entry, spec, "position_min") * counts),
                 f"software position limit min ({_param(entry, spec, 'position_min'):g} m)"),
        SdoWrite(0x607D, 2, round(_param(entry, spec, "position_max") * counts),
                 f"software position limit max ({_param(entry, spec, 'position_max'):g} m)"),
        SdoWrite(0x6081, 0, round(vmax * vel), f"profile velocity ({vmax:g} m/s)"),
        SdoWrite(0x6083, 0, acc, f"profile acceleration ({vmax / ACCELERATION_TIME_S:g} m/s2, assumed)"),
        SdoWrite(0x6084, 0, acc, f"profile deceleration ({vmax / ACCELERATION_TIME_S:g} m/s2, assumed)"),
    ]
    csp = cfg.mode == "csp"
    tx, event = (TX_SYNC, 0) if csp else (TX_EVENT, max(1, round(entry.status_period_s * 1000)))
    for name, entries in DRIVE_PDOS.items():
        cob = ids.node_cobids(cfg.node_id, [name])[name]
        if name.startswith("R"):
            writes += _pdo_writes(od, name, entries, cob, TX_EVENT, None)
        else:
            writes += _pdo_writes(od, name, entries, cob, tx, event)
    check_encodable(entry.name, od, writes)
    return writes


def module_writes(entries, bench) -> list[SdoWrite]:
    """SDO writes configuring the CiA 401 module that serves ``entries`` (one node id)."""
    cfg = entries[0].canopen
    od = load_od(cfg.eds, cfg.node_id)
    event = max(1, round(min(e.status_period_s for e in entries) * 1000))
    pdos: dict[str, tuple] = {}
    for e in entries:
        pdos.update(module_pdos(e.canopen.channels))
    writes = _heartbeat_writes(cfg, bench.host_node_id)
    for n in range(1, 5):                  # TPDOs no channel of the bench uses stay off the bus
        name = f"TPDO{n}"
        comm, _ = pdo_indices(name)
        if name not in pdos and od_variable(od, comm, 1) is not None:
            cob = ids.node_cobids(cfg.node_id, [name])[name]
            writes.append(SdoWrite(comm, 1, cob | PDO_DISABLED, f"{name} unused: disabled"))
    for name in sorted(pdos, key=lambda n: (n[0] != "T", n)):
        cob = ids.node_cobids(cfg.node_id, [name])[name]
        writes += _pdo_writes(od, name, pdos[name], cob, TX_EVENT, event if name.startswith("T") else None)
    check_encodable(", ".join(e.name for e in entries), od, writes)
    return writes


def encode(od, w: SdoWrite) -> bytes:
    """The value's bytes in the object's data type (the canopen library's encoder)."""
    return od_variable(od, w.index, w.subindex).encode_raw(w.value)


def check_encodable(device: str, od, writes) -> None:
    for w in writes:
        try:
            encode(od, w)
        except Exception as exc:   # struct.error / ValueError from the encoder
            var = od_variable(od, w.index, w.subindex)
            raise ConfigValueError(f"{device}: 0x{w.index:04X}:{w.subindex} {var.name} cannot hold {w.value} "
                                   f"({w.what}): {exc}") from None


def writes_for_node(entries, bench, spec) -> list[SdoWrite]:
    """The arming writes of one CANopen node (a drive, or a module with all its channel entries)."""
    if entries[0].driver == "cia402":
        return drive_writes(entries[0], bench, spec)
    return module_writes(entries, bench)
