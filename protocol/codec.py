"""Typed encode/decode of every bench message in SI units, on cantools and ``bench.dbc``.

    codec = get_codec()
    msg = codec.encode("motor", "COMMAND", node=2, mode=1, seq=0, position_setpoint=0.012)   # can.Message
    frame = codec.decode(msg)        # Frame(device_class="motor", kind="COMMAND", node=2, signals={...})

Every failure — unknown identifier, extended or remote frame, wrong DLC, missing/unknown signal, a
non-finite or out-of-range value on either side — raises :class:`protocol.errors.ProtocolError` naming the
message and signal.  Enum-valued signals travel as ints (``decode_choices=False``); names are in the spec.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import can

from protocol.dbc_file import load_dbc
from protocol.errors import ProtocolError
from protocol.packing import MessagePacker, packer_for
from protocol.spec import DBC_PATH, DeviceSpec, load_spec


@dataclass(frozen=True)
class Frame:
    """A decoded frame.  ``device_class`` is ``"host"`` for HOST_NMT / HOST_HEARTBEAT."""

    device_class: str
    kind: str
    node: int
    name: str
    signals: dict
    timestamp: float = 0.0


_new_object = object.__new__
_set_attribute = object.__setattr__


def new_frame(device_class: str, kind: str, node: int, name: str, signals: dict, timestamp: float = 0.0) -> Frame:
    """``Frame(device_class, kind, node, name, signals, timestamp)``, the same frozen instance, built without
    the dataclass constructor's one ``object.__setattr__`` call per field (more than half its cost)."""
    frame = _new_object(Frame)
    _set_attribute(frame, "__dict__", {"device_class": device_class, "kind": kind, "node": node, "name": name,
                                       "signals": signals, "timestamp": timestamp})
    return frame


@dataclass(frozen=True)
class _MessageInfo:
    message: object          # cantools Message
    device_class: str
    kind: str
    node: int
    limits: dict             # signal -> (min, max)
    always: frozenset        # signals present regardless of multiplexer
    by_mux: dict             # mux value -> frozenset of signals
    mux_name: str | None
    mux_values: frozenset    # every defined multiplexer value (the mux signal's [min, max])
    checks: tuple            # (signal, lo, hi, may_be_nan) with a rounding tolerance, for decode
    packer: MessagePacker | None = None   # cantools' bit packing without its overhead (None: cantools)


DECODED_CACHE_SIZE = 16384   # payloads whose decoded values are kept (a bench repeats most of them); ~10 MB at most


