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

Payload cache: a message of integer signals with linear scaling maps equal clipped values to equal bytes
(each signal's raw value is ``round`` of the same arithmetic on equal numbers, whatever their type once
clipped), so its encoder keeps the payloads it made by those values (a held drive's STATUS2, a heartbeat).  A message
whose values rarely repeat (a noisy sensor) stops looking them up after a full cache with fewer than one
hit in five lookups, and tries again every ``REPROBE_CALLS`` frames.  The cache only saves work: the
bytes are those of packing the values again.
"""
from __future__ import annotations

import math

from protocol.packing import _IDENTITY, _LINEAR, MessagePacker, field_pack_line

CACHE_SIZE = 512            # payloads kept per message (a heartbeat's counter alone has 256)
REPROBE_CALLS = 8 * CACHE_SIZE
_built: dict = {}           # (packer, kind, limits) -> encoder: devices of a class share their messages' encoders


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
    # equal values give equal bytes only without float32 signals (-0.0 == 0.0) and through the conversions
    # whose arithmetic is the same for every type of number (cantools' others are its own)
    cached = all(not f[4] and f[5] in (_IDENTITY, _LINEAR) for f in fields)
    names: dict = {"isfinite": math.isfinite, "payloads": {}, "caching": True, "hits": 0, "idle_left": 0}
    lines = ["def encode(signals):"]
    if cached:
        lines.append("    global caching, hits, idle_left")
    lines += [f"    if len(signals) != {len(fields)}:",
              "        return None",
              "    try:"]
    lines += [f"        v{k} = signals[{f[0]!r}]" for k, f in enumerate(fields)]
    lines += ["    except KeyError:",
              "        return None"]
    for k, field in enumerate(fields):
        lines += _clip_lines(k, field, limits, kind, names)
    if cached:
        lines += _lookup_lines(len(fields))
    for k, field in enumerate(fields):
        lines.append(field_pack_line(k, field, names, first=k == 0))
    lines.append(f"    data = payload.to_bytes({packer.length}, 'little')")
    if cached:
        lines += _store_lines()
    lines.append("    return data")
    source = "\n".join(lines + _review_lines() if cached else lines)
    exec(compile(source, f"<frame encoder {packer.message.name}>", "exec"), names)   # noqa: S102
    encode = names["encode"]
    encode.source = source
    encode.namespace = names          # the cache and its statistics, for tests
    return encode


def _clip_lines(k: int, field: tuple, limits: dict | None, kind: str, names: dict) -> list[str]:
    """Source that clips float ``v{k}`` to its range (``Firmware._clip``: only Python floats are clipped)."""
    name = field[0]
    may_be_nan = kind == "EMCY" and name == "value"
    lo, hi = limits[name] if limits is not None else (None, None)
    names[f"lo{k}"], names[f"hi{k}"] = lo, hi
    clip = []
    if lo is not None:
        clip += [f"if v{k} < lo{k}:", f"    v{k} = lo{k}"]
    if hi is not None:
        clip += [f"{'elif' if clip else 'if'} v{k} > hi{k}:", f"    v{k} = hi{k}"]
    # an integer signal mostly gets ints: one type test skips the float test for them
    test = f"v{k}.__class__ is not int and isinstance(v{k}, float)" if not field[4] and field[5] == _IDENTITY \
        else f"isinstance(v{k}, float)"
    if may_be_nan:
        if not clip:
            return []
        return [f"    if {test} and isfinite(v{k}):"] + ["        " + c for c in clip]
    return ([f"    if {test}:",
             f"        if not isfinite(v{k}):",
             "            return None"]
            + ["        " + c for c in clip])


def _lookup_lines(count: int) -> list[str]:
    values = ", ".join(f"v{k}" for k in range(count))
    return ["    cached = caching",
            "    if cached:",
            f"        key = ({values},)",
            "        data = payloads.get(key)",
            "        if data is not None:",
            "            hits += 1",
            "            return data",
            "    else:",
            "        idle_left -= 1",
            "        if idle_left <= 0:",
            "            caching = True"]


def _store_lines() -> list[str]:
    return ["    if cached:",
            f"        if len(payloads) >= {CACHE_SIZE}:",
            "            review()",
            "        payloads[key] = data"]


def _review_lines() -> list[str]:
    """``review()``: a full cache is emptied; lookups stop for a while if under a fifth of them hit."""
    return ["",
            "def review():",
            "    global caching, hits, idle_left",
            "    payloads.clear()",
            f"    if hits * 4 < {CACHE_SIZE}:",
            "        caching = False",
            f"        idle_left = {REPROBE_CALLS}",
            "    hits = 0"]
