"""Traffic logs in standard formats: python-can BLF and ASC, chosen by file suffix.

    with FrameLog("run/frames.blf") as log:   # counts frames; flushes and closes on exit or error
        log.write(msg)
    for msg, frame, error in decode_log("run/frames.blf"):   # frame or ProtocolError per message
        ...
    decode_log(path, canopen=CanopenDecoder(bench))         # CANopen frames named too (protocol.canopen_decode)
"""
from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import can

from protocol.codec import Codec, Frame, get_codec
from protocol.errors import ProtocolError

WRITERS = {".blf": can.BLFWriter, ".asc": can.ASCWriter}


class LogFormatError(ValueError):
    """Unsupported or unreadable log file; the text names the file."""


class FrameLog:
    """Append every frame to a BLF/ASC file; ``count`` is the number written."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        writer = WRITERS.get(self.path.suffix.lower())
        if writer is None:
            raise LogFormatError(f"{self.path}: unsupported log format {self.path.suffix!r} (use .blf or .asc)")
        self._writer = writer(str(self.path))
        self._on_message = self._writer.on_message_received
        self.count = 0
        self.closed = False

    def write(self, msg: can.Message) -> None:
        # python-can's BLF writer turns digits in a channel *name* (e.g. "run-140213") into a 16-bit channel
        # number, which overflows; bench logs carry one bus, so the channel is not recorded.
        channel = msg.channel
        if channel is not None and not isinstance(channel, int):
            msg.channel = None
        self._on_message(msg)
        self.count += 1

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._writer.stop()   # flushes and closes (BLF writes its header with the frame count)

    def __enter__(self) -> FrameLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_log(path: str | Path) -> Iterator[can.Message]:
    p = Path(path)
    if not p.exists():
        raise LogFormatError(f"{p}: file not found")
    if p.suffix.lower() not in WRITERS:
        raise LogFormatError(f"{p}: unsupported log format {p.suffix!r} (use .blf or .asc)")
    try:
        yield from can.LogReader(str(p))
    except Exception as exc:  # python-can raises several types for damaged files
        raise LogFormatError(f"{p}: unreadable log: {exc}") from None


def decode_log(path: str | Path, codec: Codec | None = None, canopen=None) -> Iterator[
        tuple[can.Message, Frame | None, ProtocolError | None]]:
    """Every message with its decoded frame or the error.  ``canopen`` (a ``CanopenDecoder``) names the
    CANopen frames the project's codec does not know (device_class "canopen")."""
    codec = codec or get_codec()
    for msg in read_log(path):
        if msg.is_error_frame:
            yield msg, None, ProtocolError("BAD_FRAME", "error frame", frame_id=msg.arbitration_id)
            continue
        try:
            yield msg, codec.decode(msg), None
        except ProtocolError as exc:
            frame = canopen.decode(msg) if canopen is not None and not codec.knows(msg.arbitration_id) else None
            yield (msg, frame, None) if frame is not None else (msg, None, exc)


def format_frame(frame: Frame, spec=None) -> str:
    """One line: ``MOTOR2_STATUS position=0.0123 m velocity=0 m/s ...`` with enum names where defined."""
    if frame.device_class == "canopen":
        from protocol.canopen_decode import format_canopen

        return format_canopen(frame)
    codec = get_codec()
    msg = codec.db.get_message_by_name(frame.name)
    parts = []
    for name, value in frame.signals.items():
        sig = msg.get_signal_by_name(name)
        if sig.choices and int(value) in sig.choices:
            parts.append(f"{name}={sig.choices[int(value)]}")
        else:
            unit = f" {sig.unit}" if sig.unit and sig.unit != "1" else ""
            parts.append(f"{name}={value:g}{unit}" if isinstance(value, float) else f"{name}={value}{unit}")
    return f"{frame.name} " + " ".join(parts)
