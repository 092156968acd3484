"""Bench variants for HIL scenarios: a bench file with a [faults] table or faster periods, written to a temp dir.

    path = write_variant(BENCHES / "yang-sma.toml", tmp_path / "lossy.toml", faults={"drop_rate": 0.05})
    path = write_variant(src, dst, device_overrides={"status_period_s": 0.002}, only_devices=["motor0"])

The source is parsed with ``tomllib`` and written back with a minimal TOML writer (tables, arrays of tables,
inline arrays, strings, numbers, booleans), so comments are not kept; the original file is never touched.
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path


def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_scalar(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_scalar(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else _scalar(k)


def _is_table_array(v) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _write_table(lines: list[str], prefix: str, table: dict) -> None:
    simple = {k: v for k, v in table.items() if not isinstance(v, dict) and not _is_table_array(v)}
    for k, v in simple.items():
        lines.append(f"{_key(k)} = {_scalar(v)}")
    for k, v in table.items():
        name = f"{prefix}.{_key(k)}" if prefix else _key(k)
        if isinstance(v, dict):
            lines.append("")
            lines.append(f"[{name}]")
            _write_table(lines, name, v)
        elif _is_table_array(v):
            for item in v:
                lines.append("")
                lines.append(f"[[{name}]]")
                _write_table(lines, name, item)


def dumps(data: dict) -> str:
    lines: list[str] = []
    _write_table(lines, "", data)
    return "\n".join(lines).lstrip("\n") + "\n"


def write_variant(src: str | Path, dst: str | Path, *, faults: dict | None = None,
                  device_overrides: dict | None = None, only_devices: list[str] | None = None,
                  host: dict | None = None, per_device: dict[str, dict] | None = None) -> Path:
    """Write ``src`` with ``faults`` as its [faults] table (replacing any), ``device_overrides`` applied to
    every kept device (or ``per_device[name]`` to one), ``only_devices`` keeping just those names."""
    data = tomllib.loads(Path(src).read_text())
    if faults is not None:
        data["faults"] = faults
    if host:
        data.setdefault("host", {}).update(host)
    devices = data.get("devices", [])
    if only_devices is not None:
        devices = [d for d in devices if d.get("name") in only_devices]
        missing = set(only_devices) - {d.get("name") for d in devices}
        if missing:
            raise KeyError(f"{src}: no device named {', '.join(sorted(missing))}")
    for d in devices:
        d.update(device_overrides or {})
        d.update((per_device or {}).get(d.get("name"), {}))
        co = d.get("canopen")
        if isinstance(co, dict) and isinstance(co.get("eds"), str):
            # an EDS is named relative to its bench file: the copy elsewhere points at the same file
            co["eds"] = str((Path(src).parent / co["eds"]).resolve())
    data["devices"] = devices
    dst = Path(dst)
    dst.write_text(dumps(data))
    return dst
