"""Position trackers the host reads itself, one source per ``driver`` of a bench's tracker entry.

    natnet   OptiTrack Motive's NatNet stream, unicast UDP (host.trackers.natnet)
    ndi      NDI Aurora / Polaris on USB serial through scikit-surgerynditracker (host.trackers.ndi)
    qtm      Qualisys Track Manager's real-time protocol through qtm-rt (host.trackers.qtm)
    vsbench  the lab's own CAN tracker board: host.devices.sensors.TrackerProxy on the bus, no source here

Each source delivers :class:`host.trackers.source.Frame` objects (exposure time on the host clock, rigid
bodies and labeled markers in the tracker's frame) to :class:`host.trackers.proxy.HostTrackerProxy`, which
keeps the interface of the CAN tracker's proxy.
"""
from __future__ import annotations


def make_source(config, bench, clock):
    """The source of a host-side tracker.  NatNet on a simulated clock, or with an in-process simulator
    serving this bench, goes over protocol.loopback_net; otherwise over UDP."""
    if config.driver == "natnet":
        from host.trackers.natnet import NatNetSource
        from protocol.loopback_net import existing_network, network_for

        if not clock.is_real_time:
            return NatNetSource(config, network_for(bench))
        return NatNetSource(config, find_network=lambda: existing_network(bench))
    if config.driver == "ndi":
        from host.trackers.ndi import NdiSource

        return NdiSource(config, clock)
    if config.driver == "qtm":
        from host.trackers.qtm import QtmSource

        return QtmSource(config, clock)
    raise ValueError(f"no host-side source for tracker driver {config.driver!r}")
