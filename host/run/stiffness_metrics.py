"""The stiffness tables of a run's metrics, each value with its standard error beside it.

From the ``measure_stiffness`` records (each with ``stiffness_n_per_m`` and ``stiffness_se_n_per_m``):

- ``stiffness_n_per_m_by_<var>`` / ``stiffness_se_n_per_m_by_<var>``: the mean stiffness per value of a
  sweep variable and the standard error of that mean (``host.control.uncertainty.mean_se``);
- ``stiffness_n_per_m_by_step`` / ``stiffness_se_n_per_m_by_step``: every measurement by its step tag;
- ``stiffness_ratio_by_<var>`` / ``stiffness_ratio_se_by_<var>``: each value's mean stiffness over that of
  the sweep's first value (e.g. K(2 A) / K(0 A)), with the propagated standard error
  (``ratio_with_se``), and ``stiffness_ratio_reference_by_<var>`` naming that first value.
"""
from __future__ import annotations

from host.control.uncertainty import SE_METHOD_RATIO, SE_METHOD_STIFFNESS, mean_se, ratio_with_se


def stiffness_tables(measurements: list[dict], tag) -> dict:
    """The tables above from ``measurements``; ``tag(rec)`` names a record's step."""
    if not measurements:
        return {}
    m: dict = {"stiffness_se_method": SE_METHOD_STIFFNESS}
    by_var: dict[str, dict[str, list[tuple[float, float]]]] = {}
    for rec in measurements:
        for var, value in rec["bindings"].items():
            by_var.setdefault(var, {}).setdefault(f"{value:g}", []).append(
                (rec["stiffness_n_per_m"], rec["stiffness_se_n_per_m"]))
    for var, table in by_var.items():
        means = {k: sum(k_ for k_, _ in v) / len(v) for k, v in table.items()}
        ses = {k: mean_se([s for _, s in v]) for k, v in table.items()}
        m[f"stiffness_n_per_m_by_{var}"] = means
        m[f"stiffness_se_n_per_m_by_{var}"] = ses
        if len(means) >= 2:
            ref = next(iter(means))
            ratios = {k: ratio_with_se(means[k], ses[k], means[ref], ses[ref]) for k in means}
            ratios[ref] = (1.0, 0.0)          # the reference over itself: exactly 1, whatever its error
            m[f"stiffness_ratio_reference_by_{var}"] = ref
            m[f"stiffness_ratio_by_{var}"] = {k: r for k, (r, _) in ratios.items()}
            m[f"stiffness_ratio_se_by_{var}"] = {k: se for k, (_, se) in ratios.items()}
            m["stiffness_ratio_se_method"] = SE_METHOD_RATIO
    m["stiffness_n_per_m_by_step"] = {tag(r): r["stiffness_n_per_m"] for r in measurements}
    m["stiffness_se_n_per_m_by_step"] = {tag(r): r["stiffness_se_n_per_m"] for r in measurements}
    return m
