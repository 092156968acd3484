"""Bench variants for HIL scenarios: a bench file with a [faults] table or faster periods, written to a temp dir.

    path = write_variant(BENCHES / "yang-sma.toml", tmp_path / "lossy.toml", faults={"drop_rate": 0.05})
    path = write_variant(src, dst, device_overrides={"status_period_s": 0.002}, only_devices=["motor0"])

The source is parsed with ``tomllib`` and written back with the project's TOML writer
(:func:`host.campaign.tomlwrite.dumps`, the one campaign runs record their inputs with), so comments are not
kept; the original file is never touched.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

from host.campaign.tomlwrite import dumps

__all__ = ["dumps", "write_variant"]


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
