"""``workbench matrix``: every estimator × controller combination on the same realisations.

Each combination is the scenario with its ``[estimator]`` / ``[controller]`` section swapped, run
once per seed. The runner draws every component's random stream from the seed and the
component's *slot name* (``vehicle``, ``sensors.<name>``, ``estimator``, ``controller``; see
:func:`workbench.sim.build.rng_for`), never from its type, so for one seed every combination sees
the same vehicle motion and the same sensor noise: the table compares the algorithms, not luck.

Swapping a section
------------------
``--estimator complementary`` on a scenario whose ``[estimator]`` is a tuned ``kalman`` cannot
keep the Kalman noise keys (they are unknown to the complementary filter, and strict validation
rejects them). The section becomes ``{type = "complementary"}`` plus the keys that both types
declare — the shared inputs such as ``rate_hz``, ``encoder``, ``gyro``, ``base_gyro`` — so the
new filter reads the same sensors with its own defaults. The scenario's own type keeps its whole
section. ``none`` removes the section.
"""

from __future__ import annotations

import copy
import sys
import warnings
from pathlib import Path

import numpy as np

from workbench import AXES
from workbench.errors import UnusedSignalWarning, WorkbenchError
from workbench.io.tables import table

SLOTS = ("estimator", "controller")

PLOT_PANELS = (
    ("pointing error, tracking phase [deg]", ("pointing_error_rms_deg", "pointing_error_p95_deg"),
     0.2),
    ("fraction of time", ("time_within_0_2deg_fraction", "tx_fraction"), None),
    ("estimator angle RMSE [deg]", tuple(f"estimator_angle_rmse_{a}_deg" for a in AXES), None),
)
"""The bar chart: (y label, KPIs, limit line) per panel; one bar per KPI in each group."""


def split_names(items) -> list[str]:
    """``["a,b", "c"]`` → ``["a", "b", "c"]`` (the CLI takes comma lists), without repeats."""
    if isinstance(items, str):
        items = [items]
    out = []
    for item in items or ():
        for name in str(item).split(","):
            if name.strip() and name.strip() not in out:
                out.append(name.strip())
    return out


def with_component(data: dict, slot: str, name: str) -> dict:
    """Scenario ``data`` with its ``slot`` section set to component ``name`` (a copy).

    Parameters
    ----------
    data : dict
        Raw scenario data (as read from TOML).
    slot : str
        ``"estimator"`` or ``"controller"``.
    name : str
        A registered type, or ``"none"`` to remove the section.
    """
    from workbench.scenario import switch_component

    data = copy.deepcopy(data)
    if name == "none":
        data.pop(slot, None)
        return data
    try:
        data[slot] = switch_component(data.get(slot), [slot], name)
    except WorkbenchError as exc:
        raise WorkbenchError(f"--{slot}: {exc}") from None
    return data


def _current(data: dict, slot: str) -> str:
    section = data.get(slot)
    return str(section.get("type")) if isinstance(section, dict) else "none"


def combinations(data: dict, estimators, controllers) -> list[tuple[str, str, dict]]:
    """``(estimator, controller, data)`` for every combination, estimators outermost.

    An empty list keeps the scenario's own component for that slot.
    """
    estimators = split_names(estimators) or [_current(data, "estimator")]
    controllers = split_names(controllers) or [_current(data, "controller")]
    return [(e, c, with_component(with_component(data, "estimator", e), "controller", c))
            for e in estimators for c in controllers]


def scenarios(scenario_path, estimators, controllers, sets=()):
    """Validated scenarios of every combination: ``[(estimator, controller, Scenario)]``.

    Everything is validated before anything runs, so a typo fails in a second, not after an hour
    of runs. ``sets`` (``key.path=value``) apply to the scenario file first; they must be valid
    for it (the base is validated too) and then follow the section-swapping rule above.
    """
    from workbench.scenario import Scenario, apply_overrides, read_toml, validate

    path = Path(scenario_path)
    base = apply_overrides(read_toml(path), sets)
    validate(base, str(path))
    out = []
    for e, c, data in combinations(base, estimators, controllers):
        config = validate(data, f"{path} [estimator={e}, controller={c}]")
        out.append((e, c, Scenario(config, path, data)))
    return out


def run_matrix(combos, seeds: int = 1, progress=None) -> dict:
    """KPIs of every combination for seeds ``seed, seed + 1, …`` of each scenario.

    Returns ``{(estimator, controller): [kpis of each seed]}``.
    """
    from workbench.sim import simulate

    out = {}
    total = len(combos) * seeds
    for m, (e, c, scenario) in enumerate(combos):
        runs = []
        for n in range(seeds):
            seed = scenario.config.seed + n
            if progress:
                progress(f"[{m * seeds + n + 1}/{total}] {e} / {c}, seed {seed}")
            with warnings.catch_warnings():  # every combination keeps every sensor
                warnings.simplefilter("ignore", UnusedSignalWarning)
                runs.append(dict(simulate(scenario.with_overrides([f"seed={seed}"]), None,
                                          keep=False).kpis))
        out[(e, c)] = runs
    return out


def _number(v):
    """A KPI value as a float, or None (no value: e.g. never acquired)."""
    if isinstance(v, (bool, int, float, np.floating, np.integer)) and np.isfinite(float(v)):
        return float(v)
    return None


