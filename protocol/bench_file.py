"""Bench files (``benches/*.toml``): the devices on a bench, their node ids, periods and limits.

The host and the simulator both read a bench through :func:`load_bench`.  This module validates the
wire-level part (bus, host, devices) against ``devices.toml`` with file:line errors; the sections only
the simulator uses (``[plant]``, ``[faults]`` and each device's ``[devices.model]``) are kept as raw
dicts, together with the :class:`TomlFile` so that their validator can report lines too.

    [bench]     name, description, robot (model name, e.g. "rod-driven"), preset
    [bus]       interface, channel, bitrate          (the bench's real bus; the CLI may override)
    [host]      heartbeat_period_s, control_rate_hz
    [[devices]] name, class, node, role, and optional heartbeat_period_s, status_period_s,
                watchdog_timeout_s, [devices.params] (initial configuration by parameter name),
                [devices.model] (simulator only), driver ("vsbench" default, "cia402", "cia401",
                "natnet", "ndi", "qtm": protocol.drivers) and, for a CANopen driver, [devices.canopen]
                (``protocol.canopen_config``; parsed by ``protocol.bench_canopen``: node ids, EDS objects and
                COB-ID collisions checked at load), for a tracker the host reads itself, [devices.tracker]
                (kept raw here, validated by ``protocol.tracker_config``; such an entry is off the bus budget)
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from protocol.busload import DEFAULT_LIMIT, Budget, BusLoadError, Stream
from protocol.spec import DeviceSpec, load_spec
from protocol.toml_table import Key, check_table, check_unknown, check_value
from protocol.tomlfile import FileError, TomlFile

_TOP = {"bench", "bus", "host", "devices", "plant", "faults", "operator"}
_DEVICE_KEYS = {"name", "class", "node", "role", "heartbeat_period_s", "status_period_s", "watchdog_timeout_s",
                "params", "model", "driver", "tracker", "canopen"}


@dataclass(frozen=True)
class DeviceEntry:
    name: str
    device_class: str
    node: int
    role: str
    heartbeat_period_s: float
    status_period_s: float
    watchdog_timeout_s: float
    params: dict = field(default_factory=dict)   # initial configuration, SI, by parameter name
    model: dict = field(default_factory=dict)    # simulator-only physics parameters (raw)
    index: int = 0                               # position in [[devices]] (for error lines)
    driver: str = "vsbench"                      # protocol.drivers: who speaks for the device
    tracker: dict = field(default_factory=dict)  # [devices.tracker]: a host-side tracker's stream (raw)
    canopen: object = None                       # protocol.canopen_config.CanopenConfig of a cia402/cia401 entry

    @property
    def on_bus(self) -> bool:
        """False for a tracker the host reads itself (NatNet, NDI, QTM): no CAN node, no bus traffic."""
        from protocol.drivers import HOST_TRACKER_DRIVERS

        return self.driver not in HOST_TRACKER_DRIVERS


@dataclass(frozen=True)
class Bench:
    name: str
    description: str
    robot: str
    preset: str
    interface: str
    channel: str
    bitrate: int
    host_heartbeat_period_s: float
    control_rate_hz: float
    devices: tuple[DeviceEntry, ...]
    plant: dict
    faults: dict
    operator: dict
    source: TomlFile
    host_node_id: int = 127                      # [host] canopen_node_id: the host's CiA 301 heartbeat id

    @property
    def canopen_devices(self) -> list[DeviceEntry]:
        return [d for d in self.devices if d.canopen is not None]

    def device(self, name: str) -> DeviceEntry:
        for d in self.devices:
            if d.name == name:
                return d
        raise KeyError(name)

    def by_role(self, role: str) -> DeviceEntry:
        for d in self.devices:
            if d.role == role:
                return d
        raise KeyError(role)

    def of_class(self, device_class: str) -> list[DeviceEntry]:
        return [d for d in self.devices if d.device_class == device_class]

    def budget(self, spec: DeviceSpec | None = None, host_command_rate_hz: float | None = None) -> Budget:
        """Worst-case periodic traffic: every device's status (and status2) and heartbeat, the host
        heartbeat, and one command per actuator device at the control rate."""
        from protocol import dbc_layout as L

        spec = spec or load_spec()
        rate = host_command_rate_hz or self.control_rate_hz
        streams = [Stream("HOST_HEARTBEAT", L.HOST["HEARTBEAT"][0], self.host_heartbeat_period_s)]
        if self.canopen_devices:
            from protocol.bench_canopen import canopen_streams

            streams += canopen_streams(self, rate)
        for d in (d for d in self.devices if d.on_bus and d.canopen is None):
            kinds = L.CLASSES[d.device_class]
            streams.append(Stream(f"{d.name}.STATUS", kinds["STATUS"][0], d.status_period_s))
            if "STATUS2" in kinds:
                streams.append(Stream(f"{d.name}.STATUS2", kinds["STATUS2"][0], d.status_period_s))
            streams.append(Stream(f"{d.name}.HEARTBEAT", L.COMMON["HEARTBEAT"][0], d.heartbeat_period_s))
            if d.device_class in ("motor", "daq", "regulator", "sma", "lock"):
                streams.append(Stream(f"{d.name}.COMMAND", kinds["COMMAND"][0], 1.0 / rate))
        return Budget(self.bitrate, tuple(streams))


_BENCH_KEYS = {"name": Key("text", help="the bench's name"), "robot": Key("text", help="model name, e.g. rod-driven"),
               "preset": Key("any", ""), "description": Key("any", "")}
_BUS_KEYS = {"interface": Key("any", "virtual"), "channel": Key("any", None),
             "bitrate": Key("number", 1_000_000, unit="bit/s", lo=10_000, hi=1_000_000)}


def _host_keys(spec: DeviceSpec) -> dict[str, Key]:
    return {"heartbeat_period_s": Key("number", spec.host_heartbeat_period_s, lo=0.001, hi=1.0),
            "control_rate_hz": Key("number", 100.0, lo=1.0, hi=1000.0),
            "canopen_node_id": Key("any", None, help="checked by protocol.bench_canopen.host_node_id")}


def load_bench(path: str | Path, spec: DeviceSpec | None = None, max_load: float | None = DEFAULT_LIMIT) -> Bench:
    """Parse and validate a bench file; raises :class:`FileError` with ``path:line``.

    A bench whose worst-case periodic traffic exceeds ``max_load`` of its bitrate is refused (None: not checked).
    """
    return parse_bench(TomlFile.load(path), spec, max_load)


def parse_bench(doc: TomlFile, spec: DeviceSpec | None = None, max_load: float | None = DEFAULT_LIMIT) -> Bench:
    """A :class:`Bench` from a parsed bench file (see :func:`load_bench`)."""
    from protocol.bench_canopen import check_canopen_bench, host_node_id

    spec = spec or load_spec()
    data = doc.data
    for key in data:
        if key not in _TOP:
            raise doc.error((key,), f"unknown section {key!r} (expected one of {', '.join(sorted(_TOP))})")
    if not isinstance(data.get("bench"), dict):
        raise FileError(doc.path, 1, "missing [bench] section")
    bench = check_table(doc, ("bench",), data["bench"], _BENCH_KEYS)
    bus = check_table(doc, ("bus",), data.get("bus", {}), _BUS_KEYS)
    host = check_table(doc, ("host",), data.get("host", {}), _host_keys(spec))
    hb = host["heartbeat_period_s"]
    host_nid = host_node_id(doc, data.get("host", {}))
    devices = _parse_devices(doc, spec, data.get("devices"), hb)
    result = Bench(name=bench["name"], description=str(bench["description"]), robot=bench["robot"],
                   preset=str(bench["preset"]), interface=str(bus["interface"]),
                   channel=str(bench["name"] if bus["channel"] is None else bus["channel"]),
                   bitrate=int(bus["bitrate"]), host_heartbeat_period_s=hb, control_rate_hz=host["control_rate_hz"],
                   devices=tuple(devices), plant=dict(data.get("plant", {})), faults=dict(data.get("faults", {})),
                   operator=dict(data.get("operator", {})), source=doc, host_node_id=host_nid)
    check_canopen_bench(doc, result, spec)
    if max_load is not None:
        try:
            result.budget(spec).check(max_load)
        except BusLoadError as exc:
            raise doc.error(("bus", "bitrate"), str(exc)) from None
    return result


def _parse_devices(doc: TomlFile, spec: DeviceSpec, raw_devices, hb: float) -> list[DeviceEntry]:
    """Every ``[[devices]]`` entry: names and (class, node) pairs unique, watchdogs above the host heartbeat."""
    if not isinstance(raw_devices, list) or not raw_devices:
        raise doc.error(("devices",), "a bench needs at least one [[devices]] entry")
    devices: list[DeviceEntry] = []
    seen_names: dict[str, int] = {}
    seen_nodes: dict[tuple[str, int], str] = {}
    for i, d in enumerate(raw_devices):
        entry = _parse_device(doc, spec, i, d, raw_devices, seen_names, seen_nodes, hb)
        seen_names[entry.name] = i
        seen_nodes[(entry.device_class, entry.node)] = entry.name
        devices.append(entry)
    for i, d in enumerate(devices):
        if d.watchdog_timeout_s <= hb:
            raise doc.error(("devices", i, "watchdog_timeout_s"),
                            f"device {d.name}: watchdog {d.watchdog_timeout_s} s must exceed the host heartbeat "
                            f"period {hb} s")
    return devices


def _parse_device(doc: TomlFile, spec: DeviceSpec, i: int, d, raw_devices: list, seen_names: dict,
                  seen_nodes: dict, hb: float) -> DeviceEntry:
    """One ``[[devices]]`` entry (index ``i``) against the device spec and the entries before it."""
    from protocol.bench_canopen import free_node, parse_canopen_entry
    from protocol.drivers import DEFAULT_DRIVER, HOST_TRACKER_DRIVERS, drivers_for

    at = ("devices", i)
    if not isinstance(d, dict):
        raise doc.error(at, f"devices[{i}]: expected a table ([[devices]]), got {d!r}")
    check_unknown(doc, at, d, _DEVICE_KEYS, f"devices[{i}]")
    dname = check_value(doc, (*at, "name"), f"devices[{i}].name", d.get("name"), Key("text"))
    if dname in seen_names:
        raise doc.error((*at, "name"), f"device name {dname!r} used twice")
    cls_name = d.get("class")
    if cls_name not in spec.classes:
        raise doc.error((*at, "class"), f"device {dname}: class {cls_name!r} is not one of "
                                        f"{', '.join(spec.classes)}")
    cls = spec.classes[cls_name]
    node = d.get("node")
    if node is None and ("canopen" in d or d.get("driver") in ("cia402", "cia401")):
        # a CANopen entry's node is never on the wire: the lowest free number keeps (class, node) keys unique
        node = free_node(doc, at, dname, cls_name, raw_devices, seen_nodes, spec.max_nodes)
    if isinstance(node, bool) or not isinstance(node, int) or not 0 <= node < spec.max_nodes:
        raise doc.error((*at, "node"), f"device {dname}: node {node!r} must be an integer 0..{spec.max_nodes - 1}")
    if (cls_name, node) in seen_nodes:
        raise doc.error((*at, "node"), f"device {dname}: {cls_name} node {node} already used by "
                                       f"{seen_nodes[(cls_name, node)]}")
    periods = _device_periods(doc, spec, at, d, dname, cls)
    params = _device_params(doc, at, d, dname, cls_name, cls)
    model = d.get("model") or {}
    if not isinstance(model, dict):
        raise doc.error((*at, "model"), f"device {dname}: model must be a table")
    driver = d.get("driver", DEFAULT_DRIVER)
    if driver not in drivers_for(cls_name):
        raise doc.error((*at, "driver"), f"device {dname}: driver {driver!r} is not one for class {cls_name} "
                                         f"(known: {', '.join(drivers_for(cls_name))})")
    tracker = d.get("tracker") or {}
    if not isinstance(tracker, dict) or (tracker and driver not in HOST_TRACKER_DRIVERS):
        raise doc.error((*at, "tracker"), f"device {dname}: a [devices.tracker] table belongs to a tracker with "
                                          f"driver {', '.join(HOST_TRACKER_DRIVERS)}")
    canopen = parse_canopen_entry(doc, at, d, dname, driver, hb)
    if canopen is not None:
        # a CANopen device's heartbeat and watchdog are its 0x1017 / 0x1016 times ([devices.canopen])
        for key in ("heartbeat_period_s", "watchdog_timeout_s"):
            if key in d:
                raise doc.error((*at, key), f"device {dname}: {key} does not apply to a {driver} device; set "
                                            f"heartbeat_producer_ms / heartbeat_consumer_ms in [devices.canopen]")
        periods["heartbeat_period_s"] = canopen.heartbeat_producer_ms / 1000.0
        periods["watchdog_timeout_s"] = canopen.heartbeat_consumer_ms / 1000.0
    return DeviceEntry(dname, cls_name, node, str(d.get("role", dname)), periods["heartbeat_period_s"],
                       periods["status_period_s"], periods["watchdog_timeout_s"], params, model, i, driver, tracker,
                       canopen)


def _device_periods(doc: TomlFile, spec: DeviceSpec, at: tuple, d: dict, dname: str, cls) -> dict[str, float]:
    """Heartbeat, status and watchdog periods of one entry, in the ranges of the class's parameters."""
    periods = {}
    for key, pname, default in (("heartbeat_period_s", "heartbeat_period", cls.heartbeat_period_s),
                                ("status_period_s", "status_period", cls.status_period_s),
                                ("watchdog_timeout_s", "watchdog_timeout", spec.default_watchdog_s)):
        p = cls.params[pname]
        periods[key] = check_value(doc, (*at, key), f"device {dname}: {key}", d.get(key, default),
                                   Key("number", lo=p.minimum, hi=p.maximum))
    return periods


def _device_params(doc: TomlFile, at: tuple, d: dict, dname: str, cls_name: str, cls) -> dict[str, float]:
    """``[devices.params]``: writable parameters of the class by name, SI, in their ranges."""
    params = {}
    raw = d.get("params") or {}
    if not isinstance(raw, dict):
        raise doc.error((*at, "params"), f"device {dname}: params must be a table ([devices.params])")
    for pname, value in raw.items():
        p = cls.params.get(pname)
        if p is None:
            raise doc.error((*at, "params", pname), f"device {dname}: unknown {cls_name} parameter {pname!r} "
                                                    f"(known: {', '.join(sorted(cls.params))})")
        if not p.writable:
            raise doc.error((*at, "params", pname), f"device {dname}: parameter {pname} is read-only")
        params[pname] = check_value(doc, (*at, "params", pname), f"device {dname}: {pname} ({p.unit})", value,
                                    Key("number", lo=p.minimum, hi=p.maximum))
    return params
