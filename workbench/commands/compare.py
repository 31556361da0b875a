"""``workbench compare LOG1.mcap LOG2.mcap …``: existing runs side by side.

Nothing is re-run: the KPIs come from each log's ``kpis`` metadata record (what the run computed
when it finished) and the overlay plot from its ``/pointing`` topic (``error_deg``), so logs from
different versions, scenarios or machines compare as they were recorded.

:func:`main` is the command's body (:func:`command` passes it the parsed options); :func:`load`,
:func:`format_table` and :func:`overlay_plot` serve this command alone. numpy and matplotlib are
imported inside the functions because ``workbench --help`` imports this module to build its parser.
"""

from __future__ import annotations

from pathlib import Path

from workbench.commands._options import options
from workbench.errors import WorkbenchError


def add_parser(subparsers):
    """Register ``compare`` and its options."""
    p = subparsers.add_parser("compare",
                              help="KPI tables of existing logs side by side, error overlay",
                              description="Print the KPI table of existing logs side by side "
                              "and write an overlay plot of their pointing error.")
    p.add_argument("logs", nargs="+", metavar="LOG", help="MCAP logs")
    options(p, plot="overlay plot (default logs/compare-*.png)",
            as_json="print the figures as JSON")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Compare the logs (see :func:`main`)."""
    return main(args.logs, plot=args.plot, as_json=args.json, force=args.force)


LIMITS_DEG = ((0.2, "0.2° (transmit limit)"), (0.5, "0.5° (must mute within 100 ms)"))


def load(path) -> dict:
    """One log's summary and pointing-error trace.

    Returns
    -------
    dict
        ``path``, ``scenario``, ``seed``, ``status``, ``kpis`` (from :func:`workbench.io.log.info`),
        ``t`` [s] and ``error_deg`` from ``/pointing``.

    Raises
    ------
    WorkbenchError
        Missing file, not MCAP, or an MCAP file that is not a workbench run log (one line naming
        the file).
    """
    import numpy as np

    from workbench.io.log import info, read_log

    p = Path(path)
    if not p.is_file():
        raise WorkbenchError(f"{p}: no such log file")
    summary = info(p)  # raises a WorkbenchError naming the file for non-MCAP data
    log = read_log(p, topics=["/pointing"])
    pointing = log.topics.get("/pointing")
    if pointing is None or "error_deg" not in pointing:
        raise WorkbenchError(f"{p}: not a workbench run log (no /pointing error_deg topic)")
    return {"path": str(p), "scenario": summary["scenario"], "seed": summary["seed"],
            "status": summary["status"], "kpis": summary["kpis"],
            "t": pointing["time_ns"] * 1e-9, "error_deg": np.asarray(pointing["error_deg"])}


def labels(paths) -> list[str]:
    """Short, distinct column names: the file stems, with parent folders where stems repeat."""
    paths = [Path(p) for p in paths]
    out = [p.stem for p in paths]
    depth = 1
    while len(set(out)) < len(out) and depth < 8:
        depth += 1
        out = ["/".join(p.with_suffix("").parts[-depth:]) for p in paths]
    if len(set(out)) < len(out):
        out = [f"{i + 1}:{name}" for i, name in enumerate(out)]
    return out


def _cell(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def format_table(runs: list[dict]) -> str:
    """Scenario, seed, status, then every KPI as a row; one column per log ("-": not in that log)."""
    names = labels([r["path"] for r in runs])
    keys = list(dict.fromkeys(k for r in runs for k in r["kpis"]))
    rows = [["log"] + names,
            ["scenario"] + [_cell(r["scenario"]) for r in runs],
            ["seed"] + [_cell(r["seed"]) for r in runs],
            ["status"] + [_cell(r["status"]) for r in runs]]
    rows += [[k] + [_cell(r["kpis"].get(k)) for r in runs] for k in keys]
    from workbench.io.tables import table

    return table(rows, rule_after=4)


def overlay_plot(runs: list[dict], path) -> Path:
    """Overlay of the pointing error of every log: linear (top) and logarithmic (bottom)."""
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (lin, log) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True, constrained_layout=True)
    for name, r in zip(labels([r["path"] for r in runs]), runs, strict=True):
        lin.plot(r["t"], r["error_deg"], lw=0.8, label=name)
        # A perfect sample (0°) has no logarithm; 1 µdeg is far below anything that matters.
        log.semilogy(r["t"], np.maximum(r["error_deg"], 1e-6), lw=0.8, label=name)
    for ax in (lin, log):
        for value, text in LIMITS_DEG:
            ax.axhline(value, color="k", lw=0.7, ls="--" if value < 0.5 else ":", label=text)
        ax.set_ylabel("pointing error [deg]")
        ax.grid(alpha=0.3, which="both")
    # Scale the log axis to the bulk of the data: one perfect sample (0°, e.g. a start on target)
    # would otherwise stretch it down to the floor and flatten everything else.
    positive = np.concatenate([r["error_deg"][r["error_deg"] > 0] for r in runs])
    if positive.size:
        log.set_ylim(bottom=max(1e-6, np.percentile(positive, 1) / 3))
    lin.legend(fontsize=8, loc="upper right")
    log.set_xlabel("time [s]")
    fig.suptitle("true pointing error per log")
    from workbench.io.plots import save_figure

    return save_figure(fig, path)


def main(logs: list[str], plot=None, as_json=False, force=False) -> int:
    """CLI body of ``workbench compare LOG1.mcap LOG2.mcap …``.

    Parameters
    ----------
    logs : list of str
        MCAP logs written by ``workbench run``.
    plot : str or Path, optional
        Overlay PNG (default ``logs/compare-<first log>.png``).
    as_json : bool
        Print one JSON object instead of the table.
    """
    import json

    if isinstance(logs, (str, Path)):
        logs = [logs]
    if not logs:
        raise WorkbenchError("compare: give at least one log file")
    runs = [load(p) for p in logs]
    from workbench.io.outputs import default_output, refuse_overwrite

    path = refuse_overwrite(plot, force) if plot else \
        default_output(f"compare-{Path(logs[0]).stem}", ".png")
    overlay_plot(runs, path)
    if as_json:
        out = [{k: r[k] for k in ("path", "scenario", "seed", "status", "kpis")} for r in runs]
        print(json.dumps({"logs": out, "plot": str(path)}, indent=2, default=str))
    else:
        print(format_table(runs))
        print(f"wrote {path}")
    return 0