def summarise(results: dict) -> list[dict]:
    """Mean and std over seeds of every numeric KPI, per combination.

    Each entry: ``estimator``, ``controller``, ``kpis`` (``{key: {mean, std, n}}``, ``n`` the seeds
    that had a value; booleans count as 0/1, so a pass flag's mean is the pass rate) and ``runs``
    (the raw KPIs per seed).
    """
    out = []
    for (e, c), runs in results.items():
        keys = list(dict.fromkeys(k for r in runs for k in r))
        kpis = {}
        for k in keys:
            vals = [x for x in (_number(r.get(k)) for r in runs) if x is not None]
            kpis[k] = {"mean": float(np.mean(vals)) if vals else None,
                       "std": float(np.std(vals)) if vals else None, "n": len(vals)}
        out.append({"estimator": e, "controller": c, "kpis": kpis, "runs": runs})
    return out


def label(entry: dict) -> str:
    """``estimator / controller`` of a summary entry."""
    return f"{entry['estimator']} / {entry['controller']}"


def format_table(summary: list[dict], seeds: int) -> str:
    """KPIs as rows, combinations as columns; ``mean ± std`` over seeds when there are several."""
    keys = list(dict.fromkeys(k for s in summary for k in s["kpis"]))

    def cell(s, k):
        f = s["kpis"].get(k)
        if f is None or f["mean"] is None:
            return "-"
        text = f"{f['mean']:.4g}"
        if seeds > 1:
            text += f" ± {f['std']:.2g}"
        if f["n"] < seeds:
            text += f" ({f['n']}/{seeds})"  # some seeds had no value
        return text

    head = ["estimator"] + [s["estimator"] for s in summary]
    head2 = ["controller"] + [s["controller"] for s in summary]
    rows = [[k] + [cell(s, k) for s in summary] for k in keys]
    return table([head, head2] + rows, rule_after=2) + (
        f"\n(mean{' ± std' if seeds > 1 else ''} over {seeds} seed{'s' if seeds > 1 else ''};"
        " the same vehicle motion and sensor noise for every combination)")


def bar_chart(summary: list[dict], path, title: str = "") -> Path:
    """Grouped bar chart: one group per combination, one bar per KPI, std over seeds as error bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(unit, [k for k in keys if any(k in s["kpis"] for s in summary)], limit)
              for unit, keys, limit in PLOT_PANELS]
    panels = [p for p in panels if p[1]]
    width_in = max(6.0, 1.5 * len(summary) + 2)
    fig, axes = plt.subplots(len(panels) or 1, 1, figsize=(width_in, 3.2 * max(1, len(panels))),
                             constrained_layout=True, squeeze=False)
    x = np.arange(len(summary))
    for ax, (unit, keys, limit) in zip(axes[:, 0], panels, strict=False):
        bar = 0.8 / len(keys)
        for j, k in enumerate(keys):
            means = [s["kpis"].get(k, {}).get("mean") for s in summary]
            stds = [s["kpis"].get(k, {}).get("std") for s in summary]
            mean = np.array([np.nan if v is None else v for v in means])
            std = np.array([0.0 if v is None else v for v in stds])
            ax.bar(x + (j - (len(keys) - 1) / 2) * bar, mean, bar, yerr=std, capsize=3, label=k)
        if limit is not None:
            ax.axhline(limit, color="k", lw=0.8, ls="--", label=f"{limit:g}° (47 CFR 25.222)")
        ax.set_ylabel(unit)
        ax.set_xticks(x, [f"{s['estimator']}\n{s['controller']}" for s in summary])
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    fig.suptitle(title or "estimator / controller matrix")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(scenario_path, estimators, controllers, seeds=1, sets=(), plot=None,
         as_json=False) -> int:
    """CLI body of ``workbench matrix SCENARIO --estimator a,b --controller c,d``.

    Parameters
    ----------
    scenario_path : str or Path
    estimators, controllers : list of str
        Registered names (comma lists allowed), ``none`` for an empty slot; empty: the scenario's.
    seeds : int
        Seeds ``seed … seed + seeds − 1`` of the scenario, the same for every combination.
    sets : list of str
        ``key.path=value`` overrides of the scenario.
    plot : str or Path, optional
        Bar chart PNG (default ``logs/matrix-<scenario>.png``).
    as_json : bool
        Print one JSON object instead of the table.
    """
    import json

    if seeds < 1:
        raise WorkbenchError(f"--seeds: must be >= 1, got {seeds}")
    combos = scenarios(scenario_path, estimators, controllers, sets)
    name = combos[0][2].name
    progress = (lambda m: print(m, file=sys.stderr, flush=True)) if sys.stderr.isatty() else None
    summary = summarise(run_matrix(combos, seeds, progress))
    first = combos[0][2].config.seed
    path = bar_chart(summary, Path(plot) if plot else Path("logs") / f"matrix-{name}.png",
                   f"{name}: {seeds} seed{'s' if seeds > 1 else ''}, same realisations")
    if as_json:
        print(json.dumps({"scenario": name, "seeds": list(range(first, first + seeds)),
                          "combinations": summary, "plot": str(path)}, indent=2))
    else:
        print(format_table(summary, seeds))
        print(f"wrote {path}")
    return 0

