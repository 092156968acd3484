"""The host's side of CANopen bench devices (CiA 301 master, CiA 402 drives, CiA 401 I/O channels).

``make_master(node)`` gives the :class:`~host.canopen.master.CanopenMaster` of a bench with ``cia402`` /
``cia401`` entries (None otherwise); ``make_canopen_proxy(entry, node)`` the proxy of one such entry, of
the same device class, states and SI signals as its project-protocol counterpart.  Built on the
``canopen`` library's object dictionary (EDS import, value encoding), SDO constants and abort texts,
NMT state codes, EMCY descriptions and CiA 402 (p402) state tables; the blocking parts of the library
(SDO client waits, Notifier threads, periodic tasks) are replaced by work advanced from the host node's
poll on the injected clock (see ``host.canopen.sdo`` and ``host.canopen.master``).
"""
from __future__ import annotations


def make_master(node):
    if not any(getattr(d, "canopen", None) is not None for d in node.bench.devices):
        return None
    from host.canopen.master import CanopenMaster

    return CanopenMaster(node)


def make_canopen_proxy(entry, node):
    from host.canopen.proxies import PROXIES

    cls = PROXIES.get((entry.driver, entry.device_class))
    if cls is None:
        raise ValueError(f"{entry.name}: no {entry.driver} proxy for class {entry.device_class}")
    return cls(entry, node)
