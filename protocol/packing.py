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

import math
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
        self._packers: tuple | None = None      # compiled on first use: see _compiled_pack
        self._unpackers: tuple | None = None

    def _compiled_pack(self) -> tuple:
        """(root, {mux value: branch}) of ``_pack`` written out as straight-line Python (_compile_pack)."""
        if self._packers is None:
            self._packers = (_compile_pack(self.root), {v: _compile_pack(f) for v, f in self.branches.items()})
        return self._packers

    def _compiled_unpack(self) -> tuple:
        """(root, {mux value: branch}) of ``_unpack`` written out as straight-line Python (_compile_unpack)."""
        if self._unpackers is None:
            self._unpackers = (_compile_unpack(self.root),
                               {v: _compile_unpack(f) for v, f in self.branches.items()})
        return self._unpackers

    # -- encode --------------------------------------------------------------------------------
    def encode(self, values: dict) -> bytes:
        """Payload of ``values`` (every signal of the message for its multiplexer value, as cantools needs)."""
        root, branches = self._packers or self._compiled_pack()
        payload = root(values, 0)
        if self.mux_name is not None:
            payload = branches[values[self.mux_name]](values, payload)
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
        root, branches = self._unpackers or self._compiled_unpack()
        payload = int.from_bytes(data, "little")
        out: dict = {}
        root(payload, out)
        if self.mux_name is not None:
            branch = branches.get(out[self.mux_name])
            if branch is None:
                raise ValueError(f"expected multiplexer id {' or '.join(map(str, sorted(self.branches)))}, "
                                 f"but got {out[self.mux_name]}")
            branch(payload, out)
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


def field_pack_line(k: int, field: tuple, env: dict, first: bool = False) -> str:
    """One line of Python that packs field ``k`` from the local ``v{k}`` into ``payload`` (``_pack``,
    operation for operation; ``first``: the line assigns ``payload`` instead of OR-ing into it), binding its
    constants in ``env`` by name, so that their types stay cantools' own.  Two shortcuts keep the result:
    ``round`` is skipped for a value that is already an int, and a zero offset is not subtracted
    (``x - 0`` is ``x`` for every number, -0.0 included)."""
    _name, start, mask, _sign, is_float, kind, scale, offset, conv = field
    env[f"scale{k}"], env[f"offset{k}"], env[f"conv{k}"] = scale, offset, conv
    env["_f32_pack"], env["_from_bytes"] = _F32.pack, int.from_bytes
    if kind == _IDENTITY:
        raw = f"v{k}" if is_float else f"(v{k} if v{k}.__class__ is int else round(v{k}))"
    elif kind == _LINEAR:
        zero = offset == 0 and math.copysign(1.0, offset) > 0
        raw = f"v{k} / scale{k}" if zero else f"(v{k} - offset{k}) / scale{k}"
        if not is_float:
            raw = f"round({raw})"
    else:
        raw = f"conv{k}.numeric_scaled_to_raw(v{k})"
    if is_float:
        raw = f"_from_bytes(_f32_pack({raw}), 'little')"
    term = f"({raw}) & {mask}" if start == 0 else f"(({raw}) & {mask}) << {start}"
    return f"    payload = {term}" if first else f"    payload |= {term}"


def _compile_pack(fields: tuple):
    """``_pack`` specialised to ``fields``: a function (values, payload) -> payload doing the same operations
    on the same constants, field by field (:func:`field_pack_line`)."""
    env: dict = {}
    lines = ["def pack(values, payload):"]
    for i, field in enumerate(fields):
        env[f"name{i}"] = field[0]
        lines.append(f"    v{i} = values[name{i}]")
        lines.append(field_pack_line(i, field, env))
    lines.append("    return payload")
    exec("\n".join(lines), env)  # noqa: S102 (code built above from the DBC's integer layout only)
    return env["pack"]


def _compile_unpack(fields: tuple):
    """``_unpack`` specialised to ``fields``: a function (payload, out) filling ``out`` in field order."""
    env: dict = {"_f32_unpack": _F32.unpack}
    lines = ["def unpack(payload, out):"]
    for i, (name, start, mask, sign, is_float, kind, scale, offset, conv) in enumerate(fields):
        env[f"name{i}"], env[f"scale{i}"], env[f"offset{i}"], env[f"conv{i}"] = name, scale, offset, conv
        lines.append(f"    raw = (payload >> {start}) & {mask}")
        if is_float:
            lines.append('    raw = _f32_unpack(raw.to_bytes(4, "little"))[0]')
        elif sign:
            lines.append(f"    if raw & {sign}:")
            lines.append(f"        raw -= {sign << 1}")
        if kind == _IDENTITY:
            lines.append(f"    out[name{i}] = raw")
        elif kind == _LINEAR:
            lines.append(f"    out[name{i}] = raw * scale{i} + offset{i}")
        else:
            lines.append(f"    out[name{i}] = conv{i}.raw_to_scaled(raw, False)")
    lines.append("    return None")
    exec("\n".join(lines), env)  # noqa: S102 (code built above from the DBC's integer layout only)
    return env["unpack"]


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
