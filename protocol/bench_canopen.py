"""The ``[devices.canopen]`` table of a bench entry and the bench-wide CANopen checks (file:line errors).

``parse_canopen_entry`` turns one entry's table into a :class:`CanopenConfig` (EDS found relative to the
bench file, parsed by the ``canopen`` library, checked for the profile and for every object the driver
reads or writes); ``check_canopen_bench`` then refuses a node id used twice (except several channel
entries of one CiA 401 module: same node id, same EDS, distinct channels), the host's own CiA 301 node id
on a device, and any CANopen COB-ID of the bench that equals an identifier of the project's protocol on
the same bus.  ``canopen_streams`` is the CANopen part of the bus-load budget.
"""
from __future__ import annotations

import math
from pathlib import Path

from protocol import canopen_ids as ids
from protocol.busload import Stream
from protocol.canopen_config import (
    CIA402_MODES,
    DEFAULT_CURRENT_UNITS_PER_A,
    DEFAULT_HEARTBEAT_CONSUMER_MS,
    DEFAULT_HEARTBEAT_PRODUCER_MS,
    DEFAULT_HOST_NODE_ID,
    CanopenConfig,
)
from protocol.canopen_od import (
    PROFILE_OF_DRIVER,
    EdsError,
    channel_direction,
    channel_pdo,
    device_profile,
    load_od,
    missing_objects,
    module_pdos,
)
from protocol.drivers import CANOPEN_DRIVERS

_KEYS = {"node_id", "eds", "mode", "counts_per_m", "velocity_counts_per_m_s", "current_units_per_a",
         "following_error_window_m", "channels", "scale", "offset", "heartbeat_producer_ms", "heartbeat_consumer_ms"}
_DRIVE_ONLY = {"mode", "counts_per_m", "velocity_counts_per_m_s", "current_units_per_a", "following_error_window_m"}
_MODULE_ONLY = {"channels", "scale", "offset"}
# channel roles of a CiA 401 entry, per device class: (required, optional)
CHANNEL_ROLES = {
    "loadcell": ({"input"}, set()),
    "regulator": ({"output", "monitor"}, set()),
    "sma": ({"output"}, {"monitor"}),
    "daq": (set(), {f"ai{i}" for i in range(8)} | {f"ao{i}" for i in range(4)}),
}
RAW_I16 = (-32768, 32767)


def host_node_id(doc, host: dict) -> int:
    """``[host] canopen_node_id`` (default 127): the node id of the host's CiA 301 heartbeat."""
    v = host.get("canopen_node_id", DEFAULT_HOST_NODE_ID)
    if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= ids.MAX_NODE_ID:
        raise doc.error(("host", "canopen_node_id"), f"host.canopen_node_id: {v!r} must be an integer 1..127")
    return v


def free_node(doc, at, dname, cls_name, raw_devices, seen_nodes, max_nodes) -> int:
    """Lowest project node number of ``cls_name`` no entry names: the internal key of a CANopen entry."""
    taken = {n for (c, n) in seen_nodes if c == cls_name}
    taken |= {e.get("node") for e in raw_devices if isinstance(e, dict) and e.get("class") == cls_name}
    free = sorted(set(range(max_nodes)) - taken)
    if not free:
        raise doc.error(at, f"device {dname}: no free {cls_name} node number left for a CANopen entry")
    return free[0]


def _int(doc, path, v, lo, hi, what) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise doc.error(path, f"{what}: {v!r} must be an integer {lo}..{hi}")
    return v


