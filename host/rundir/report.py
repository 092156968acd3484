"""One-page text summary of a run directory (``report.md``), from summary.json and events.jsonl."""
from __future__ import annotations

import json
from pathlib import Path


class ReportError(ValueError):
    """A directory that is not a run directory; the text names the missing file."""


def summary_page(run_dir: str | Path) -> str:
    run_dir = Path(run_dir)
    sp = run_dir / "summary.json"
    if not run_dir.is_dir():
        raise ReportError(f"{run_dir}: not a directory")
    if not sp.exists():
        raise ReportError(f"{sp}: missing (not a run directory, or the run was killed before it finished)")
    try:
        s = json.loads(sp.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ReportError(f"{sp}:{exc.lineno}: not valid JSON: {exc.msg}") from None
    faults = []
    ep = run_dir / "events.jsonl"
    if ep.exists():
        for line in ep.read_text(encoding="utf-8").splitlines():
            try:
                e = json.loads(line)
            except json.JSONDecodeError:
                continue
            if e.get("type") in ("emcy", "heartbeat_lost", "reboot", "bus_silence", "safe_stop"):
                faults.append(e)
    lines = [f"# Run {s.get('sequence')} on {s.get('bench')} ({s.get('mode')})", ""]
    status = "completed" if s.get("completed") else f"ABORTED: {s.get('reason')}"
    lines.append(f"- status: {status}")
    if s.get("aborted"):
        a = s.get("aborted_step") or {}
        lines.append(f"- aborted at step {a.get('label')} ({a.get('type')} {a.get('name')!r}) {a.get('where') or ''}")
    lines.append(f"- duration {s.get('duration_s')} s at {s.get('control_rate_hz')} Hz, {s.get('cycles')} cycles "
                 f"({s.get('late_cycles')} late)")
    lines.append(
        f"- frames {s.get('frames')} (sent {s.get('frames_sent')}, received {s.get('frames_received')}, "
        f"malformed {s.get('malformed_frames')}), {s.get('signals_rows')} signal rows, {s.get('events')} events"
    )
    m = s.get("metrics", {})
    tables = {k: v for k, v in m.items() if k.startswith("stiffness_n_per_m_by_") and k != "stiffness_n_per_m_by_step"}
    if tables:
        lines += ["", "## Stiffness (N/m)"]
        for k, tab in tables.items():
            var = k[len("stiffness_n_per_m_by_"):]
            ses = m.get(f"stiffness_se_n_per_m_by_{var}", {})
            ratios = m.get(f"stiffness_ratio_by_{var}", {})
            ratio_ses = m.get(f"stiffness_ratio_se_by_{var}", {})
            ref = m.get(f"stiffness_ratio_reference_by_{var}")
            lines.append(f"| ${var} | stiffness (N/m) | standard error (N/m) | ratio to ${var} = {ref} | ratio s.e. |")
            lines.append("|---|---|---|---|---|")
            lines += [f"| {x} | {y:.4g} | {_num(ses.get(x))} | {_num(ratios.get(x))} | {_num(ratio_ses.get(x))} |"
                      for x, y in tab.items()]
        if m.get("stiffness_se_method"):
            lines.append(f"\nstandard errors: {m['stiffness_se_method']}")
    elif m.get("stiffness"):
        lines += ["", "## Stiffness (N/m)"] + [f"- {r['name']}: {r['stiffness_n_per_m']:.4g} "
                                               f"+- {_num(r.get('stiffness_se_n_per_m'))}" for r in m["stiffness"]]
    lines += ["", "## Steps", "| step | type | name | t start (s) | t end (s) |", "|---|---|---|---|---|"]
    for st in s.get("steps", []):
        b = "".join(f" ${k}={v:g}" for k, v in st.get("bindings", {}).items())
        lines.append(f"| {st['label']}{b} | {st['type']} | {st['name']} | {st['t_start_s']} | {st.get('t_end_s')} |")
    if faults:
        lines += ["", "## Faults and stops"]
        lines += [f"- t={e.get('t')} {e.get('type')} {e.get('device') or ''} "
                  f"{e.get('fault') or e.get('reason') or ''}".rstrip() for e in faults[:30]]
    plots = sorted((run_dir / "plots").glob("*.png")) if (run_dir / "plots").exists() else []
    if plots:
        lines += ["", "## Plots"] + [f"- plots/{p.name}" for p in plots]
    return "\n".join(lines) + "\n"


def _num(v) -> str:
    """A table cell: 4 significant digits, or a dash for a missing or non-finite value."""
    return f"{v:.4g}" if isinstance(v, (int, float)) and v == v and abs(v) != float("inf") else "-"
