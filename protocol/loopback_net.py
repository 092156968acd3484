"""An in-process datagram network on a simulated clock: the embedded simulator's stand-in for UDP.

A tracker that streams over the network (NatNet) is served by the simulator and read by the host; in an
embedded run both live in one process on one simulated clock, so their datagrams go through this network
instead of sockets: ``send(src, dst, payload, deliver_at)`` queues, ``recv(addr, now)`` returns what has
arrived at ``addr`` by ``now``.  The two ends find the same network through the bench object they share
(``network_for(bench)``): one network per bench object, so runs in one process never see each other.
Addresses are ``(host, port)`` tuples, as for sockets; nothing here touches a real network.
"""
from __future__ import annotations

import heapq
import itertools
import weakref

_NETWORKS: dict[int, tuple[weakref.ref, LoopbackNetwork]] = {}


class LoopbackNetwork:
    """Datagrams between named endpoints, delivered in order of their ``deliver_at`` time."""

    def __init__(self) -> None:
        self._queues: dict[tuple, list] = {}
        self._seq = itertools.count()
        self.bound: set[tuple] = set()
        self.sent = 0

    def bind(self, addr: tuple) -> None:
        if addr in self.bound:
            raise OSError(f"loopback network: address {addr} already bound")
        self.bound.add(addr)
        self._queues.setdefault(addr, [])

    def unbind(self, addr: tuple) -> None:
        self.bound.discard(addr)
        self._queues.pop(addr, None)

    def send(self, src: tuple, dst: tuple, payload: bytes, deliver_at: float) -> None:
        """Queue ``payload`` for ``dst``; a datagram to an unbound address is lost, as with UDP."""
        queue = self._queues.get(dst)
        if queue is None:
            return
        heapq.heappush(queue, (float(deliver_at), next(self._seq), src, bytes(payload)))
        self.sent += 1

    def recv(self, addr: tuple, now: float) -> list[tuple[float, tuple, bytes]]:
        """Every datagram for ``addr`` due by ``now``: ``(deliver_at, src, payload)``, oldest first."""
        queue = self._queues.get(addr)
        out = []
        while queue and queue[0][0] <= now + 1e-12:
            t, _, src, payload = heapq.heappop(queue)
            out.append((t, src, payload))
        return out


def network_for(owner) -> LoopbackNetwork:
    """The network shared by everything holding ``owner`` (the bench object of an embedded run)."""
    for key in [k for k, (ref, _) in _NETWORKS.items() if ref() is None]:
        del _NETWORKS[key]
    entry = _NETWORKS.get(id(owner))
    if entry is not None and entry[0]() is owner:
        return entry[1]
    net = LoopbackNetwork()
    _NETWORKS[id(owner)] = (weakref.ref(owner), net)
    return net


def existing_network(owner) -> LoopbackNetwork | None:
    """The network of ``owner`` if a simulator in this process created one, else None."""
    entry = _NETWORKS.get(id(owner))
    return entry[1] if entry is not None and entry[0]() is owner else None
