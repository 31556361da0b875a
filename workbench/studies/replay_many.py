"""``workbench replay FILE… | FOLDER``: attitude estimators benchmarked over many recordings.

Every IMU recording (CSV, plain or gzipped, or a ROS 2 bag; a folder stands for the ``.csv`` and
``.csv.gz`` files in it, sorted by name) goes through every estimator named, ours and the
third-party references (:mod:`estimators.attitude.reference`: VQF, Madgwick — run in their own
packages, outside the compiled loop) alike, on identical samples. Per trial: BROAD's inclination,
heading and total RMSE (:func:`workbench.scoring.orientation.orientation_errors`) and the heading
*drift* (the heading RMSE once one constant offset is removed: without a magnetometer the initial
heading is unknown, so the raw heading figure mostly measures that offset); the winner of each
trial (lowest inclination RMSE); the mean per estimator over the trials. The plot: per-trial bars
of the inclination RMSE, and the inclination error over time on the trial that is worst for the
first estimator named.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from workbench.errors import WorkbenchError

SUFFIXES = (".csv", ".csv.gz")
"""The files a folder contributes."""

REF_MARK = "†"
"""Marks a third-party reference estimator in the tables."""


def recordings(paths) -> list[Path]:
    """The recordings ``paths`` name: files as given, a folder's ``.csv``/``.csv.gz`` sorted;
    a one-line error for a path that does not exist or a folder without recordings."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(f for f in p.iterdir() if f.is_file() and f.name.endswith(SUFFIXES))
            if not found:
                raise WorkbenchError(f"{p}: no IMU recordings in this folder ("
                                     f"{', '.join('*' + s for s in SUFFIXES)})")
            out.extend(found)
        elif p.exists():
            out.append(p)
        else:
            raise WorkbenchError(f"{p}: no such file or folder")
    dupes = {f for f in out if out.count(f) > 1}
    if dupes:
        raise WorkbenchError(f"{sorted(dupes)[0]}: named twice")
    return out


def trial_name(path: Path) -> str:
    """The trial's name: the file name without ``.csv``/``.csv.gz``/``.mcap``."""
    name = path.name
    for s in (".csv.gz", ".csv", ".mcap"):
        if name.endswith(s):
            return name[: -len(s)]
    return name


def score(q, record) -> dict:
    """BROAD's figures of attitudes ``q`` against the record's reference, plus the heading drift
    (``heading_drift_rmse_deg``: the heading RMSE after removing one constant offset)."""
    from workbench.scoring.orientation import orientation_errors

    fig = orientation_errors(q, record.q_ref, record.valid)
    fig["heading_drift_rmse_deg"] = orientation_errors(q, record.q_ref, record.valid,
                                                       align_heading=True)["heading_rmse_deg"]
    return fig


def benchmark(files, names, params=None, fmt=None, keep_errors: bool = False) -> dict:
    """Every estimator on every recording: ``{"trials": {trial: {"file", "samples", "estimators":
    {name: figures}, "winner"}}, "mean": {name: {figure: mean}}, "wins": {name: count}}``;
    with ``keep_errors`` also ``"errors": {trial: (t, {name: inclination error [rad]}, valid)}``
    for the plot."""
    from estimators.attitude.reference import run_named
    from workbench.scoring.orientation import error_angles, error_quaternion
    from workbench.studies.replay import load_imu

    trials: dict = {}
    errors: dict = {}
    seen: dict[str, Path] = {}
    for path in files:
        record = load_imu(path, fmt)
        name = trial_name(path)
        if name in seen:
            raise WorkbenchError(f"{path}: the same trial name as {seen[name]} ({name!r})")
        seen[name] = path
        if record.q_ref is None:
            raise WorkbenchError(f"{path}: no reference orientation (qw, qx, qy, qz) to score "
                                 "against; a benchmark needs one in every recording")
        figs, errs = {}, {}
        for est in names:
            q, seconds = run_named(est, record.t, record.gyro, record.accel,
                                   None if _is_ref(est) else params)
            fig = score(q, record)
            fig["seconds"] = seconds
            figs[est] = fig
            if keep_errors:
                ok = np.all(np.isfinite(record.q_ref), axis=1)
                inc = np.full(len(record), np.nan)
                inc[ok] = error_angles(error_quaternion(q[ok], record.q_ref[ok]))["inclination"]
                errs[est] = inc
        winner = min(names, key=lambda e: _key(figs[e]["inclination_rmse_deg"]))
        trials[name] = {"file": str(path), "samples": int(next(iter(figs.values()))["samples"]),
                        "recorded_samples": int(len(record)), "estimators": figs,
                        "winner": winner}
        if keep_errors:
            valid = np.ones(len(record), bool) if record.valid is None else record.valid
            errors[name] = (record.t - record.t[0], errs, valid)
    keys = ("inclination_rmse_deg", "heading_rmse_deg", "heading_drift_rmse_deg",
            "total_rmse_deg")
    mean = {e: {k: float(np.mean([tr["estimators"][e][k] for tr in trials.values()]))
                for k in keys} for e in names}
    worst = {e: max(trials, key=lambda tr: _key(trials[tr]["estimators"][e]
                                                ["inclination_rmse_deg"])) for e in names}
    out = {"trials": trials, "mean": mean,
           "wins": {e: sum(tr["winner"] == e for tr in trials.values()) for e in names},
           "worst_trial": worst}
    if keep_errors:
        out["errors"] = errors
    return out


def _is_ref(name: str) -> bool:
    from estimators.attitude.reference import is_reference

    return is_reference(name)


def _key(x: float) -> float:
    return float("inf") if not np.isfinite(x) else float(x)


def label(name: str) -> str:
    """The estimator's name, marked when it is a third-party reference."""
    return name + REF_MARK if _is_ref(name) else name


