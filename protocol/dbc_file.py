"""Loading ``bench.dbc`` with cantools: built from its layout when it is the generated file, else parsed once per
machine rather than once per process.

``bench.dbc`` is rendered from ``protocol/dbc_layout.py`` (``python -m protocol.generate_dbc``).  When a file's text
is exactly that rendering (about 20 ms to check), its database is built from the layout with cantools' constructors
(:mod:`protocol.dbc_build`, about 0.2-0.4 s on the 2-core machine) instead of parsed: the same database, object for
object (``tests/protocol/test_dbc_build.py``), with no cache to fill on first use.  Any other DBC (hand-edited,
stale, another project's) is parsed: about 0.85 s for the 706-message file, so cantools keeps the parsed database in
a diskcache store keyed on the file's path and mtime (so a regenerated DBC is parsed afresh), which loads in about
0.2 s.  The store is ``$VSBENCH_CACHE_DIR``, else ``$XDG_CACHE_HOME/vsbench/dbc``, else ``~/.cache/vsbench/dbc``;
``VSBENCH_CACHE_DIR=off`` parses every time, as does a store that cannot be created.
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


def is_generated_dbc(path: str | Path) -> bool:
    """Whether the file at ``path`` is, byte for byte, what ``generate_dbc`` renders from the layout today."""
    from protocol.generate_dbc import render

    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError):
        return False
    return text == render()


def load_dbc(path: str | Path, *, strict: bool = True):
    """``cantools.database.load_file(path)``: built from the layout for the generated file, else parsed through the
    store when there is one."""
    if is_generated_dbc(path):
        from protocol.dbc_build import build_database

        return build_database(strict=strict)
    import cantools

    return cantools.database.load_file(str(path), strict=strict, cache_dir=dbc_cache_dir())