def _pos(doc, path, v, what, allow_negative=False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or \
            (v == 0 if allow_negative else v <= 0):
        raise doc.error(path, f"{what}: {v!r} must be a {'non-zero' if allow_negative else 'positive'} number")
    return float(v)


def parse_canopen_entry(doc, at: tuple, d: dict, dname: str, driver: str, host_heartbeat_s: float):
    """The entry's :class:`CanopenConfig` (None for a non-CANopen driver); raises ``FileError`` with file:line."""
    table = d.get("canopen")
    if driver not in CANOPEN_DRIVERS:
        if table is not None:
            raise doc.error((*at, "canopen"), f"device {dname}: a [devices.canopen] table needs driver = "
                                              f"\"cia402\" or \"cia401\" (driver is {driver!r})")
        return None
    if not isinstance(table, dict):
        raise doc.error((*at, "driver"), f"device {dname}: driver {driver!r} needs a [devices.canopen] table "
                                         f"(node_id, eds, ...)")
    cls_name = d.get("class")
    here = (*at, "canopen")
    for key in table:
        if key not in _KEYS or (driver == "cia402" and key in _MODULE_ONLY) or \
                (driver == "cia401" and key in _DRIVE_ONLY):
            raise doc.error((*here, key), f"device {dname}: unknown key {key!r} in [devices.canopen] for driver "
                                          f"{driver}")
    node_id = _int(doc, (*here, "node_id"), table.get("node_id"), 1, ids.MAX_NODE_ID, f"device {dname}: node_id")
    eds_text = table.get("eds")
    if not isinstance(eds_text, str) or not eds_text:
        raise doc.error((*here, "eds"), f"device {dname}: eds must name an EDS file (relative to the bench file)")
    eds = (Path(doc.path).parent / eds_text).resolve()
    try:
        od = load_od(eds, node_id)
    except EdsError as exc:
        raise doc.error((*here, "eds"), f"device {dname}: {exc}") from None
    profile = device_profile(od)
    if profile != PROFILE_OF_DRIVER[driver]:
        raise doc.error((*here, "eds"), f"device {dname}: {eds.name} describes a CiA {profile} device (0x1000), "
                                        f"not the CiA {PROFILE_OF_DRIVER[driver]} device driver {driver} speaks to")
    producer = _int(doc, (*here, "heartbeat_producer_ms"), table.get("heartbeat_producer_ms",
                    DEFAULT_HEARTBEAT_PRODUCER_MS), 10, 10000, f"device {dname}: heartbeat_producer_ms")
    consumer = _int(doc, (*here, "heartbeat_consumer_ms"), table.get("heartbeat_consumer_ms",
                    DEFAULT_HEARTBEAT_CONSUMER_MS), 1, 65535, f"device {dname}: heartbeat_consumer_ms")
    if consumer < 2 * host_heartbeat_s * 1000.0:
        raise doc.error((*here, "heartbeat_consumer_ms"), f"device {dname}: heartbeat_consumer_ms {consumer} must be "
                                                          f"at least twice the host heartbeat period "
                                                          f"({host_heartbeat_s * 1000:g} ms)")
    kw = {}
    if driver == "cia402":
        mode = table.get("mode")
        if mode not in CIA402_MODES:
            raise doc.error((*here, "mode"), f"device {dname}: mode {mode!r} must be one of "
                                             f"{', '.join(CIA402_MODES)}")
        kw["mode"] = mode
        if "counts_per_m" not in table:
            raise doc.error(here, f"device {dname}: counts_per_m (encoder increments per metre) is required")
        kw["counts_per_m"] = _pos(doc, (*here, "counts_per_m"), table["counts_per_m"], f"device {dname}: counts_per_m")
        for key in ("velocity_counts_per_m_s", "following_error_window_m"):
            if key in table:
                kw[key] = _pos(doc, (*here, key), table[key], f"device {dname}: {key}")
        kw["current_units_per_a"] = _pos(doc, (*here, "current_units_per_a"),
                                         table.get("current_units_per_a", DEFAULT_CURRENT_UNITS_PER_A),
                                         f"device {dname}: current_units_per_a")
    else:
        kw.update(_parse_channels(doc, here, table, dname, cls_name, od))
    cfg = CanopenConfig(node_id=node_id, eds=eds, heartbeat_producer_ms=producer, heartbeat_consumer_ms=consumer,
                        **kw)
    missing = missing_objects(od, driver, cfg)
    if missing:
        raise doc.error((*here, "eds"), f"device {dname}: {eds.name} lacks objects driver {driver} needs: "
                                        f"{', '.join(missing)}")
    return cfg


def _parse_channels(doc, here, table, dname, cls_name, od) -> dict:
    required, optional = CHANNEL_ROLES[cls_name]
    channels = table.get("channels")
    if not isinstance(channels, dict) or not channels:
        raise doc.error((*here, "channels"), f"device {dname}: channels must be a table of channel role -> number "
                                             f"({', '.join(sorted(required | optional))})")
    for role in channels:
        if role not in required | optional:
            raise doc.error((*here, "channels", role), f"device {dname}: unknown channel role {role!r} for a "
                                                       f"{cls_name} (known: {', '.join(sorted(required | optional))})")
    for role in sorted(required - set(channels)):
        raise doc.error((*here, "channels"), f"device {dname}: a {cls_name} needs a {role!r} channel")
    out = {"channels": {}, "scale": {}, "offset": {}}
    for role, ch in channels.items():
        index = 0x6401 if channel_direction(role) == "input" else 0x6411
        count = od[index][0].default if index in od else 0
        out["channels"][role] = _int(doc, (*here, "channels", role), ch, 1, int(count or 0),
                                     f"device {dname}: channel {role} (0x{index:04X} sub)")
    for key in ("scale", "offset"):
        values = table.get(key, {})
        if not isinstance(values, dict):
            raise doc.error((*here, key), f"device {dname}: {key} must be a table of channel role -> number")
        for role, v in values.items():
            if role not in channels:
                raise doc.error((*here, key, role), f"device {dname}: {key} for {role!r}, which is no channel")
            out[key][role] = _pos(doc, (*here, key, role), v, f"device {dname}: {key}.{role}",
                                  allow_negative=True) if key == "scale" else _finite(doc, (*here, key, role), v,
                                                                                      f"device {dname}: offset.{role}")
    return out


def _finite(doc, path, v, what) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise doc.error(path, f"{what}: {v!r} must be a finite number")
    return float(v)


def _line(d) -> tuple:
    return ("devices", d.index, "canopen", "node_id")


def vsbench_ids(bench, spec) -> dict[int, str]:
    """Every identifier of the project's protocol on the bench's bus -> its DBC message name."""
    out = {fid: f"HOST_{kind}" for kind, fid in spec.host_ids.items()}
    for d in bench.devices:
        if d.canopen is not None or not getattr(d, "on_bus", True):
            continue
        cls = spec.classes[d.device_class]
        for kind in spec.kind_functions:
            if kind == "STATUS2" and not cls.has_status2:
                continue
            out[spec.frame_id(d.device_class, kind, d.node)] = f"{d.device_class.upper()}{d.node}_{kind}"
    return out


def check_canopen_bench(doc, bench, spec) -> None:
    """Bench-wide checks of the CANopen entries; raises ``FileError`` at the offending entry's line."""
    entries = bench.canopen_devices
    if not entries:
        return
    by_node: dict[int, list] = {}
    for d in entries:
        if d.canopen.node_id == bench.host_node_id:
            raise doc.error(_line(d), f"device {d.name}: node_id {d.canopen.node_id} is the host's own CiA 301 node "
                                      f"id ([host] canopen_node_id)")
        for first in by_node.get(d.canopen.node_id, []):
            if not (d.driver == first.driver == "cia401" and d.canopen.eds == first.canopen.eds):
                raise doc.error(_line(d), f"device {d.name}: CANopen node_id {d.canopen.node_id} already used by "
                                          f"{first.name} (only channel entries of one CiA 401 module, same EDS, "
                                          f"may share a node id)")
            for role, ch in d.canopen.channels.items():
                direction = channel_direction(role)
                for frole, fch in first.canopen.channels.items():
                    if channel_direction(frole) == direction and fch == ch:
                        raise doc.error(("devices", d.index, "canopen", "channels", role),
                                        f"device {d.name}: {direction} channel {ch} of node {d.canopen.node_id} "
                                        f"already used by {first.name}")
        by_node.setdefault(d.canopen.node_id, []).append(d)
    from protocol.canopen_arming import ConfigValueError, writes_for_node

    for node_id, group in by_node.items():       # every arming value fits its object's data type
        try:
            writes_for_node(group, bench, spec)
        except ConfigValueError as exc:
            raise doc.error(_line(group[0]), str(exc)) from None
    theirs = vsbench_ids(bench, spec)
    host_hb = ids.node_cobids(bench.host_node_id, ["HEARTBEAT"])["HEARTBEAT"]
    for fid, what in ((ids.NMT, "CiA 301 NMT"), (ids.SYNC, "CiA 301 SYNC"), (host_hb, "the host's CiA 301 heartbeat")):
        if fid in theirs:
            raise doc.error(("host",), f"{what} (0x{fid:03X}) collides with the project's {theirs[fid]}")
    for node_id, group in by_node.items():
        for service, fid in ids.node_cobids(node_id).items():
            if fid in theirs:
                d = group[0]
                raise doc.error(_line(d), f"device {d.name}: CANopen {service} of node {node_id} (0x{fid:03X}) "
                                          f"collides with the project's {theirs[fid]} on the same bus (node ids "
                                          f"1..15 never collide)")


def canopen_streams(bench, command_rate_hz: float) -> list[Stream]:
    """Worst-case periodic CANopen traffic: SYNC, PDOs, device and host heartbeats (SDOs only at arming)."""
    cycle = 1.0 / command_rate_hz
    streams = [Stream("HOST_CIA301_HEARTBEAT", 1, bench.host_heartbeat_period_s)]
    if any(d.canopen.mode == "csp" for d in bench.canopen_devices):
        streams.append(Stream("SYNC", 0, cycle))
    modules: dict[int, list] = {}
    for d in bench.canopen_devices:
        modules.setdefault(d.canopen.node_id, []).append(d)
    for node_id, group in modules.items():
        first = group[0]
        streams.append(Stream(f"node{node_id}.HEARTBEAT", 1, first.canopen.heartbeat_producer_ms / 1000.0))
        if first.driver == "cia402":
            tpdo_period = cycle if first.canopen.mode == "csp" else first.status_period_s
            streams += [Stream(f"{first.name}.RPDO1", 6, cycle), Stream(f"{first.name}.TPDO1", 6, tpdo_period),
                        Stream(f"{first.name}.TPDO2", 6, tpdo_period)]
            continue
        status = min(d.status_period_s for d in group)
        pdos: dict[str, None] = {}
        for d in group:
            pdos.update(dict.fromkeys(module_pdos(d.canopen.channels)))
        for name in sorted(pdos):
            period = status if name.startswith("T") else cycle
            streams.append(Stream(f"node{node_id}.{name}", 8, period))
    return streams


def channel_slot(cfg: CanopenConfig, role: str) -> tuple[str, int]:
    """(PDO name, 0-based position) carrying channel ``role`` of a CiA 401 entry."""
    return channel_pdo(channel_direction(role), cfg.channels[role])
