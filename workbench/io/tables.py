"""The one text-table layout of the command line: columns as wide as their widest cell, two spaces
apart, the first left-aligned and the rest right-aligned unless told otherwise."""

from __future__ import annotations


def table(rows, *, align: str | None = None, rule_after: int = 0, indent: str = "") -> str:
    """``rows`` (lists of strings) as aligned lines.

    Parameters
    ----------
    align : str, optional
        One of ``<`` / ``>`` per column (default ``<`` then ``>``); a left-aligned last column is
        not padded, so no line ends in spaces.
    rule_after : int
        Put a rule of dashes after this many header rows (0: none).
    indent : str
        Prefix of every line.
    """
    rows = [[str(v) for v in row] for row in rows]
    if not rows:
        return ""
    n = max(len(r) for r in rows)
    align = align or "<" + ">" * (n - 1)
    widths = [max(len(r[i]) for r in rows if i < len(r)) for i in range(n)]

    def line(row):
        cells = [f"{v:{a}{w}}" for v, a, w in zip(row, align, widths, strict=False)]
        if row and align[len(row) - 1] == "<":
            cells[-1] = row[-1]
        return indent + "  ".join(cells)

    lines = [line(r) for r in rows]
    if rule_after:
        lines.insert(rule_after, indent + "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def kpi_text(value) -> str:
    """A KPI value as the tables print it (six significant digits for a float)."""
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def format_kpis(kpis: dict, indent: str = "") -> str:
    """A two-column table of KPIs."""
    return table([(key, kpi_text(value)) for key, value in kpis.items()], align="<<",
                 indent=indent)


def format_verdict(v) -> list[str]:
    """A :class:`~workbench.scoring.verdict.Verdict` as the command line prints it: the
    ``verdict: PASS|FAIL`` line, then one line per finding and the warnings."""
    rows = []
    if not v.closed_loop:
        rows.append(["open loop", "no [tracking]: judged on its requirements only"])
    else:
        rows.append(["acquisition", f"confirmed at t = {v.acquisition_s:g} s"
                     if v.acquired else "never confirmed: the tracking KPIs cover the whole "
                     "run (not meaningful)", "ok" if v.acquired else "FAIL"])
    required = False
    for r in v.requirements:
        if r.key == "cfr25222_pass":  # the 47 CFR 25.222 line below says it
            required = True
            continue
        value = "-" if r.value is None else kpi_text(r.value)
        rows.append([r.key, f"{value} {r.op} {kpi_text(r.limit)}",
                     "ok" if r.passed else "FAIL"])
    if v.cfr25222_pass is not None and (v.closed_loop or required):
        note = (" (required)" if required else "") + (
            "" if v.transmitted else " (it never transmitted)")
        rows.append(["47 CFR 25.222", ("holds" if v.cfr25222_pass else "violated") + note,
                     "ok" if v.cfr25222_pass else "FAIL"])
    out = [f"verdict: {'PASS' if v.passed else 'FAIL'}"]
    if rows:
        out += table(rows, align="<<<", indent="  ").splitlines()
    out += [f"  warning: {w}" for w in v.warnings]
    return out
