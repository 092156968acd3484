"""Straight-line encoders of the messages a simulated device sends.

    encode = frame_encoder(packer, limits, kind)     # None: a message this module does not handle
    data = encode(signals)                           # bytes, or None: take the general path

One generated Python function per message: each float value clipped to its signal's wire range (a real
sensor saturates there), then packed, byte for byte what ``Firmware._clip`` followed by
:meth:`protocol.packing.MessagePacker.encode` make of the same ``signals``, without their loops over
fields and dictionaries.  It answers None, and leaves ``signals`` as it was, whenever the general path
has something to say: a signal missing or not in the message, or a float value that is not finite (the
codec's error; ``EMCY.value`` may be NaN and is packed as it is).  Messages with a multiplexer are left
to the general path.
"""
from __future__ import annotations

import math
import struct

from protocol.packing import _IDENTITY, _LINEAR, MessagePacker

_F32 = struct.Struct("<f")
_built: dict = {}          # (packer, kind, limits) -> encoder: devices of a class share their messages' encoders


def frame_encoder(packer, limits: dict | None, kind: str):
    """The encoder of one message (see the module docstring), or None for a message it does not handle.

    ``packer``: the message's :class:`MessagePacker`; ``limits``: signal -> (minimum, maximum) of the
    message (None: values are not clipped, only checked to be finite); ``kind``: the message kind."""
    if not isinstance(packer, MessagePacker) or packer.mux_name is not None or not packer.root:
        return None
    key = (packer, kind, None if limits is None else tuple(sorted(limits.items())))
    encode = _built.get(key)
    if encode is None:
        encode = _built[key] = _generate(packer, limits, kind)
    return encode


def _generate(packer: MessagePacker, limits: dict | None, kind: str):
    """Compile the encoder of ``packer``'s message (None if ``limits`` lacks one of its signals)."""
    fields = packer.root
    if limits is not None and any(f[0] not in limits for f in fields):
        return None
    names: dict = {"isfinite": math.isfinite, "pack_f32": _F32.pack, "from_bytes": int.from_bytes}
    lines = ["def encode(signals):",
             f"    if len(signals) != {len(fields)}:",
             "        return None",
             "    try:"]
    lines += [f"        v{k} = signals[{f[0]!r}]" for k, f in enumerate(fields)]
    lines += ["    except KeyError:",
              "        return None"]
    for k, field in enumerate(fields):
        lines += _clip_lines(k, field[0], limits, kind, names)
    for k, field in enumerate(fields):
        lines += _pack_lines(k, field, names)
    lines.append(f"    return payload.to_bytes({packer.length}, 'little')")
    exec(compile("\n".join(lines), f"<frame encoder {packer.message.name}>", "exec"), names)   # noqa: S102
    encode = names["encode"]
    encode.source = "\n".join(lines)
    return encode


def _clip_lines(k: int, name: str, limits: dict | None, kind: str, names: dict) -> list[str]:
    """Source that clips float ``v{k}`` to its range (``Firmware._clip``: only Python floats are clipped)."""
    may_be_nan = kind == "EMCY" and name == "value"
    lo, hi = limits[name] if limits is not None else (None, None)
    names[f"lo{k}"], names[f"hi{k}"] = lo, hi
    clip = []
    if lo is not None:
        clip += [f"if v{k} < lo{k}:", f"    v{k} = lo{k}"]
    if hi is not None:
        clip += [f"{'elif' if clip else 'if'} v{k} > hi{k}:", f"    v{k} = hi{k}"]
    if may_be_nan:
        if not clip:
            return []
        return [f"    if isinstance(v{k}, float) and isfinite(v{k}):"] + ["        " + c for c in clip]
    return ([f"    if isinstance(v{k}, float):",
             f"        if not isfinite(v{k}):",
             "            return None"]
            + ["        " + c for c in clip])


def _pack_lines(k: int, field: tuple, names: dict) -> list[str]:
    """Source that ORs field ``k`` into ``payload`` (``MessagePacker._pack``, operation for operation)."""
    _name, start, mask, _sign, is_float, conversion, scale, offset, conv = field
    names[f"scale{k}"], names[f"offset{k}"], names[f"conv{k}"] = scale, offset, conv
    if conversion == _IDENTITY:
        raw = f"v{k}" if is_float else f"round(v{k})"
    elif conversion == _LINEAR:
        raw = f"(v{k} - offset{k}) / scale{k}"
        if not is_float:
            raw = f"round({raw})"
    else:
        raw = f"conv{k}.numeric_scaled_to_raw(v{k})"
    if is_float:
        raw = f"from_bytes(pack_f32({raw}), 'little')"
    term = f"(({raw}) & {mask}) << {start}"
    return [f"    payload = {term}" if k == 0 else f"    payload |= {term}"]