class Codec:
    def __init__(self, dbc_path: str | Path = DBC_PATH, spec: DeviceSpec | None = None) -> None:
        self.spec = spec or load_spec()
        self.db = load_dbc(dbc_path, strict=True)
        # (identifier, payload) -> (message info, signals) of a payload that passed every check: a held
        # drive's STATUS or a heartbeat repeats the same bytes, which decode to the same values every time
        self._decoded: dict[tuple[int, bytes], tuple[_MessageInfo, dict]] = {}
        self._by_id: dict[int, _MessageInfo] = {}
        self._in_range: dict[int, object] = {}      # frame id -> compiled limit check (_compile_in_range)
        self._by_key: dict[tuple[str, str, int], _MessageInfo] = {}
        host_names = {v: k for k, v in self.spec.host_ids.items()}
        for m in self.db.messages:
            if m.frame_id in host_names:
                cls, kind, node = "host", host_names[m.frame_id], 0
            else:
                func, cid, node = self.spec.split_id(m.frame_id)
                cls = self.spec.class_name(cid)
                kind = next(k for k, f in self.spec.kind_functions.items() if f == func)
            mux_name = next((s.name for s in m.signals if s.is_multiplexer), None)
            by_mux: dict[int, set] = {}
            always = set()
            for s in m.signals:
                if s.multiplexer_ids:
                    for v in s.multiplexer_ids:
                        by_mux.setdefault(v, set()).add(s.name)
                else:
                    always.add(s.name)
            limits = {s.name: (s.minimum, s.maximum) for s in m.signals}
            mux_values = (
                frozenset(range(int(limits[mux_name][0]), int(limits[mux_name][1]) + 1)) if mux_name else frozenset()
            )
            checks = tuple((s.name, s.minimum - 1e-9 * max(1.0, abs(s.minimum)),
                            s.maximum + 1e-9 * max(1.0, abs(s.maximum)), kind == "EMCY" and s.name == "value")
                           for s in m.signals)
            info = _MessageInfo(m, cls, kind, node, limits, frozenset(always),
                                {k: frozenset(v) for k, v in by_mux.items()}, mux_name, mux_values, checks,
                                packer_for(m))
            self._by_id[m.frame_id] = info
            self._by_key[(cls, kind, node)] = info

    # -- lookup ------------------------------------------------------------------------------
    def frame_id(self, device_class: str, kind: str, node: int = 0) -> int:
        return self._info(device_class, kind, node).message.frame_id

    def message_name(self, device_class: str, kind: str, node: int = 0) -> str:
        return self._info(device_class, kind, node).message.name

    def dbc_message(self, device_class: str, kind: str, node: int = 0):
        """The cantools ``Message`` behind a kind, for senders that have already range-checked their values
        (e.g. a simulated sensor clipping to its wire range) and want cantools' encode without the codec's checks."""
        return self._info(device_class, kind, node).message

    def packer(self, device_class: str, kind: str, node: int = 0) -> MessagePacker | None:
        """The :mod:`protocol.packing` packer of a kind (the same bytes as ``dbc_message(...).encode``), or None."""
        return self._info(device_class, kind, node).packer

    def signal_names(self, device_class: str, kind: str, mux: int | None = None) -> list[str]:
        info = self._info(device_class, kind, 0)
        names = set(info.always)
        if mux is not None:
            names |= info.by_mux.get(mux, frozenset())
        return sorted(names)

    def limits(self, device_class: str, kind: str, signal: str) -> tuple[float, float]:
        return self._info(device_class, kind, 0).limits[signal]

    def knows(self, frame_id: int) -> bool:
        return frame_id in self._by_id

    def _info(self, device_class: str, kind: str, node: int) -> _MessageInfo:
        try:
            return self._by_key[(device_class, kind, node)]
        except KeyError:
            raise ProtocolError("UNKNOWN_ID", f"no message {kind} for class {device_class!r} node {node}") from None

    # -- encode ------------------------------------------------------------------------------
    def encode(self, device_class: str, kind: str, node: int = 0, **signals) -> can.Message:
        """Encode SI values into a ``can.Message``; every signal of the message (for its mux value) is required."""
        info = self._info(device_class, kind, node)
        name = info.message.name
        expected = set(info.always)
        if info.mux_name is not None:
            mux = signals.get(info.mux_name)
            if mux not in info.mux_values:
                raise ProtocolError("OUT_OF_RANGE", f"multiplexer value {mux!r} not defined",
                                    message=name, signal=info.mux_name, frame_id=info.message.frame_id)
            expected |= info.by_mux.get(mux, frozenset())
        missing = expected - signals.keys()
        if missing:
            raise ProtocolError("MISSING_SIGNAL", f"missing {', '.join(sorted(missing))}", message=name,
                                signal=sorted(missing)[0], frame_id=info.message.frame_id)
        unknown = signals.keys() - expected
        if unknown:
            raise ProtocolError("UNKNOWN_SIGNAL", f"not in this message: {', '.join(sorted(unknown))}",
                                message=name, signal=sorted(unknown)[0], frame_id=info.message.frame_id)
        for sig, value in signals.items():
            self._check_value(info, sig, value)
        if info.packer is not None and _plain_numbers(signals.values()):
            data = info.packer.encode(signals)     # cantools' bytes; its strict checks are the ones made above
        else:
            data = info.message.encode(signals, scaling=True, strict=True)
        return can.Message(arbitration_id=info.message.frame_id, data=data, is_extended_id=False)

    def _check_value(self, info: _MessageInfo, sig: str, value) -> None:
        name = info.message.name
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ProtocolError("OUT_OF_RANGE", f"value {value!r} is not a number", message=name, signal=sig,
                                frame_id=info.message.frame_id) from None
        lo, hi = info.limits[sig]
        if not math.isfinite(v):
            if info.message.get_signal_by_name(sig).is_float and sig == "value" and info.kind == "EMCY":
                return  # EMCY.value may be NaN: "no value"
            raise ProtocolError("NOT_FINITE", f"value {value!r} is not finite", message=name, signal=sig,
                                frame_id=info.message.frame_id)
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise ProtocolError("OUT_OF_RANGE", f"value {v:g} outside [{lo:g}, {hi:g}]", message=name, signal=sig,
                                frame_id=info.message.frame_id)

    # -- decode ------------------------------------------------------------------------------
    def decode(self, msg: can.Message) -> Frame:
        """Decode a received ``can.Message``; raises :class:`ProtocolError` for anything malformed."""
        data = bytes(msg.data)
        if not (msg.is_extended_id or msg.is_remote_frame) and msg.dlc == len(data):
            hit = self._decoded.get((msg.arbitration_id, data))      # decode_raw's cache, looked up here
            if hit is not None:
                info = hit[0]
                return new_frame(info.device_class, info.kind, info.node, info.message.name, dict(hit[1]),
                             msg.timestamp)
        return self.decode_raw(msg.arbitration_id, data, is_extended=msg.is_extended_id,
                               is_remote=msg.is_remote_frame, timestamp=msg.timestamp, dlc=msg.dlc)

    def decode_raw(self, frame_id: int, data: bytes, *, is_extended: bool = False, is_remote: bool = False,
                   timestamp: float = 0.0, dlc: int | None = None) -> Frame:
        if is_extended:
            raise ProtocolError("UNKNOWN_ID", "extended (29-bit) identifiers are not used on the bench",
                                frame_id=frame_id & 0x1FFFFFFF)
        if type(data) is not bytes:
            data = bytes(data)
        if not is_remote and (dlc is None or dlc == len(data)):
            hit = self._decoded.get((frame_id, data))
            if hit is not None:
                info = hit[0]
                return new_frame(info.device_class, info.kind, info.node, info.message.name, dict(hit[1]), timestamp)
        info = self._by_id.get(frame_id)
        if info is None:
            raise ProtocolError("UNKNOWN_ID", "identifier not in bench.dbc", frame_id=frame_id)
        name = info.message.name
        if is_remote:
            raise ProtocolError("BAD_FRAME", "remote frames are not used on the bench", message=name, frame_id=frame_id)
        if len(data) != info.message.length or (dlc is not None and dlc != info.message.length):
            raise ProtocolError("WRONG_DLC", f"{len(data)} data bytes, expected {info.message.length}",
                                message=name, frame_id=frame_id)
        try:
            if info.packer is not None:
                signals = info.packer.decode(data)
            else:
                signals = info.message.decode(data, decode_choices=False, scaling=True)
        except Exception as exc:  # cantools raises several types for undecodable payloads
            raise ProtocolError("BAD_FRAME", f"undecodable payload {data.hex()}: {exc}", message=name,
                                frame_id=frame_id) from None
        if info.mux_name is not None and signals.get(info.mux_name) not in info.mux_values:
            raise ProtocolError("OUT_OF_RANGE", f"multiplexer value {signals.get(info.mux_name)} not defined",
                                message=name, signal=info.mux_name, frame_id=frame_id)
        in_range = self._in_range.get(frame_id)
        if in_range is None:
            in_range = self._in_range[frame_id] = _compile_in_range(info)
        if not in_range(signals):
            self._refuse_out_of_range(info, signals, frame_id)
        if len(self._decoded) >= DECODED_CACHE_SIZE:
            self._decoded.clear()
        self._decoded[(frame_id, data)] = (info, dict(signals))
        return new_frame(info.device_class, info.kind, info.node, name, signals, timestamp)

    @staticmethod
    def _refuse_out_of_range(info: _MessageInfo, signals: dict, frame_id: int) -> None:
        """Raise for the first signal outside its limits (NaN only where allowed); return if there is none."""
        name = info.message.name
        for sig, lo, hi, may_be_nan in info.checks:
            value = signals.get(sig)
            if value is None:
                continue  # multiplexed signal absent for this mux value
            if not lo <= value <= hi:  # also catches NaN
                if may_be_nan and value != value:
                    continue
                reason = "NOT_FINITE" if not math.isfinite(value) else "OUT_OF_RANGE"
                l0, h0 = info.limits[sig]
                raise ProtocolError(reason, f"received {value:g} outside [{l0:g}, {h0:g}]", message=name,
                                    signal=sig, frame_id=frame_id)


