"""The object dictionaries of a bench's CANopen devices: EDS loading, the objects each driver needs, PDO layouts.

    od = load_od(Path("protocol/eds/vsbench-cia402.eds"), node_id=3)   # canopen.objectdictionary.import_od
    missing = missing_objects(od, "cia402", cfg)        # ["0x6065:0 following error window", ...]
    DRIVE_PDOS["TPDO1"]                                  # ((0x6041, 0), (0x6064, 0)): statusword, position

The EDS is parsed by the ``canopen`` library (values, data types, limits and defaults come from it); this
module only says which objects the host reads and writes, so that a bench naming an EDS without them is
refused at load instead of failing at arming.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

PROFILE_OF_DRIVER = {"cia402": 402, "cia401": 401}     # 0x1000 low 16 bits

# The mapping the host writes at arming (the EDS default mapping of the project's drive and module).
DRIVE_PDOS = {
    "RPDO1": ((0x6040, 0), (0x607A, 0)),     # controlword, target position
    "TPDO1": ((0x6041, 0), (0x6064, 0)),     # statusword, position actual
    "TPDO2": ((0x606C, 0), (0x6078, 0)),     # velocity actual, current actual
}
ANALOG_IN, ANALOG_OUT = 0x6401, 0x6411
CHANNELS_PER_PDO = 4

_DRIVE_OBJECTS = ((0x1000, 0, "device type"), (0x1016, 1, "consumer heartbeat time"),
                  (0x1017, 0, "producer heartbeat time"), (0x6007, 0, "abort connection option code"),
                  (0x605A, 0, "quick stop option code"), (0x6060, 0, "modes of operation"),
                  (0x6065, 0, "following error window"),
                  (0x607D, 1, "software position limit min"), (0x607D, 2, "software position limit max"),
                  (0x6081, 0, "profile velocity"), (0x6083, 0, "profile acceleration"),
                  (0x6084, 0, "profile deceleration"))
_MODULE_OBJECTS = ((0x1000, 0, "device type"), (0x1016, 1, "consumer heartbeat time"),
                   (0x1017, 0, "producer heartbeat time"))


class EdsError(ValueError):
    """An EDS that cannot be read; the text names the file and the reason."""


@lru_cache(maxsize=32)
def _load(path: str, node_id: int):
    import canopen

    try:
        return canopen.objectdictionary.import_od(path, node_id)
    except Exception as exc:   # the library raises configparser, KeyError, ValueError... on a broken file
        raise EdsError(f"{path}: not a readable EDS ({type(exc).__name__}: {exc})") from None


def load_od(path: Path | str, node_id: int):
    """The object dictionary of ``path`` for ``node_id`` ($NODEID resolved); cached per (path, node)."""
    p = Path(path)
    if not p.is_file():
        raise EdsError(f"{p}: EDS file not found")
    return _load(str(p.resolve()), int(node_id))


def pdo_indices(name: str) -> tuple[int, int]:
    """(communication index, mapping index) of "TPDOn" / "RPDOn"."""
    n = int(name[4:]) - 1
    return (0x1800 + n, 0x1A00 + n) if name.startswith("T") else (0x1400 + n, 0x1600 + n)


def channel_pdo(direction: str, channel: int) -> tuple[str, int]:
    """CiA 401 default mapping: analog input channel k on TPDO2..4, output k on RPDO2..3, 4 per PDO.
    Returns (PDO name, 0-based position in it)."""
    k = int(channel) - 1
    return f"{'T' if direction == 'input' else 'R'}PDO{2 + k // CHANNELS_PER_PDO}", k % CHANNELS_PER_PDO


def channel_direction(channel_role: str) -> str:
    """"input" for channels the host reads (input, monitor, aiN), "output" for set-points (output, aoN)."""
    return "output" if channel_role == "output" or channel_role.startswith("ao") else "input"


def module_pdos(channels: dict) -> dict[str, tuple]:
    """Every PDO (name -> its (index, sub) entries) carrying one of ``channels`` (role -> channel)."""
    out: dict[str, tuple] = {}
    for role, ch in channels.items():
        direction = channel_direction(role)
        name, _ = channel_pdo(direction, ch)
        first = (int(ch) - 1) // CHANNELS_PER_PDO * CHANNELS_PER_PDO + 1
        index = ANALOG_IN if direction == "input" else ANALOG_OUT
        out[name] = tuple((index, first + i) for i in range(CHANNELS_PER_PDO))
    return out


def needed_objects(driver: str, cfg) -> list[tuple[int, int, str]]:
    """(index, subindex, what) of every object the host reads or writes for a device of ``driver``."""
    if driver == "cia402":
        objs = list(_DRIVE_OBJECTS)
        pdos = DRIVE_PDOS
    else:
        objs = list(_MODULE_OBJECTS)
        pdos = module_pdos(cfg.channels)
    for name, entries in pdos.items():
        comm, mapping = pdo_indices(name)
        objs += [(comm, 1, f"{name} COB-ID"), (comm, 2, f"{name} transmission type"),
                 (mapping, 0, f"{name} mapping count")]
        if name.startswith("T"):
            objs.append((comm, 5, f"{name} event timer"))
        objs += [(mapping, i + 1, f"{name} mapped object {i + 1}") for i in range(len(entries))]
        objs += [(index, sub, f"{name} mapped value") for index, sub in entries]
    return objs


def od_variable(od, index: int, subindex: int):
    """The ODVariable at (index, subindex), or None when the EDS lacks it."""
    if index not in od:
        return None
    obj = od[index]
    if hasattr(obj, "subindices") or hasattr(obj, "__getitem__") and not hasattr(obj, "data_type"):
        try:
            return obj[subindex]
        except KeyError:
            return None
    return obj if subindex == 0 else None


def missing_objects(od, driver: str, cfg) -> list[str]:
    """Objects ``driver`` needs that ``od`` lacks, as "0xIIII:S what" (empty: the EDS will do)."""
    seen, out = set(), []
    for index, sub, what in needed_objects(driver, cfg):
        if (index, sub) in seen:
            continue
        seen.add((index, sub))
        if od_variable(od, index, sub) is None:
            out.append(f"0x{index:04X}:{sub} {what}")
    return out


def device_profile(od) -> int | None:
    """The CiA profile number in 0x1000's default (low 16 bits), or None."""
    var = od_variable(od, 0x1000, 0)
    if var is None or var.default is None:
        return None
    return int(var.default) & 0xFFFF
