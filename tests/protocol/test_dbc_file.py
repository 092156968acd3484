"""The parsed-DBC store (for a DBC that is not the generated one): the same database as a fresh parse, a changed file
parsed afresh, and off when asked."""
from __future__ import annotations

import os

import cantools

from protocol.dbc_file import dbc_cache_dir, load_dbc
from protocol.spec import DBC_PATH


def test_the_store_gives_the_parsed_database_and_a_changed_file_is_parsed_afresh(tmp_path, monkeypatch):
    monkeypatch.setenv("VSBENCH_CACHE_DIR", str(tmp_path / "store"))
    dbc = tmp_path / "bench.dbc"
    text = DBC_PATH.read_text().replace(" HOST_NMT:", " HOST_NMT_EDITED:", 1)   # not the layout's: parsed
    dbc.write_text(text)
    fresh = cantools.database.load_file(str(dbc))
    first, again = load_dbc(dbc), load_dbc(dbc)
    assert (tmp_path / "store").is_dir() and any((tmp_path / "store").iterdir())
    for db in (first, again):
        assert [(m.frame_id, m.name, m.length, [s.name for s in m.signals]) for m in db.messages] == \
               [(m.frame_id, m.name, m.length, [s.name for s in m.signals]) for m in fresh.messages]
    renamed = fresh.messages[0].name
    dbc.write_text(text.replace(f" {renamed}:", f" {renamed}X:", 1))
    st = dbc.stat()
    os.utime(dbc, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))    # a regenerated file: a new mtime
    assert load_dbc(dbc).messages[0].name == renamed + "X"


def test_off_or_impossible_means_parse_every_time(tmp_path, monkeypatch):
    for value in ("off", "0", ""):
        monkeypatch.setenv("VSBENCH_CACHE_DIR", value)
        assert dbc_cache_dir() is None
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("VSBENCH_CACHE_DIR", str(blocker / "store"))    # cannot be created under a file
    assert dbc_cache_dir() is None
    assert len(load_dbc(DBC_PATH).messages) == len(cantools.database.load_file(str(DBC_PATH)).messages)
    monkeypatch.delenv("VSBENCH_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert dbc_cache_dir() == str(tmp_path / "xdg" / "vsbench" / "dbc")
