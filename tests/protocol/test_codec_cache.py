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