def _defer_to_the_loop(signals: dict) -> bool:
    return False          # a multiplexed message: the signals present vary, Codec._refuse_out_of_range decides


def _compile_in_range(info: _MessageInfo):
    """signals -> True when every signal of a message without multiplexer is within its decode limits
    (``info.checks``; NaN is never within, so it and anything else goes to ``Codec._refuse_out_of_range``)."""
    if info.mux_name is not None or not info.checks:
        return _defer_to_the_loop
    env: dict = {}
    terms = []
    for i, (sig, lo, hi, _nan) in enumerate(info.checks):
        env[f"sig{i}"], env[f"lo{i}"], env[f"hi{i}"] = sig, lo, hi
        terms.append(f"lo{i} <= s[sig{i}] <= hi{i}")
    exec("def in_range(s):\n    return " + " and ".join(terms), env)  # noqa: S102 (names bound above)
    return env["in_range"]


def _plain_numbers(values) -> bool:
    """Every value an int or a float that is finite or NaN: what the codec's own checks leave cantools'
    strict encode nothing to refuse (an infinite EMCY value, a string or a bool goes to cantools)."""
    for v in values:
        t = type(v)
        if t is float:
            if v - v != 0.0 and v == v:       # infinite
                return False
        elif t is not int:
            return False
    return True


@lru_cache(maxsize=2)
def get_codec(dbc_path: str | Path = DBC_PATH) -> Codec:
    """The process-wide codec (its DBC built from the layout, or parsed into a store: :mod:`protocol.dbc_file`)."""
    return Codec(dbc_path)
