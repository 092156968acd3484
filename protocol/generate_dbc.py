"""Render ``bench.dbc`` from ``dbc_layout`` and ``devices.toml``: ``python -m protocol.generate_dbc``.

The generated file is committed; a test checks it is in sync.  One message per (class, kind, node),
named ``{CLASS}{node}_{KIND}`` (e.g. ``MOTOR3_STATUS``), plus ``HOST_NMT`` and ``HOST_HEARTBEAT``.
"""
from __future__ import annotations

import sys
from pathlib import Path

from protocol import dbc_layout as L
from protocol.dbc_build import CYCLE_TIME_ATTRIBUTE, DBC_VERSION, message_plans, node_names, value_table
from protocol.spec import DBC_PATH, load_spec


def _fmt(x: float) -> str:
    return repr(float(x)) if not float(x).is_integer() else str(int(x))


def _signal_line(s: L.Sig, receivers: str) -> str:
    mux = ""
    if s.mux == "M":
        mux = " M"
    elif s.mux is not None:
        mux = f" m{s.mux}"
    sign = "-" if s.signed else "+"
    return (f' SG_ {s.name}{mux} : {s.start}|{s.length}@1{sign} ({_fmt(s.factor)},0) '
            f'[{_fmt(s.minimum)}|{_fmt(s.maximum)}] "{s.unit}" {receivers}')


def render() -> str:
    spec = load_spec()
    out = [f'VERSION "{DBC_VERSION}"', "", "NS_ :", "\tCM_", "\tBA_DEF_", "\tBA_", "\tVAL_", "\tSIG_VALTYPE_",
           "", "BS_:", "", "BU_: " + " ".join(node_names(spec)), ""]
    comments: list[str] = []
    attrs: list[str] = []
    values: list[str] = []
    floats: list[str] = []
    for plan in message_plans(spec):
        frame_id = plan.frame_id
        out.append(f"BO_ {frame_id} {plan.name}: {plan.dlc} {plan.sender}")
        for s in plan.signals:
            out.append(_signal_line(s, ",".join(plan.receivers)))
            if s.comment:
                comments.append(f'CM_ SG_ {frame_id} {s.name} "{s.comment}";')
            if s.is_float:
                floats.append(f"SIG_VALTYPE_ {frame_id} {s.name} : 1;")
            table = value_table(spec, plan, s)
            if table:
                pairs = " ".join(f'{v} "{k}"' for v, k in sorted(table.items()))
                values.append(f"VAL_ {frame_id} {s.name} {pairs} ;")
        out.append("")
        if plan.period_s:
            attrs.append(f'BA_ "{CYCLE_TIME_ATTRIBUTE}" BO_ {frame_id} {int(round(plan.period_s * 1000))};')
    out.append(f'BA_DEF_ BO_ "{CYCLE_TIME_ATTRIBUTE}" INT 0 65535;')
    out.append(f'BA_DEF_DEF_ "{CYCLE_TIME_ATTRIBUTE}" 0;')
    out += attrs + comments + values + floats
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    target = Path(argv[0]) if argv else DBC_PATH
    target.write_text(render())
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
