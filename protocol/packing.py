"""Bit packing of bench.dbc messages on Python integers: what cantools' ``Message.encode(scaling=True,
strict=False)`` and ``Message.decode(decode_choices=False, scaling=True)`` produce, for the messages of
this bench (little-endian signals, at most one multiplexer), in a fraction of the time.

    packer = MessagePacker(db.get_message_by_name("MOTOR0_STATUS"))
    data = packer.encode({"position": 0.01, "velocity": 0.0, "current": 0.2})     # bytes
    packer.decode(data)            # {"position": 0.01, ...}, the same values and types as cantools

The payload is one little-endian integer; a signal is ``(payload >> start) & mask`` (two's complement when
signed, IEEE float32 when the signal is a float).  Scaling goes through the signal's own cantools
conversion formulas (raw * scale + offset; round((value - offset) / scale)), so values and their types are
cantools' own.  :func:`packer_for` says None for a message outside that subset (big-endian signals, nested
multiplexers): callers then use cantools.  ``tests/protocol/test_packing.py`` checks every message of
bench.dbc against cantools, bit for bit.
"""
from __future__ import annotations

import struct

_F32 = struct.Struct("<f")
_IDENTITY, _LINEAR, _OTHER = 0, 1, 2


def _field(sig) -> tuple:
    conv = sig.conversion
    kind_name = type(conv).__name__
    inner = getattr(conv, "_conversion", conv)        # a signal with choices scales through its inner one
    inner_name = type(inner).__name__
    if inner_name == "IdentityConversion":
        kind = _IDENTITY
    elif inner_name == "LinearConversion":
        kind = _LINEAR
    else:
        kind = _OTHER
    if kind_name not in ("IdentityConversion", "LinearConversion", "NamedSignalConversion"):
        kind = _OTHER
    mask = (1 << sig.length) - 1
    sign = 1 << (sig.length - 1) if sig.is_signed and not sig.is_float else 0
    return (sig.name, sig.start, mask, sign, sig.is_float, kind, conv.scale, conv.offset, inner)


class MessagePacker:
    """Encoder and decoder of one cantools message (see the module docstring)."""

    def __init__(self, message) -> None:
        # cantools' own codec tree (root signals in its order; one multiplexer's branches, each of which
        # cantools knows, including a branch with no signals of its own, e.g. a motor's mode DISABLE)
        tree = message._codecs
        self.message = message
        self.length = message.length
        self.root = tuple(_field(s) for s in tree["signals"])
        muxes = tree["multiplexers"]
        self.mux_name = next(iter(muxes), None)
        self.branches = {v: tuple(_field(s) for s in node["signals"])
                         for v, node in (muxes[self.mux_name].items() if self.mux_name else ())}

    # -- encode --------------------------------------------------------------------------------
    def encode(self, values: dict) -> bytes:
        """Payload of ``values`` (every signal of the message for its multiplexer value, as cantools needs)."""
        payload = self._pack(self.root, values, 0)
        if self.mux_name is not None:
            payload = self._pack(self.branches[values[self.mux_name]], values, payload)
        return payload.to_bytes(self.length, "little")

    @staticmethod
    def _pack(fields: tuple, values: dict, payload: int) -> int:
        for name, start, mask, _sign, is_float, kind, scale, offset, conv in fields:
            value = values[name]
            if kind == _IDENTITY:
                raw = value if is_float else round(value)
            elif kind == _LINEAR:
                raw = (value - offset) / scale
                if not is_float:
                    raw = round(raw)
            else:
                raw = conv.numeric_scaled_to_raw(value)
            if is_float:
                raw = int.from_bytes(_F32.pack(raw), "little")
            payload |= (raw & mask) << start
        return payload

    # -- decode --------------------------------------------------------------------------------
    def decode(self, data: bytes) -> dict:
        """Signal values of a payload of the message's length (ValueError for an undefined multiplexer value)."""
        payload = int.from_bytes(data, "little")
        out: dict = {}
        self._unpack(self.root, payload, out)
        if self.mux_name is not None:
            branch = self.branches.get(out[self.mux_name])
            if branch is None:
                raise ValueError(f"expected multiplexer id {' or '.join(map(str, sorted(self.branches)))}, "
                                 f"but got {out[self.mux_name]}")
            self._unpack(branch, payload, out)
        return out

    @staticmethod
    def _unpack(fields: tuple, payload: int, out: dict) -> None:
        for name, start, mask, sign, is_float, kind, scale, offset, conv in fields:
            raw = (payload >> start) & mask
            if is_float:
                raw = _F32.unpack(raw.to_bytes(4, "little"))[0]
            elif sign and raw & sign:
                raw -= sign << 1
            if kind == _IDENTITY:
                out[name] = raw
            elif kind == _LINEAR:
                out[name] = raw * scale + offset
            else:
                out[name] = conv.raw_to_scaled(raw, False)


def packer_for(message) -> MessagePacker | None:
    """The packer of a cantools message, or None when it is outside the subset this module packs."""
    tree = getattr(message, "_codecs", None)
    if not isinstance(tree, dict) or "signals" not in tree or "multiplexers" not in tree:
        return None                     # another cantools version: its own encode/decode are used
    if any(s.byte_order != "little_endian" or (s.is_float and s.length != 32) for s in message.signals):
        return None
    muxes = tree["multiplexers"]
    if len(muxes) > 1 or any(node["multiplexers"] for branches in muxes.values() for node in branches.values()):
        return None
    return MessagePacker(message)
