"""The summary of a sweep: its points ranked by one KPI, as a table.

Points are ranked by the mean of the sort KPI over their successful seeds (:func:`summarise`);
:func:`format_summary` prints the best of them with their parameters and a few pointing KPIs.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from workbench.scoring.verdict import never_acquired
from workbench.studies.sweep.results import parse_number

if TYPE_CHECKING:  # run imports this module
    from workbench.studies.sweep.run import SweepResult

SUMMARY_KPIS = ("pointing_error_rms_deg", "pointing_error_p95_deg", "pointing_error_max_deg",
                "time_within_0_2deg_fraction", "acquisition_time_s")


def summarise(res: SweepResult, sort: str, maximize: bool = False, top: int = 10) -> list[dict]:
    """Points ranked by the mean of ``sort`` over their successful seeds (best first).

    In a closed-loop sweep a seed that never acquired is left out of the means (its tracking
    KPIs would cover the whole run) and counted in ``never_acquired``; a point none of whose
    seeds acquired is not ranked: it comes after the ranked ones, its ``sort`` ``None``."""
    by_point: dict[int, list[dict]] = {}
    for (p, _), row in res.rows.items():
        by_point.setdefault(p, []).append(row)
    ranked: list[dict[str, Any]] = []
    lost: list[dict[str, Any]] = []
    for p, rows in by_point.items():
        ok = [r for r in rows if r.get("status") == "ok"]
        if res.closed_loop:  # seeds that never acquired: their tracking KPIs mean nothing
            acquired = [r for r in ok if not never_acquired(r)]
            if ok and not acquired:
                lost.append({"point": p, "params": {k: rows[0].get(k) for k in res.params},
                             "seeds": len(ok), "never_acquired": len(ok), sort: None})
                continue
        else:
            acquired = ok
        vals = [v for v in (parse_number(r.get(sort)) for r in acquired) if v is not None]
        if not vals:
            continue
        entry: dict[str, Any] = {"point": p, "params": {k: rows[0].get(k) for k in res.params},
                 "seeds": len(acquired), sort: sum(vals) / len(vals),
                 "never_acquired": len(ok) - len(acquired)}
        ok = acquired
        if len(vals) > 1:
            mean = entry[sort]
            entry[f"{sort}_std"] = math.sqrt(sum((v - mean) ** 2 for v in vals) / len(vals))
        for k in SUMMARY_KPIS:
            if k != sort:
                kv = [v for v in (parse_number(r.get(k)) for r in ok) if v is not None]
                entry[k] = sum(kv) / len(kv) if kv else None
        ranked.append(entry)
    ranked.sort(key=lambda e: e[sort], reverse=maximize)
    lost.sort(key=lambda e: int(e["point"]))  # rows arrive in completion order
    return (ranked + lost)[:top]


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _fmt_param(text: str) -> str:
    """A parameter value as given, a long float (a random draw) shortened for the table."""
    v = parse_number(text)
    return f"{v:.6g}" if v is not None and len(text) > 8 else text


def format_summary(best: list[dict], params, sort: str) -> str:
    """The best points as a table: point, parameters, the sort KPI, a few pointing KPIs."""
    if not best:
        return "(no successful point)"
    kpis = [sort] + [k for k in SUMMARY_KPIS if k != sort and any(e.get(k) is not None
                                                                   for e in best)]
    short = [k.rsplit(".", 1)[-1] for k in params]  # the last key part, when that is unique
    head = ["point", *(short if len(set(short)) == len(short) else params), *kpis]
    rows = []
    for e in best:
        cell = _fmt(e[sort])
        if f"{sort}_std" in e:
            cell += f" ± {e[f'{sort}_std']:.2g}"
        if e.get("never_acquired"):
            n = e["never_acquired"]
            cell = "never acquired" if e[sort] is None else \
                f"{cell} ({n}/{n + e['seeds']} seeds never acquired)"
        rows.append([str(e["point"]), *(_fmt_param(str(e["params"][k])) for k in params), cell,
                     *(_fmt(e.get(k)) for k in kpis[1:])])
    from workbench.io.tables import table

    return table([head] + rows, align=">" * len(head), rule_after=1)
