"""Device proxies, one per class, speaking SI units over ``host.node.HostNode``.

``make_proxy(entry, node)`` builds the proxy of a bench device entry.  Commands are validated against the
device's limits before sending (:class:`CommandError`, nothing sent); ``config(...)`` waits for the
CONFIG_RESP (:class:`ConfigError` on timeout or refusal); ``status``/``age(now)`` give the latest status.
"""
from host.devices.actuators import DaqProxy, LockProxy, MotorProxy, RegulatorProxy, SmaProxy
from host.devices.base import CommandError, ConfigError, DeviceProxy
from host.devices.sensors import LoadcellProxy, TrackerProxy

PROXIES = {"motor": MotorProxy, "sma": SmaProxy, "regulator": RegulatorProxy, "lock": LockProxy, "daq": DaqProxy,
           "loadcell": LoadcellProxy, "tracker": TrackerProxy}


def make_proxy(entry, node) -> DeviceProxy:
    """The proxy of a bench entry, chosen by its driver (vsbench protocol, CANopen, host-read tracker)."""
    if getattr(entry, "canopen", None) is not None:
        from host.canopen import make_canopen_proxy

        return make_canopen_proxy(entry, node)
    if not getattr(entry, "on_bus", True):     # a tracker the host reads itself (NatNet, NDI, QTM)
        from host.trackers.proxy import HostTrackerProxy

        return HostTrackerProxy(entry, node)
    return PROXIES[entry.device_class](entry, node)


__all__ = ["CommandError", "ConfigError", "DeviceProxy", "make_proxy", "PROXIES", "MotorProxy", "SmaProxy",
           "RegulatorProxy", "LockProxy", "DaqProxy", "LoadcellProxy", "TrackerProxy"]
