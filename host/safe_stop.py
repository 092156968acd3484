"""The operator's stop made by a second host on a bench's bus: ``vsbench stop`` and the view watching a bus.

    node = passive_node(bench, bus, clock)     # a HostNode that sends nothing of its own
    ...                                        # node.poll(): the proxies follow the devices
    result = stop_devices(node, clock, timeout_s=1.0)

:func:`passive_node` is a :class:`host.node.HostNode` for a host that did not arm the bench: its host heartbeat
is off and its CANopen nodes are taken as configured, with no configuration writes, so that hearing a drive's
heartbeat (boot-up, pre-operational, operational) never makes it write by SDO or send NMT PREOP.  It sends no
SYNC and no CiA 301 heartbeat either as long as nobody calls its ``service()`` (only ``poll()`` and
``check()``): the host that armed the bench owns those, and a second producer of them would be wrong.

:func:`stop_devices` is the stop itself: each actuator proxy's own ``safe()`` (what a run's safe stop sends
for it: an SMA driver's current off, a motor's velocity 0, a CiA 402 drive's quick stop; a regulator, lock or
DAQ this host never commanded is left to its device's own NMT STOP safe state, as in a run), then
``node.nmt("STOP")`` (HOST_NMT STOP and, on a bench with CANopen nodes, CiA 301 NMT STOP) every
:data:`STOP_REPEAT_S`, until each on-bus device's heartbeat received after the first STOP reads STOPPED or
FAULT, or ``timeout_s``.  It commands every actuator whatever state was last heard (a run's safe stop skips
the devices not OPERATIONAL: they already hold their safe state).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

STOP_REPEAT_S = 0.1          # NMT STOP again every 100 ms until every device confirmed
POLL_S = 0.002               # bus poll interval while waiting
CONFIRMING_STATES = ("STOPPED", "FAULT")


@dataclass
class StopResult:
    """What came back: ``confirmed`` name -> STOPPED/FAULT; ``missing`` name -> last state heard (None: never);
    ``safe_errors`` name -> why its safe state could not be commanded."""

    confirmed: dict[str, str] = field(default_factory=dict)
    missing: dict[str, str | None] = field(default_factory=dict)
    safe_errors: dict[str, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Every device confirmed (and there was at least one)."""
        return bool(self.confirmed) and not self.missing


def passive_node(bench, bus, clock, log=None, tick: Callable[[float], None] | None = None):
    """A ``HostNode`` on ``bus`` that only listens until told to stop: host heartbeat off, CANopen nodes taken
    as configured with no configuration writes (nothing is written by SDO or sent to pre-operational from it,
    even after a node's boot-up).  Call its ``poll()`` and ``check()``, never ``service()``."""
    from host.node import HostNode

    node = HostNode(bench, bus, clock, log, tick=tick)
    node.heartbeat_enabled = False
    if node.canopen is not None:
        for link in node.canopen.links.values():
            link.configured = True
            link.writes = []
    return node


def command_safe_states(node) -> dict[str, str]:
    """Every actuator proxy's ``safe()``; name -> error text of those that raised (the others are still
    commanded, as in a run's safe stop)."""
    errors = {}
    for proxy in node.proxies.values():
        if proxy.actuator:
            try:
                proxy.safe()
            except Exception as exc:  # keep going: every other device must still stop
                errors[proxy.name] = str(exc)
    return errors


def stop_devices(node, clock, timeout_s: float, *, tick: Callable[[float], None] | None = None,
                 work: Callable[[], object] | None = None) -> StopResult:
    """Command every actuator's safe state, then NMT STOP every :data:`STOP_REPEAT_S` until each on-bus device
    confirmed or ``timeout_s``.  ``work()`` reads the bus between sends (default: ``node.poll()``, its events
    dropped); ``tick(t)`` is called before each (an embedded simulator's ``step_until``, None on a real bus)."""
    if work is None:
        def work() -> None:
            node.poll()
            node.take_events()
    result = StopResult(safe_errors=command_safe_states(node))
    t_stop = clock.now()
    deadline = t_stop + timeout_s
    proxies = [p for p in node.proxies.values() if getattr(p.entry, "on_bus", True)]

    def all_confirmed() -> bool:
        return bool(proxies) and all(confirmed_since(p, t_stop) for p in proxies)

    while True:
        node.nmt("STOP")
        spin(clock, min(deadline, clock.now() + STOP_REPEAT_S), tick, work, all_confirmed)
        if all_confirmed() or clock.now() >= deadline:
            break
    for p in proxies:
        if confirmed_since(p, t_stop):
            result.confirmed[p.name] = p.state
        else:
            result.missing[p.name] = p.state if p.heartbeat_t is not None else None
    return result


def confirmed_since(proxy, t_stop: float) -> bool:
    """``proxy``'s device sent a heartbeat at or after ``t_stop`` reading STOPPED or FAULT."""
    return proxy.heartbeat_t is not None and proxy.heartbeat_t >= t_stop and proxy.state in CONFIRMING_STATES


def spin(clock, until: float, tick, work, done=None) -> None:
    """Call ``tick`` and ``work`` every :data:`POLL_S` on ``clock`` until ``until`` (or ``done()``)."""
    while True:
        now = clock.now()
        if tick is not None:
            tick(now)
        work()
        if now >= until or (done is not None and done()):
            return
        clock.sleep_until(min(until, now + POLL_S))
