"""Loading ``bench.dbc`` with cantools, parsed once per machine rather than once per process.

Parsing the 706-message DBC takes about 0.85 s; every host, simulator, monitor and listener process pays it
at start.  cantools keeps the parsed database in a diskcache store keyed on the file's path and mtime (so a
regenerated DBC is parsed afresh), which loads in about 0.2 s.  The store is ``$VSBENCH_CACHE_DIR``, else
``$XDG_CACHE_HOME/vsbench/dbc``, else ``~/.cache/vsbench/dbc``; ``VSBENCH_CACHE_DIR=off`` parses every time,
as does a store that cannot be created.
"""
from __future__ import annotations

import os
from pathlib import Path


def dbc_cache_dir() -> str | None:
    """The directory of the parsed-DBC store, or None when caching is off or impossible here."""
    configured = os.environ.get("VSBENCH_CACHE_DIR")
    if configured is not None and configured.strip().lower() in ("", "off", "0", "none"):
        return None
    if configured:
        path = Path(configured)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        path = Path(base) / "vsbench" / "dbc"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return str(path) if os.access(path, os.W_OK) else None


def load_dbc(path: str | Path, *, strict: bool = True):
    """``cantools.database.load_file(path)``, through the store when there is one."""
    import cantools

    return cantools.database.load_file(str(path), strict=strict, cache_dir=dbc_cache_dir())
