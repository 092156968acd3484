"""Bus-load budget: worst-case bits on the wire of a bench's periodic traffic.

Worst-case length of a classic CAN 2.0A data frame with n data bytes, bit stuffing included
(Davis, Burns, Bril & Lukkien 2007):  bits(n) = 8n + 47 + floor((34 + 8n - 1) / 4).
For n = 8 that is 135 bits; with no stuffing 111 bits (7.4-9 k frames/s at 1 Mbit/s).

A bench on a serial (slcan) adapter has a second limit: the ASCII line between host and adapter.  A
standard frame is ``t`` + 3 id digits + 1 DLC digit + 2 hex digits per data byte + ``\r`` = 6 + 2n bytes,
each 10 bits on an 8N1 UART, so at 115200 baud a line carries at most 11,520 bytes/s: the
:meth:`Budget.line_load` of the traffic against ``baud``.
"""
from __future__ import annotations

from dataclasses import dataclass

DEFAULT_LIMIT = 0.70
SLCAN_FRAME_OVERHEAD_BYTES = 6     # "t", 3 identifier digits, 1 DLC digit, "\r"
UART_BITS_PER_BYTE = 10            # start + 8 data + stop (8N1)
DEFAULT_SLCAN_BAUD = 115_200


class BusLoadError(ValueError):
    """The bench's periodic traffic exceeds the allowed bus load; the text gives the figure and top contributors."""


def worst_case_frame_bits(dlc: int) -> int:
    """Worst-case bits of a standard (11-bit id) data frame with ``dlc`` bytes, stuffing and 3-bit IFS included."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"dlc {dlc} outside 0..8")
    return 8 * dlc + 47 + (34 + 8 * dlc - 1) // 4


def slcan_line_bytes(dlc: int) -> int:
    """Bytes of one standard data frame on an slcan ASCII line (no timestamps)."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"dlc {dlc} outside 0..8")
    return SLCAN_FRAME_OVERHEAD_BYTES + 2 * dlc


@dataclass(frozen=True)
class Stream:
    """One periodic message: ``name``, data length ``dlc`` (bytes), ``period_s``."""

    name: str
    dlc: int
    period_s: float

    @property
    def bits_per_s(self) -> float:
        return worst_case_frame_bits(self.dlc) / self.period_s


@dataclass(frozen=True)
class Budget:
    bitrate: int
    streams: tuple[Stream, ...]

    @property
    def bits_per_s(self) -> float:
        return sum(s.bits_per_s for s in self.streams)

    @property
    def frames_per_s(self) -> float:
        return sum(1.0 / s.period_s for s in self.streams)

    @property
    def load(self) -> float:
        """Fraction of the bitrate used in the worst case."""
        return self.bits_per_s / self.bitrate

    @property
    def line_bytes_per_s(self) -> float:
        """Bytes per second the traffic needs on an slcan serial line."""
        return sum(slcan_line_bytes(s.dlc) / s.period_s for s in self.streams)

    def line_load(self, baud: int = DEFAULT_SLCAN_BAUD) -> float:
        """Fraction of a ``baud`` serial line (8N1) the traffic needs as slcan ASCII."""
        return self.line_bytes_per_s * UART_BITS_PER_BYTE / baud

    def describe_line(self, baud: int = DEFAULT_SLCAN_BAUD) -> str:
        return (f"slcan line {100 * self.line_load(baud):.1f} % of {baud} baud "
                f"({self.line_bytes_per_s:.0f} of {baud / UART_BITS_PER_BYTE:.0f} bytes/s)")

    def check_line(self, baud: int = DEFAULT_SLCAN_BAUD, limit: float = DEFAULT_LIMIT) -> Budget:
        """Raise :class:`BusLoadError` when the slcan line would be loaded above ``limit``."""
        if self.line_load(baud) > limit:
            raise BusLoadError(f"serial line refused: {self.describe_line(baud)} — above the {100 * limit:.0f} % "
                               f"limit (raise the baud rate or the status periods)")
        return self

    def largest(self, n: int = 5) -> list[Stream]:
        return sorted(self.streams, key=lambda s: s.bits_per_s, reverse=True)[:n]

    def describe(self, n: int = 5) -> str:
        top = ", ".join(f"{s.name} {s.bits_per_s / 1e3:.1f} kbit/s ({100 * s.bits_per_s / self.bitrate:.1f} %)"
                        for s in self.largest(n))
        return (f"worst-case bus load {100 * self.load:.1f} % of {self.bitrate / 1e3:g} kbit/s "
                f"({self.frames_per_s:.0f} frames/s); largest: {top}")

    def check(self, limit: float = DEFAULT_LIMIT) -> Budget:
        """Raise :class:`BusLoadError` when the load exceeds ``limit`` (0.70 by default)."""
        if self.load > limit:
            raise BusLoadError(f"bench refused: {self.describe()} — above the {100 * limit:.0f} % limit")
        return self
