"""HostNode's fast paths against its plain ones, frame by frame and service by service.

The routes (a payload seen before skips the codec) and the skipped supervision passes (no device or the
bus can cross its limit yet) must give exactly what the codec-every-frame, full-pass node gives: the same
events at the same service call, proxy state, listener frames, rows and counters, also for malformed
frames whose payload was once good and for devices that fall silent and come back."""
from __future__ import annotations

import collections
import math

import can
import hostfake
import pytest

from host.node import HostNode
from protocol.bench_file import load_bench
from protocol.clock import SimClock
from protocol.codec import get_codec
from protocol.spec import load_spec

STEP_S = 0.0015


class _Bus:
    def __init__(self) -> None:
        self.inbox: collections.deque = collections.deque()
        self.sent = 0

    def recv(self, timeout=None):
        return self.inbox.popleft() if self.inbox else None

    def send(self, msg, timeout=None) -> None:
        self.sent += 1

    def shutdown(self) -> None:
        pass


class _NoRoutes(dict):
    """A routes table that keeps nothing: every frame goes through the codec and ``_dispatch``."""

    def __setitem__(self, key, value) -> None:
        pass


def _traffic(bench, t_end: float) -> list[tuple[float, list[tuple]]]:
    """(service time, [(id, data, dlc, extended, remote)]) of a bench whose devices repeat a few payloads,
    raise EMCY, answer a config request, fall silent or lose only their heartbeat, and send bad frames."""
    codec, spec = get_codec(), load_spec()
    out = []
    counters = collections.Counter()
    k = 0
    t = 0.0
    while t < t_end:
        t = round(k * STEP_S, 9)
        frames = []
        for i, d in enumerate(bench.devices):
            cls, node = d.device_class, d.node
            silent = d.name == "rod12" and 1.0 <= t < 1.6
            if silent:
                continue
            if k % 60 == i and not (d.name == "sma1" and 1.2 <= t < 2.2):
                c = counters[d.name]
                counters[d.name] = (c + 1) & 0xFF
                state = "OPERATIONAL" if t > 0.3 else "PREOP"
                frames.append(codec.encode(cls, "HEARTBEAT", node, state=spec.states[state], fault_code=0,
                                           counter=c, rx_errors=0))
            if k % 7 == i % 7:
                level = (k // 20) % 3           # three payloads, repeated
                values = {}
                for sig in codec.signal_names(cls, "STATUS", None):
                    lo, hi = codec.limits(cls, "STATUS", sig)
                    values[sig] = lo + (hi - lo) * level / 4 if sig not in ("marker", "valid") else 0
                if cls == "tracker":
                    values.update(marker=0, valid=1)
                frames.append(codec.encode(cls, "STATUS", node, **values))
        if k == 500:
            frames.append(codec.encode("sma", "EMCY", 0, fault_code=spec.faults["WRONG_STATE"].code,
                                       state=spec.states["PREOP"], detail=3, value=math.nan))
            frames.append(codec.encode("motor", "CONFIG_RESP", 0, op=0, param=1, seq=7, result=0, value=0.5))
        msgs = [(m.arbitration_id, bytes(m.data), m.dlc, False, False) for m in frames]
        if k % 97 == 5 and msgs:     # a once-good payload, now malformed: short, a wrong DLC, remote, extended
            aid, data, dlc, _, _ = msgs[0]
            msgs += [(aid, data[:-1], dlc - 1, False, False), (aid, data, dlc - 1, False, False),
                     (aid, data, dlc, False, True), (aid, data, dlc, True, False)]
        out.append((t, msgs))
        k += 1
    return out


def _message(t, aid, data, dlc, extended, remote) -> can.Message:
    msg = can.Message(timestamp=t, arbitration_id=aid, data=data, dlc=dlc, is_extended_id=extended,
                      channel="link-7", check=False)
    msg.is_remote_frame = remote         # with its payload kept (python-can's constructor drops it)
    return msg


def _observe(node) -> list:
    seen = [node.malformed, node.foreign, node.frames_received, node.silent]
    for p in node.proxies.values():
        seen.append((p.name, p.state, p.fault, p.heartbeat_t, p.heard_t, p.heartbeat_counter, p.lost, p.status,
                     p.status_t, p.status2, p.last_emcy, dict(p._config_responses), list(p.row().items())))
    return seen


@pytest.fixture
def bench(tmp_path):
    return load_bench(hostfake.write_bench(tmp_path))


def test_routed_frames_and_skipped_checks_match_the_plain_node(bench):
    traffic = _traffic(bench, 3.0)
    nodes, heard = [], []
    for plain in (False, True):
        clock, bus = SimClock(), _Bus()
        node = HostNode(bench, bus, clock)
        frames: list = []
        node.listeners.append(lambda f, t, frames=frames: frames.append((f, t)))
        if plain:
            node._routes = _NoRoutes()
            node.check = node._check_all
        nodes.append((node, clock, bus))
        heard.append(frames)
    history: list[list] = [[], []]
    for t, msgs in traffic:
        for i, (node, clock, bus) in enumerate(nodes):
            clock.sleep_until(t)
            bus.inbox.extend(_message(t, *m) for m in msgs)
            node.service()
            history[i].append(([(e.t, e.kind, e.device, e.detail) for e in node.take_events()], _observe(node)))
    fast, plain = history
    assert len(fast[0]) == len(plain[0])
    for step, (a, b) in enumerate(zip(fast, plain)):
        assert a == b, f"service {step} at t={traffic[step][0]}"
    kinds = {e[1] for events, _ in plain for e in events}
    assert {"heartbeat_lost", "heartbeat_back", "emcy", "state_change"} <= kinds    # the scenario does happen
    assert nodes[0][0].malformed == nodes[1][0].malformed > 0
    assert len(nodes[0][0]._routes) > 0
    assert [(f.device_class, f.kind, f.node, f.name, f.signals, f.timestamp, t) for f, t in heard[0]] == \
        [(f.device_class, f.kind, f.node, f.name, f.signals, f.timestamp, t) for f, t in heard[1]]


def test_a_listener_editing_its_frame_does_not_change_the_next_one(bench):
    clock, bus = SimClock(), _Bus()
    node = HostNode(bench, bus, clock)
    got = []

    def edit(frame, t):
        got.append(dict(frame.signals))
        frame.signals["position"] = 99.0

    node.listeners.append(edit)
    msg = get_codec().encode("motor", "STATUS", 0, position=0.0125, velocity=-0.001, current=0.25)
    for _ in range(3):
        bus.inbox.append(_message(0.0, msg.arbitration_id, bytes(msg.data), msg.dlc, False, False))
        node.poll()
    assert got[0] == got[1] == got[2] and got[0]["position"] != 99.0
    assert node.proxies["rod11"].status == got[0]


def test_supervision_is_not_skipped_past_a_limit(bench):
    """A device heard once and then silent is lost at the first service past 3 periods, as a full pass says."""
    clock, bus = SimClock(), _Bus()
    node = HostNode(bench, bus, clock)
    node.service()
    period = 3 * node.proxies["rod11"].entry.heartbeat_period_s
    t_lost = []
    for k in range(1, 400):
        clock.sleep_until(k * 0.001)
        node.service()
        t_lost += [e.t for e in node.take_events() if e.kind == "heartbeat_lost"]
    first = min(t_lost)
    assert first - node.started_t > period and first - 0.001 - node.started_t <= period + 1e-12
