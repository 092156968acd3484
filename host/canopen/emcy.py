"""CiA 301 / 402 EMCY codes -> the spec's fault names (``protocol/devices.toml`` [faults]).

Descriptions come from the ``canopen`` library (``EmcyError.get_desc``); this table only says which spec
fault a code family means and whether the device latches it.  Codes 0x81xx (CAN communication: overrun,
error passive, recovered from bus-off) are warnings, the rest latch (a CiA 402 drive enters FAULT).
"""
from __future__ import annotations

from canopen.emcy import EmcyError

# (code, mask, spec fault name, latching): first match wins, most specific first
EMCY_FAULTS = (
    (0x0000, 0xFFFF, "NONE", False),               # error reset / no error
    (0x8611, 0xFFFF, "FOLLOWING_ERROR", True),
    (0x8130, 0xFFFF, "WATCHDOG", True),            # heartbeat / life guard error: the host was lost
    (0x8100, 0xFF00, "NONE", False),               # CAN communication warnings (0x8110, 0x8120, 0x8140)
    (0x8600, 0xFF00, "POSITION_LIMIT", True),      # positioning controller (other than following error)
    (0x2000, 0xF000, "OVER_CURRENT", True),
    (0x4000, 0xF000, "OVER_TEMPERATURE", True),
    (0x5000, 0xF000, "SENSOR", True),              # device hardware
    (0x7300, 0xFF00, "SENSOR", True),              # additional modules: sensor
)
UNMAPPED = "DEVICE_FAULT"                           # any other code: named by its description in the event


def emcy_fault(code: int) -> tuple[str, bool]:
    """(spec fault name, latching) of an EMCY error code."""
    for value, mask, name, latching in EMCY_FAULTS:
        if code & mask == value:
            return name, latching
    return UNMAPPED, True


def decode_emcy(data: bytes) -> dict:
    """The fields of an EMCY payload: code, register, manufacturer bytes, description and spec fault."""
    raw = bytes(data).ljust(8, b"\0")
    code = int.from_bytes(raw[0:2], "little")
    register = raw[2]
    fault, latching = emcy_fault(code)
    desc = EmcyError(code, register, raw[3:8], 0.0).get_desc()
    return {"emcy_code": f"0x{code:04X}", "error_register": register, "description": desc or "unknown",
            "fault": fault, "latching": latching}
