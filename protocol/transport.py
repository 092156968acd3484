"""Buses from one config: ``BusConfig(interface, channel, bitrate)`` -> a python-can ``BusABC``.

Supported: ``socketcan`` (``can0``/``vcan0``), ``udp_multicast`` (interface-local IPv6 groups only:
``ff11::/16``; python-can's defaults leave the machine and are refused), ``virtual`` (one process), and
``slcan`` (a serial controller speaking the same frames; a pty pair in tests).
"""
from __future__ import annotations

import ipaddress
from dataclasses import dataclass, field

INTERFACES = ("socketcan", "udp_multicast", "virtual", "slcan")
LOCAL_MULTICAST = ipaddress.ip_network("ff11::/16")
DEFAULT_UDP_PORT = 43113


class TransportError(ValueError):
    """A bus configuration that cannot be opened; the text names the field."""


@dataclass(frozen=True)
class BusConfig:
    """Where the bench traffic goes.  ``bitrate`` in bit/s (used for socketcan/slcan and the load budget)."""

    interface: str
    channel: str
    bitrate: int = 1_000_000
    port: int = DEFAULT_UDP_PORT              # udp_multicast only
    tty_baudrate: int = 115_200               # slcan only
    slcan_adapter: bool = False               # slcan only: this end is the USB-CAN adapter (the simulator)
    receive_own_messages: bool = False
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        validate(self)


def validate(cfg: BusConfig) -> None:
    if cfg.interface not in INTERFACES:
        raise TransportError(f"interface {cfg.interface!r} is not one of {', '.join(INTERFACES)}")
    if not cfg.channel:
        raise TransportError(f"channel: empty for interface {cfg.interface}")
    if not isinstance(cfg.bitrate, int) or not 10_000 <= cfg.bitrate <= 1_000_000:
        raise TransportError(f"bitrate {cfg.bitrate!r}: must be an integer from 10000 to 1000000 bit/s")
    if cfg.interface == "udp_multicast":
        check_local_group(cfg.channel)
        if not 1024 <= cfg.port <= 65535:
            raise TransportError(f"port {cfg.port}: must be from 1024 to 65535")


def check_local_group(group: str) -> None:
    """Refuse any multicast group that is not interface-local IPv6 (``ff11::/16``)."""
    try:
        addr = ipaddress.ip_address(group)
    except ValueError:
        raise TransportError(f"channel {group!r}: not an IP address; udp_multicast needs an ff11::/16 group") from None
    if addr.version != 6 or addr not in LOCAL_MULTICAST:
        raise TransportError(
            f"channel {group}: udp_multicast group must be interface-local IPv6 (ff11::/16) so that no "
            f"packet leaves the machine")


def open_bus(cfg: BusConfig):
    """Open the python-can bus described by ``cfg``."""
    import can

    kwargs = dict(cfg.extra)
    if cfg.interface == "socketcan":
        return can.Bus(interface="socketcan", channel=cfg.channel, receive_own_messages=cfg.receive_own_messages,
                       **kwargs)
    if cfg.interface == "udp_multicast":
        from protocol.udp_local import LocalUdpMulticastBus

        return LocalUdpMulticastBus(cfg.channel, cfg.port, receive_own_messages=cfg.receive_own_messages, **kwargs)
    if cfg.interface == "virtual":
        return can.Bus(interface="virtual", channel=cfg.channel, receive_own_messages=cfg.receive_own_messages,
                       **kwargs)
    from protocol.slcan_line import TolerantSlcanBus

    kwargs.setdefault("sleep_after_open", 0.0)
    return TolerantSlcanBus(channel=cfg.channel, tty_baudrate=cfg.tty_baudrate, bitrate=cfg.bitrate,
                            adapter=cfg.slcan_adapter, **kwargs)


def take_bad_lines(bus) -> int:
    """Garbled lines ``bus`` dropped since the last call (a serial slcan line); 0 for any other bus."""
    take = getattr(bus, "take_bad_lines", None)
    return take() if take is not None else 0


def socketcan_available(channel: str = "vcan0") -> tuple[bool, str]:
    """(True, "") when ``channel`` exists as a SocketCAN interface here, else (False, reason)."""
    import os
    import socket

    if not hasattr(socket, "AF_CAN"):
        return False, "this Python has no AF_CAN (SocketCAN) support"
    if not os.path.exists(f"/sys/class/net/{channel}"):
        return (
            False,
            f"no SocketCAN interface {channel} on this kernel (create it with: ip link add dev {channel} type vcan)",
        )
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        s.bind((channel,))
        s.close()
    except OSError as exc:
        return False, f"cannot bind SocketCAN {channel}: {exc}"
    return True, ""
