"""The CANopen part of a bench entry (``driver = "cia402"`` or ``"cia401"``): node, EDS, units, channels.

A bench device on a commercial CANopen device keeps its project ``class`` and ``role`` (so the runner,
the control loops and the plant see a motor, a load cell or a regulator exactly as on the project's own
protocol) and adds a ``[devices.canopen]`` table::

    [[devices]]
    name = "rod11"
    class = "motor"
    role = "rod:1:1"
    driver = "cia402"
    [devices.canopen]
    node_id = 1                      # CiA 301 node id, 1..127
    eds = "../protocol/eds/vsbench-cia402.eds"   # relative to the bench file
    mode = "csp"                     # "pp" profile position | "csp" cyclic synchronous position
    counts_per_m = 4096000.0         # encoder increments per metre of slider travel
    heartbeat_producer_ms = 100      # 0x1017 written to the device
    heartbeat_consumer_ms = 250      # 0x1016: the device watches the host's CiA 301 heartbeat

    [[devices]]
    name = "f11"
    class = "loadcell"
    role = "rodforce:1:1"
    driver = "cia401"
    [devices.canopen]
    node_id = 7                      # several entries may share one I/O module (one node id, one EDS)
    eds = "../protocol/eds/vsbench-cia401.eds"
    channels = { input = 1 }         # role of the channel -> 1-based channel number (0x6401 / 0x6411 sub)
    scale = { input = 0.001 }        # SI unit per raw count
    offset = { input = 0.0 }         # SI value at raw 0

A regulator on an I/O module is a composite: ``channels = { output = 1, monitor = 5 }`` (analog output
0x6411 sub 1 is the set-point, analog input 0x6401 sub 5 the pressure monitor).

Units of the CiA 402 objects: positions in increments (``counts_per_m``), velocities in increments per
second (``velocity_counts_per_m_s``, default ``counts_per_m``), current actual 0x6078 in thousandths of
the rated current (``current_units_per_a``, default 1000: mA, as drives configured with a 1 A rated
current report it).  Every default is a named assumption, changed per entry in the bench file.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

CIA402_MODES = {"pp": 1, "csp": 8}          # name -> modes of operation 0x6060 value

# Assumed defaults (each can be set per entry in [devices.canopen]):
DEFAULT_HEARTBEAT_PRODUCER_MS = 100          # a drive's heartbeat every 100 ms: 3 missed = 0.3 s to notice
DEFAULT_HEARTBEAT_CONSUMER_MS = 250          # the drive stops 250 ms after the host's last heartbeat
DEFAULT_CURRENT_UNITS_PER_A = 1000.0         # 0x6078 in mA (per mille of a 1 A rated current)
DEFAULT_HOST_NODE_ID = 127                   # the host's CiA 301 heartbeat on 0x700 + 127 (assumed: last id)


@dataclass(frozen=True)
class CanopenConfig:
    """The validated ``[devices.canopen]`` table of one bench entry, in SI units where it has units."""

    node_id: int
    eds: Path                                            # absolute path, resolved from the bench file
    mode: str | None = None                              # cia402 only: "pp" | "csp"
    counts_per_m: float | None = None                    # cia402 only
    velocity_counts_per_m_s: float | None = None         # cia402 only; None: counts_per_m
    current_units_per_a: float = DEFAULT_CURRENT_UNITS_PER_A
    following_error_window_m: float | None = None        # cia402: 0x6065 (None: keep the EDS default)
    channels: dict = field(default_factory=dict)         # cia401: channel role -> 1-based channel
    scale: dict = field(default_factory=dict)            # cia401: channel role -> SI per raw count
    offset: dict = field(default_factory=dict)           # cia401: channel role -> SI at raw 0
    heartbeat_producer_ms: int = DEFAULT_HEARTBEAT_PRODUCER_MS
    heartbeat_consumer_ms: int = DEFAULT_HEARTBEAT_CONSUMER_MS

    @property
    def velocity_scale(self) -> float:
        """Drive velocity units per m/s."""
        if self.velocity_counts_per_m_s is not None:
            return float(self.velocity_counts_per_m_s)
        return float(self.counts_per_m or 0.0)

    def to_raw(self, channel_role: str, value_si: float) -> int:
        """SI value of a CiA 401 channel -> its raw integer (rounded)."""
        return round((float(value_si) - float(self.offset.get(channel_role, 0.0)))
                     / float(self.scale.get(channel_role, 1.0)))

    def from_raw(self, channel_role: str, raw: int) -> float:
        """Raw integer of a CiA 401 channel -> SI value."""
        return float(raw) * float(self.scale.get(channel_role, 1.0)) + float(self.offset.get(channel_role, 0.0))