def format_benchmark(report: dict, names) -> str:
    """The per-trial table of inclination RMSE, the winner per trial, the means and the wins."""
    trials = report["trials"]
    w_trial = max([5] + [len(t) for t in trials]) + 2
    w = max([11] + [len(label(e)) + 2 for e in names])
    lines = [f"inclination RMSE [deg] over {len(trials)} recording"
             f"{'s' if len(trials) != 1 else ''} (BROAD's metric, valid samples)",
             f"{'trial':<{w_trial}}" + "".join(f"{label(e):>{w}}" for e in names) + "  winner"]
    for tname, tr in trials.items():
        lines.append(f"{tname:<{w_trial}}" + "".join(
            f"{tr['estimators'][e]['inclination_rmse_deg']:>{w}.3f}" for e in names)
            + f"  {label(tr['winner'])}")
    for key, what in (("inclination_rmse_deg", "mean"), ("heading_drift_rmse_deg",
                                                         "heading drift")):
        lines.append(f"{what:<{w_trial}}" + "".join(f"{report['mean'][e][key]:>{w}.3f}"
                                                    for e in names))
    lines.append(f"{'wins':<{w_trial}}" + "".join(f"{report['wins'][e]:>{w}d}" for e in names))
    refs = [e for e in names if _is_ref(e)]
    lines.append("heading drift: mean heading RMSE [deg] after removing one constant offset "
                 "(gyro + accelerometer: the heading is not observed)")
    if refs:
        from estimators.attitude.reference import REFERENCES

        for e in refs:
            lines.append(f"{label(e)} third-party reference, outside the compiled loop: "
                         f"{REFERENCES[e]}")
    return "\n".join(lines)


def plot_benchmark(report: dict, names, path: Path, title: str) -> Path:
    """Per-trial bars of the inclination RMSE (the means in the legend) over the inclination
    error against time on the first estimator's worst trial (RMS over 1 s, valid samples)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from workbench.studies.compare_estimators import _moving_rms

    trials = report["trials"]
    tnames = list(trials)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(12, 9), constrained_layout=True,
                                   gridspec_kw={"height_ratios": [1.1, 1.0]})
    x = np.arange(len(tnames))
    width = 0.8 / max(1, len(names))
    for j, e in enumerate(names):
        vals = [trials[t]["estimators"][e]["inclination_rmse_deg"] for t in tnames]
        ax1.bar(x - 0.4 + width * (j + 0.5), vals, width,
                label=f"{label(e)}: mean {report['mean'][e]['inclination_rmse_deg']:.3f}°")
    ax1.set_xticks(x)
    ax1.set_xticklabels([t if len(t) <= 36 else t[:35] + "…" for t in tnames], rotation=25,
                        ha="right", fontsize=7)
    ax1.set_yscale("log")  # a poor estimator tens of degrees off must not flatten the rest
    ax1.set_ylabel("inclination RMSE [deg] (log)")
    ax1.grid(alpha=0.3, axis="y", which="both")
    ax1.legend(fontsize=8, loc="upper left")
    ax1.set_title("per recording († third-party reference, run outside the compiled loop)",
                  fontsize=10)
    worst = report["worst_trial"][names[0]]
    t, errs, valid = report["errors"][worst]
    for e in names:
        err = np.where(valid, np.degrees(np.abs(errs[e])), np.nan)
        ax2.plot(t, _moving_rms(t, err), lw=1.0,
                 label=f"{label(e)}: RMSE {trials[worst]['estimators'][e]['inclination_rmse_deg']:.3f}°")
    ax2.set_yscale("log")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("inclination error [deg]\n(RMS over 1 s, valid samples)")
    ax2.grid(alpha=0.3, which="both")
    ax2.legend(fontsize=8, loc="upper right")
    ax2.set_title(f"over time on {worst} (the worst recording for {label(names[0])})",
                  fontsize=10)
    fig.suptitle(title)
    from workbench.io.plots import save_figure

    return save_figure(fig, path)


def main(paths, estimators, fmt=None, as_json=False, sets=(), plot=None, force=False,
         export=None, recover=False) -> int:
    """CLI body of ``workbench replay`` over several recordings or a folder."""
    import json

    from estimators.attitude import PARAMS
    from estimators.attitude.reference import REFERENCES
    from workbench.studies.replay import _parse_sets

    if export:
        raise WorkbenchError("--export: one recording at a time (replay a single file to export "
                             "its estimates)")
    if recover:
        raise WorkbenchError("--recover: one recording at a time (replay the damaged file alone)")
    if fmt is not None and fmt not in ("csv", "ros2"):
        raise WorkbenchError(f"--format: a benchmark reads IMU recordings: csv or ros2, got "
                             f"{fmt!r}")
    known = list(PARAMS) + list(REFERENCES)
    for e in estimators:
        if e not in known:
            raise WorkbenchError(f"--estimator: {e!r} is not an attitude estimator (known: "
                                 f"{', '.join(known)})")
    names = list(dict.fromkeys(estimators))
    params = _parse_sets(sets)
    files = recordings(paths)
    from workbench.io.outputs import default_output, refuse_overwrite

    path = refuse_overwrite(plot, force) if plot else default_output("replay-benchmark", ".png")
    report = benchmark(files, names, params, fmt, keep_errors=True)
    written = plot_benchmark(report, names, path, f"attitude estimators on {len(files)} "
                             "recordings, identical samples for each")
    report.pop("errors")
    report["plot"] = str(written)
    report["references"] = {e: REFERENCES[e] for e in names if e in REFERENCES}
    if as_json:
        print(json.dumps(report, indent=2))
        return 0
    print(format_benchmark(report, names))
    print(f"wrote {written}")
    return 0
