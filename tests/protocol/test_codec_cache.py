"""The codec's decoded-payload cache gives what a fresh decode gives: equal values for a repeated payload,
a frame of its own each time (its signals can be changed without touching the next), its own timestamp,
and every refusal still raised for a malformed frame whose bytes were once good."""
from __future__ import annotations

import can
import pytest

from protocol.codec import Codec
from protocol.errors import ProtocolError


def test_a_repeated_payload_decodes_to_a_fresh_frame_with_the_same_values():
    codec = Codec()
    msg = codec.encode("motor", "STATUS", 2, position=0.0125, velocity=-0.001, current=0.25)
    first = codec.decode(msg)
    first.signals["position"] = 99.0                       # a consumer that edits its frame
    again = codec.decode_raw(msg.arbitration_id, bytearray(msg.data), timestamp=1.5)
    fresh = Codec().decode(msg)                             # no cache yet
    assert again.signals == fresh.signals and again.signals is not first.signals
    assert (again.device_class, again.kind, again.node, again.name) == (fresh.device_class, fresh.kind, 2, fresh.name)
    assert again.timestamp == 1.5


def test_a_known_payload_with_a_wrong_dlc_or_as_a_remote_frame_is_still_refused():
    codec = Codec()
    msg = codec.encode("motor", "STATUS", 2, position=0.0125, velocity=-0.001, current=0.25)
    codec.decode(msg)
    with pytest.raises(ProtocolError) as err:
        codec.decode_raw(msg.arbitration_id, bytes(msg.data), dlc=len(msg.data) - 1)
    assert err.value.reason == "WRONG_DLC"
    remote = can.Message(arbitration_id=msg.arbitration_id, data=msg.data, is_remote_frame=True, is_extended_id=False)
    with pytest.raises(ProtocolError) as err:
        codec.decode(remote)
    assert err.value.reason == "BAD_FRAME"


def test_the_compiled_limit_check_agrees_with_the_signal_loop():
    """decode's compiled in-range check is True exactly when every signal is within its limits (the very
    limits, one step beyond them, NaN, random payloads), and the loop that names the offending signal then
    finds none."""
    import math
    import random

    from protocol.codec import _compile_in_range

    codec, rng = Codec(), random.Random(7)
    for frame_id, info in codec._by_id.items():
        if info.mux_name is not None:
            continue
        in_range = _compile_in_range(info)
        cases = [{sig: lo for sig, lo, _, _ in info.checks}, {sig: hi for sig, _, hi, _ in info.checks}]
        for k, (sig, lo, hi, _) in enumerate(info.checks):
            beyond = dict(cases[k % 2])
            beyond[sig] = math.nextafter(hi, math.inf) if k % 2 else math.nextafter(lo, -math.inf)
            cases += [beyond, {**cases[0], sig: math.nan}]
        for _ in range(3):
            cases.append(info.packer.decode(bytes(rng.getrandbits(8) for _ in range(info.message.length))))
        for signals in cases:
            within = all(lo <= signals[sig] <= hi for sig, lo, hi, _ in info.checks)
            assert in_range(signals) is within, (info.message.name, signals)
            if within:
                Codec._refuse_out_of_range(info, signals, frame_id)      # raises nothing


def test_new_frame_is_the_dataclass_frame():
    import dataclasses

    from protocol.codec import Frame, new_frame

    args = ("motor", "STATUS", 2, "MOTOR2_STATUS", {"position": 0.5}, 1.25)
    fast, slow = new_frame(*args), Frame(*args)
    assert type(fast) is Frame and fast == slow and repr(fast) == repr(slow)
    assert dataclasses.asdict(fast) == dataclasses.asdict(slow)
    hashable = ("host", "NMT", 0, "HOST_NMT", (), 0.0)
    assert hash(new_frame(*hashable)) == hash(Frame(*hashable))
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.kind = "HEARTBEAT"
    assert new_frame(*args[:5]).timestamp == 0.0
