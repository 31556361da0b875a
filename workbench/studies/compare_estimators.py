"""``workbench compare-estimators``: several estimators on one and the same sensor realisation.

The scenario is simulated once per seed (its sensors, vehicle motion and noise fixed by the
seed); its sensor samples are then replayed through every estimator (:func:`replay_run_log`),
so the estimators see exactly the same data and differ only in what they do with it.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from workbench import AXES
from workbench.errors import WorkbenchError
from workbench.models.angles import wrap_angle


def compare_estimators(scenario, names, seeds=1):
    """Figures per estimator, per seed: ``{name: [figures of seed 0, …]}`` plus the error traces
    of the first seed (for the overlay plot)."""
    from workbench.io.log import read_log
    from workbench.sim import simulate
    from workbench.studies.replay import replay_run_log

    if not scenario.config.sensors:
        raise WorkbenchError(f"{scenario.path or scenario.name}: the scenario has no [sensors.*]"
                             " to feed the estimators")
    per_seed = {name: [] for name in names}
    traces = {}
    with tempfile.TemporaryDirectory(prefix="wb-compare-") as tmp:
        for n in range(seeds):
            seed = scenario.config.seed + n
            log = Path(tmp) / f"seed{seed}.mcap"
            simulate(scenario.with_overrides([f"seed={seed}"]), log, keep=False)
            report = replay_run_log(log, names)
            if n == 0:
                joints = read_log(log, topics=["/joints"]).topics["/joints"]
                t = joints["time_ns"] * 1e-9
                q = np.column_stack([joints[f"q_{a}"] for a in AXES])
                for name in names:
                    err = report[name]["estimates"][:, :3] - q
                    traces[name] = (t, wrap_angle(err))
            for name in names:
                fig = dict(report[name])
                fig.pop("estimates")
                per_seed[name].append(fig)
    return per_seed, traces


def summarise(per_seed: dict) -> dict:
    """Mean (and std over seeds) of every figure."""
    out = {}
    for name, runs in per_seed.items():
        keys = runs[0].keys()
        out[name] = {k: {"mean": float(np.mean([r[k] for r in runs])),
                         "std": float(np.std([r[k] for r in runs]))} for k in keys}
    return out


def format_table(summary: dict, seeds: int) -> str:
    """Angle RMSE / max / bias per axis and the compute cost per sample."""
    head = f"{'estimator':<15}{'axis':<13}{'RMSE [deg]':>20}{'max [deg]':>12}{'bias [deg]':>12}"
    lines = [head]
    for name, fig in summary.items():
        for i, axis in enumerate(AXES):
            rmse = fig[f"angle_rmse_{axis}_deg"]
            pm = f" ± {rmse['std']:.1e}" if seeds > 1 else ""
            lines.append(f"{name if i == 0 else '':<15}{axis:<13}{rmse['mean']:>11.2e}{pm:>9}"
                         f"{fig[f'angle_max_{axis}_deg']['mean']:>12.2e}"
                         f"{fig[f'angle_bias_{axis}_deg']['mean']:>12.2e}")
        cost = fig["seconds"]["mean"] / fig["samples"]["mean"]
        lines.append(f"{'':<15}{'cost':<13}{cost * 1e9:>11.0f} ns per sample "
                     f"({fig['samples']['mean']:.0f} samples)")
    lines.append(f"(over {seeds} seed{'s' if seeds > 1 else ''}; the same sensor realisation for "
                 f"every estimator)")
    return "\n".join(lines)


def plot(traces: dict, path: Path) -> Path:
    """Overlay of each estimator's angle error per axis (first seed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True, constrained_layout=True)
    for name, (t, err) in traces.items():
        for i, ax in enumerate(axes):
            ax.plot(t, np.degrees(err[:, i]), lw=0.8, label=name)
    for i, ax in enumerate(axes):
        ax.set_ylabel(f"{AXES[i]}\nerror [deg]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("estimated − true joint angle, same sensor data for every estimator")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(scenario_path, names, seeds=1, sets=(), plot_path=None, as_json=False) -> int:
    """CLI body of ``workbench compare-estimators``."""
    import json

    from workbench.scenario import load_scenario

    if seeds < 1:
        raise WorkbenchError(f"--seeds: must be >= 1, got {seeds}")
    scenario = load_scenario(scenario_path, sets)
    per_seed, traces = compare_estimators(scenario, names, seeds)
    summary = summarise(per_seed)
    path = Path(plot_path) if plot_path else Path("logs") / f"compare-{scenario.name}.png"
    plot(traces, path)
    if as_json:
        print(json.dumps({"estimators": summary, "seeds": seeds, "plot": str(path)}, indent=2))
    else:
        print(format_table(summary, seeds))
        print(f"wrote {path}")
    return 0
