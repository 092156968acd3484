"""`vsbench sim --bench benches/isbister-endoscope-optitrack.toml` as its own process, and a NatNet client that
is not the host - the `natnet` library's NatNetClient in unicast mode on 127.0.0.1 - receiving its stream."""
from __future__ import annotations

import socket
import threading
import time

import pytest
from trackerrun import OPTITRACK

from firmware_sim.process import SimProcess
from hil.harness import unique_group

pytestmark = pytest.mark.realtime

natnet = pytest.importorskip("natnet")


class LoopbackNatNetClient(natnet.NatNetClient):
    """The library's client with its unicast data socket bound to 127.0.0.1 (the library binds every interface;
    in unicast no frame ever reaches that socket: they come back to the command socket)."""

    def _NatNetClient__create_data_socket(self, port):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.settimeout(0.0)
        return s


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_natnet_library_receives_tip_and_base_bodies_at_the_bench_rate():
    port = _free_udp_port()
    with SimProcess(OPTITRACK, ["--interface", "udp_multicast", "--channel", unique_group()],
                    extra=["--natnet-port", str(port)], duration_s=30.0) as sim:
        assert f"natnet {port} on 127.0.0.1" in sim.ready_line
        client = LoopbackNatNetClient(server_ip_address="127.0.0.1", local_ip_address="127.0.0.1",
                                      command_port=port, data_port=port + 1, use_multicast=False)
        frames, descriptions = [], []
        lock = threading.Lock()

        def on_frame(frame):
            with lock:
                frames.append((time.monotonic(), frame))

        client.on_data_frame_received_event.handlers.append(on_frame)
        client.on_data_description_received_event.handlers.append(descriptions.append)
        client.connect(timeout=10.0)
        try:
            assert client.server_info.nat_net_protocol_version.major == 4
            client.request_modeldef()
            client.run_async()
            time.sleep(0.3)                        # let the stream settle, then count over 2 s of wall time
            with lock:
                n0 = len(frames)
            t0 = time.monotonic()
            time.sleep(2.0)
            with lock:
                window = [f for t, f in frames[n0:] if t <= t0 + 2.0]
        finally:
            client.shutdown()
    rate = len(window) / 2.0
    assert rate == pytest.approx(100.0, rel=0.10), f"{len(window)} frames in 2 s"
    numbers = [f.prefix.frame_number for f in window]
    assert numbers == sorted(numbers) and numbers[-1] - numbers[0] + 1 == pytest.approx(len(window), rel=0.10)
    stamps = [f.suffix.timestamp for f in window]
    assert (stamps[-1] - stamps[0]) / (len(stamps) - 1) == pytest.approx(0.01, rel=1e-3)   # on the 100 Hz grid
    for f in window:
        assert {rb.id_num for rb in f.rigid_bodies} == {1, 2}
        assert all(rb.tracking_valid for rb in f.rigid_bodies)
        assert sorted(m.marker_id for m in f.labeled_markers if m.model_id == 2) == [1, 2, 3, 4]
    base = next(rb for rb in window[-1].rigid_bodies if rb.id_num == 2)
    assert base.pos == pytest.approx((0.05, -0.02, 0.01), abs=1e-3)        # the bench's tracker frame offset
    assert descriptions and {d.name: d.id_num for d in descriptions[0].rigid_bodies} == {"tip": 1, "base": 2}
