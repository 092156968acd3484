"""The operator's load channel: how a host asks a simulator process to hang a weight on the robot's tip.

On a real bench a person hangs the weight (the host's console operator asks and waits for Enter).  When the
bench is ``vsbench sim`` in another process (HIL), the simulator plays that person: the host's operator
sends the tip load over a Unix-domain stream socket (a local file path, never a network address), the
simulator sets it on its plant and acknowledges.  One JSON object per line (UTF-8, ``\\n``-terminated):

    host -> sim   {"op": "load", "id": 3, "force_n": [0.0, 0.0, 9.81]}            N, base frame
    sim -> host   {"op": "ack", "id": 3, "force_n": [0.0, 0.0, 9.81], "t_s": 12.3}  t_s: simulator clock
    sim -> host   {"op": "error", "id": 3, "error": "force_n[2] must be finite"}     nothing applied

Both ends use the codec below, so the format is defined once.  Every malformed line is answered by an
``error`` naming what is wrong; a request is applied only when it is valid in full.
"""
from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path

MAX_LINE_BYTES = 4096
# Assumption: no bench of the project hangs more than 1 kN on a continuum robot's tip (the examples use
# 1-10 N); a larger request is a unit or typing error and is refused rather than applied.
MAX_LOAD_N = 1000.0
# AF_UNIX path limit on Linux: 108 bytes including the terminating NUL.
SOCKET_PATH_MAX_BYTES = 107


class LoadChannelError(ValueError):
    """A load-channel line, socket path or reply that is not what the format above says."""


def check_socket_path(path: str | os.PathLike) -> Path:
    """``path`` as a Path if it can name a Unix socket here; :class:`LoadChannelError` naming why not."""
    p = Path(path)
    if len(os.fsencode(p)) > SOCKET_PATH_MAX_BYTES:
        raise LoadChannelError(f"load socket path {p} is {len(os.fsencode(p))} bytes long; a Unix socket path "
                               f"has at most {SOCKET_PATH_MAX_BYTES} (use a shorter directory)")
    if not p.parent.is_dir():
        raise LoadChannelError(f"load socket path {p}: directory {p.parent} does not exist")
    return p


def is_socket(path: Path) -> bool:
    try:
        return stat.S_ISSOCK(os.stat(path).st_mode)
    except FileNotFoundError:
        return False


def _force(value, where: str) -> list[float]:
    if not isinstance(value, list) or len(value) != 3:
        raise LoadChannelError(f"{where}: force_n must be a list of 3 numbers, got {value!r}")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise LoadChannelError(f"{where}: force_n[{i}] must be a number, got {v!r}")
        if not math.isfinite(v):
            raise LoadChannelError(f"{where}: force_n[{i}] must be finite, got {v!r}")
        out.append(float(v))
    norm = math.sqrt(sum(v * v for v in out))
    if norm > MAX_LOAD_N:
        raise LoadChannelError(f"{where}: |force_n| = {norm:g} N exceeds {MAX_LOAD_N:g} N")
    return out


def _object(line: bytes, where: str) -> dict:
    if len(line) > MAX_LINE_BYTES:
        raise LoadChannelError(f"{where}: line of {len(line)} bytes exceeds {MAX_LINE_BYTES}")
    try:
        obj = json.loads(line.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise LoadChannelError(f"{where}: not a JSON line ({exc})") from None
    if not isinstance(obj, dict):
        raise LoadChannelError(f"{where}: expected a JSON object, got {type(obj).__name__}")
    return obj


def _request_id(obj: dict, where: str) -> int:
    rid = obj.get("id")
    if isinstance(rid, bool) or not isinstance(rid, int) or rid < 0:
        raise LoadChannelError(f"{where}: id must be a non-negative integer, got {rid!r}")
    return rid


def encode_request(request_id: int, force_n) -> bytes:
    force = _force([float(v) for v in force_n], "load request")
    return json.dumps({"op": "load", "id": int(request_id), "force_n": force}).encode() + b"\n"


def decode_request(line: bytes) -> tuple[int, list[float]]:
    """``(id, force_n)`` of a request line; :class:`LoadChannelError` (with the id when it could be read)."""
    obj = _object(line, "load request")
    if obj.get("op") != "load":
        raise LoadChannelError(f"load request: op must be \"load\", got {obj.get('op')!r}")
    rid = _request_id(obj, "load request")
    return rid, _force(obj.get("force_n"), f"load request {rid}")


def request_id_of(line: bytes) -> int | None:
    """The id of a (possibly invalid) request line, if it has a readable one (for the error reply)."""
    try:
        return _request_id(_object(line, ""), "")
    except LoadChannelError:
        return None


def encode_ack(request_id: int, force_n, t_s: float) -> bytes:
    return json.dumps({"op": "ack", "id": int(request_id), "force_n": [float(v) for v in force_n],
                       "t_s": float(t_s)}).encode() + b"\n"


def encode_error(request_id: int | None, text: str) -> bytes:
    return json.dumps({"op": "error", "id": request_id, "error": str(text)}).encode() + b"\n"


def decode_reply(line: bytes) -> dict:
    """An ``ack`` (id, force_n, t_s) or ``error`` (id, error) reply; :class:`LoadChannelError` otherwise."""
    obj = _object(line, "load reply")
    op = obj.get("op")
    if op == "ack":
        rid = _request_id(obj, "load ack")
        t = obj.get("t_s")
        if isinstance(t, bool) or not isinstance(t, (int, float)):
            raise LoadChannelError(f"load ack {rid}: t_s must be a number, got {t!r}")
        return {"op": "ack", "id": rid, "force_n": _force(obj.get("force_n"), f"load ack {rid}"), "t_s": float(t)}
    if op == "error":
        return {"op": "error", "id": obj.get("id"), "error": str(obj.get("error", "?"))}
    raise LoadChannelError(f"load reply: op must be \"ack\" or \"error\", got {op!r}")
