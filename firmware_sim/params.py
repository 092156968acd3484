"""Validated simulator-only tables (``[devices.model]``, ``[plant]``, ``[faults]``) with file:line errors.

    t = Table(bench.source, ("devices", 3, "model"), entry.model)
    kt = t.number("torque_constant_nm_a", 0.0234, lo=0.0, hi=10.0)
    kind = t.choice("type", "dc", ("dc", "stepper"))
    t.done()        # any key not read is an error ("unknown key ... (known: ...)")

:class:`Table` is the key-by-key reader of :mod:`protocol.toml_table`, the validator every TOML file of the
bench uses; it is named here for the firmware and plant modules that read their tables through it.
"""
from __future__ import annotations

from protocol.toml_table import Table

__all__ = ["Table"]
