"""The simulator's flush without bus faults: every device's frames of a substep go to a link endpoint in
one ``hand_over``, in device order, exactly as sending each device's frames in turn, frame by frame, delivers
them (the reference below), and as the frame-by-frame path a traffic log selects delivers them."""
from __future__ import annotations

import uuid
from pathlib import Path

from firmware_sim.link import link_pair
from firmware_sim.simulator import Simulator
from protocol.bench_file import load_bench
from protocol.clock import SimClock
from protocol.codec import get_codec

ROOT = Path(__file__).resolve().parents[2]


class _Log:
    """A traffic log that keeps what it is given."""

    def __init__(self) -> None:
        self.frames: list = []

    def write(self, msg) -> None:
        self.frames.append(msg)


def _device_by_device(sim: Simulator):
    """The flush as a reference: each device in bench order, each of its frames sent on its own."""
    def flush(t: float) -> None:
        for fw in sim.devices.values():
            out, fw.outbox = fw.outbox, []
            for msg in out:
                sim._send(msg, t)
    return flush


def _run(log, reference: bool = False) -> tuple[list, int]:
    bench = load_bench(ROOT / "benches" / "yang-sma.toml")
    codec = get_codec()
    sim_bus, host_bus = link_pair(f"flush-{uuid.uuid4().hex[:8]}")
    clock = SimClock()
    sim = Simulator(bench, sim_bus, clock, seed=2, log=log)
    if reference:
        sim._flush = _device_by_device(sim)
    handed = []
    hand_over = sim_bus.hand_over
    sim_bus.hand_over = lambda frames: (handed.append(len(frames)), hand_over(frames))
    start = codec.encode("host", "NMT", 0, command=codec.spec.nmt_commands["START"], target_class=0,
                         target_node=255)
    for k in range(1, 401):
        if k == 100:
            host_bus.send(start)
        if k % 20 == 0:
            host_bus.send(codec.encode("host", "HEARTBEAT", 0, state=2, counter=k // 20 & 0xFF))
        clock.advance(0.001)
        sim.step_until(clock.now())
    frames = []
    while (m := host_bus.recv(0.0)) is not None:
        frames.append((m.timestamp, m.arbitration_id, bytes(m.data)))
    assert sim.frames_sent == len(frames) and sim.send_errors == 0
    return frames, max(handed, default=0)


def test_one_hand_over_per_flush_delivers_what_frame_by_frame_sends_deliver():
    handed, largest = _run(None)
    sent, none_handed = _run(_Log())
    reference, _ = _run(None, reference=True)
    assert len(reference) > 500
    assert handed == reference
    assert sent == reference
    assert none_handed == 0                  # a log: frame by frame
    assert largest > 3                       # several devices' frames in one hand_over
