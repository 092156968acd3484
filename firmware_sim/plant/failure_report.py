"""The model plant's failure report as one line of a simulator process's stderr, and back.

An embedded run reads ``Plant.failure_report()`` in-process; ``vsbench sim`` runs as its own process, so
it prints the same report as one line when it stops::

    vsbench sim: plant model failures {"count": 2, "first": [...], "last_error": "...", "standin_fallbacks": 1}

and whoever ran it (the HIL harness) parses the last such line and marks the host's run with it.
"""
from __future__ import annotations

import json

PREFIX = "vsbench sim: plant model failures "


def report_line(report: dict) -> str:
    """``report`` (``Plant.failure_report()``) as the one stderr line (JSON after ``PREFIX``)."""
    return PREFIX + json.dumps(report, sort_keys=True, default=str)


def parse_report(stderr_text: str) -> dict | None:
    """The report of the last ``PREFIX`` line in ``stderr_text``; None when there is none (a simulator that
    was killed, or one that predates the report).  ValueError names a line that is not a valid report."""
    found = None
    for line in stderr_text.splitlines():
        if line.startswith(PREFIX):
            found = line
    if found is None:
        return None
    try:
        report = json.loads(found[len(PREFIX):])
    except json.JSONDecodeError as exc:
        raise ValueError(f"simulator plant report is not JSON ({exc}): {found[:200]!r}") from None
    if not isinstance(report, dict) or not isinstance(report.get("count"), int) \
            or not isinstance(report.get("first", []), list):
        raise ValueError(f"simulator plant report lacks an integer count or a list of failures: {found[:200]!r}")
    return report
