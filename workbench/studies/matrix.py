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

Variants: a third axis
----------------------
``--variant NAME:KEY=VALUE;KEY=VALUE…`` (repeatable) is a named set of scenario overrides, applied
after ``--set`` and before the section swap above; the combinations are variant × estimator ×
controller, variants outermost. An item is ``key.path=value`` exactly as ``--set`` reads it (the
value is TOML: ``[0.0,0.0,1.0]``, ``"step-track"``) or ``-key.path``, which removes that key or
section (TOML has no null: ``tracking.rf`` can be switched off only by removing it). Items are
split at each ``;`` outside a quoted string; a name is letters, digits and ``_ . + -``. ``seed``
is not a variant key: the seeds are the one axis every combination shares. Every variant and
every combination is validated, and built (the wiring checked), before anything runs. A variant
changes no random stream (those come from the seed and the slot name), so variants too see the
same vehicle motion and sensor noise.
"""

from __future__ import annotations

import copy
import re
import sys
import textwrap
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from workbench import AXES
from workbench.errors import UnusedSignalWarning, WorkbenchError
from workbench.io.tables import table

SLOTS = ("estimator", "controller")

PLOT_PANELS = (
    ("pointing error,\ntracking phase [deg]",
     ("pointing_error_rms_deg", "pointing_error_p95_deg"), 0.2),
    ("fraction of time", ("time_within_0_2deg_fraction", "tx_fraction"), None),
    ("estimator angle\nRMSE [deg]", tuple(f"estimator_angle_rmse_{a}_deg" for a in AXES), None),
    ("RF: C/N0 lost to the\npointing error [dB]",
     ("rf_pointing_loss_mean_db", "rf_pointing_loss_p95_db"), None),
    ("RF: time to lock [s]", ("rf_time_to_lock_s",), None),
)
"""The bar chart: (y label, KPIs, limit line) per panel; one bar per KPI in each group. A panel is
drawn when some combination has one of its KPIs (the RF ones: a run with a ``beacon``; the time to
lock: an RF tracking estimator)."""

LIMIT_LABEL = "{:g}° limit (47 CFR 25.222)"

VARIANT_SYNTAX = "NAME:KEY=VALUE[;KEY=VALUE...]"
_NAME = re.compile(r"[^\W][\w.+-]*")


@dataclass(frozen=True)
class Variant:
    """A named set of scenario overrides: ``key.path=value`` (as ``--set``) or ``-key.path``
    (remove the key or section)."""

    name: str
    overrides: tuple[str, ...] = ()

    def as_dict(self) -> dict:
        return {"name": self.name, "overrides": list(self.overrides)}


def split_items(text: str) -> list[str]:
    """``text`` split at each ``;`` outside a TOML string (``"…"`` with ``\\`` escapes, ``'…'``);
    the items stripped, empty ones dropped."""
    items, cur, quote, k = [], [], None, 0
    while k < len(text):
        ch = text[k]
        if quote:
            cur.append(ch)
            if ch == "\\" and quote == '"' and k + 1 < len(text):
                cur.append(text[k + 1])
                k += 1
            elif ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
            cur.append(ch)
        elif ch == ";":
            items.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
        k += 1
    items.append("".join(cur))
    return [i.strip() for i in items if i.strip()]


def parse_variant(text) -> Variant:
    """``NAME:KEY=VALUE;-KEY;…`` → :class:`Variant` (the syntax only; the keys are checked against
    the scenario by :func:`apply_variant` and validation). A mistake is one line naming it."""
    if isinstance(text, Variant):
        return text
    text = str(text)
    name, sep, rest = text.partition(":")
    name = name.strip()
    if not sep or not _NAME.fullmatch(name):
        raise WorkbenchError(f"--variant {text!r}: expected {VARIANT_SYNTAX}, NAME of letters, "
                             "digits and _ . + -")
    items = split_items(rest)
    for item in items:
        key = item[1:] if item.startswith("-") else item.partition("=")[0]
        if not item.startswith("-") and "=" not in item:
            raise WorkbenchError(f"--variant {name!r}: {item!r}: expected key.path=value or "
                                 "-key.path (remove it)")
        parts = [p.strip() for p in key.split(".")]
        if not all(parts):
            raise WorkbenchError(f"--variant {name!r}: {item!r}: empty key name")
        if parts == ["seed"]:
            raise WorkbenchError(f"--variant {name!r}: seed: not a variant key (every combination "
                                 "runs the same seeds; use --set seed=N and --seeds)")
    return Variant(name, tuple(items))


def parse_variants(items) -> list[Variant]:
    """Every ``--variant``, in the order given; a name given twice is an error."""
    out: list[Variant] = []
    for item in items or ():
        v = parse_variant(item)
        if any(o.name == v.name for o in out):
            raise WorkbenchError(f"--variant {v.name!r}: the name is given twice")
        out.append(v)
    return out


def apply_variant(data: dict, variant: Variant) -> dict:
    """Scenario ``data`` with the variant's overrides applied in order (a copy)."""
    from workbench.scenario import apply_overrides

    try:
        return apply_overrides(data, variant.overrides)
    except WorkbenchError as exc:
        raise WorkbenchError(f"--variant {variant.name!r}: "
                             f"{str(exc).removeprefix('--set ')}") from None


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


def scenarios(scenario_path, estimators, controllers, sets=(), variants=()):
    """Validated scenarios of every combination: ``[(variant, estimator, controller, Scenario)]``
    (variant ``None`` without ``variants``), variants outermost.

    Everything is validated before anything runs, so a typo fails in a second, not after an hour
    of runs. ``sets`` (``key.path=value``) apply to the scenario file first; they must be valid
    for it (the base is validated too) and then follow the section-swapping rule above.
    ``variants`` (:data:`VARIANT_SYNTAX` strings or :class:`Variant`) apply after ``sets``; each
    is validated on its own (the message names it and the key), then every combination, and each
    combination is built once (no step run) so that a wiring mistake — ``tracking.rf`` naming a
    removed estimator — also fails before the first run.
    """
    from workbench.scenario import Scenario, apply_overrides, check_files, read_toml, validate
    from workbench.sim.build import build_stages

    path = Path(scenario_path)
    base = apply_overrides(read_toml(path), sets)
    validate(base, str(path))
    named = parse_variants(variants)
    out = []
    for v in named or [None]:
        data = base
        where = ""
        if v is not None:
            data = apply_variant(base, v)
            where = f"--variant {v.name!r} ({path})"
            validate(data, where)
        for e, c, combo in combinations(data, estimators, controllers):
            source = f"{path} [{'variant=' + v.name + ', ' if v else ''}estimator={e}, " \
                     f"controller={c}]"
            scenario = Scenario(validate(combo, source), path, combo)
            try:
                check_files(scenario)  # its message names the file
            except WorkbenchError as exc:
                raise WorkbenchError(f"--variant {v.name!r}: {exc}" if v else str(exc)) from None
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", UnusedSignalWarning)
                    build_stages(scenario)
            except WorkbenchError as exc:
                raise WorkbenchError(f"{where or source}: {exc}") from None
            out.append((v.name if v else None, e, c, scenario))
    return out


def _key(combo):
    """``(variant, estimator, controller)`` of a combination of :func:`scenarios` (4 items) or of
    an ``(estimator, controller, Scenario)`` triple (the variant ``None``)."""
    return tuple(combo[:3]) if len(combo) == 4 else (None, *combo[:2])


def run_matrix(combos, seeds: int = 1, progress=None) -> dict:
    """KPIs of every combination for seeds ``seed, seed + 1, …`` of each scenario.

    ``combos`` as :func:`scenarios` returns them (``(estimator, controller, Scenario)`` triples
    are taken too). Returns ``{(variant, estimator, controller): [kpis of each seed]}``.
    """
    from workbench.sim import simulate

    out = {}
    total = len(combos) * seeds
    for m, combo in enumerate(combos):
        v, e, c = _key(combo)
        scenario = combo[-1]
        runs = []
        for n in range(seeds):
            seed = scenario.config.seed + n
            if progress:
                progress(f"[{m * seeds + n + 1}/{total}] {label_of(v, e, c)}, seed {seed}")
            with warnings.catch_warnings():  # every combination keeps every sensor
                warnings.simplefilter("ignore", UnusedSignalWarning)
                runs.append(dict(simulate(scenario.with_overrides([f"seed={seed}"]), None,
                                          keep=False).kpis))
        out[(v, e, c)] = runs
    return out


def _number(v):
    """A KPI value as a float, or None (no value: e.g. never acquired)."""
    if isinstance(v, (bool, int, float, np.floating, np.integer)) and np.isfinite(float(v)):
        return float(v)
    return None


def closed_loop_keys(combos) -> set:
    """The keys (:func:`run_matrix`) of the combinations that point: those with a tracker and a
    controller — the runs that can acquire (:func:`summarise`)."""
    return {_key(c) for c in combos
            if c[-1].config.tracking is not None and c[-1].config.controller is not None}


def summarise(results: dict, closed_loop=frozenset()) -> list[dict]:
    """Mean and std over seeds of every numeric KPI, per combination.

    Each entry: ``variant`` (``None`` without variants), ``estimator``, ``controller``, ``kpis``
    (``{key: {mean, std, n}}``, ``n`` the seeds that had a value; booleans count as 0/1, so a pass
    flag's mean is the pass rate), ``runs`` (the raw KPIs per seed) and ``never_acquired`` (the
    seeds that never acquired: left out of the tracking-phase KPIs, which for them would cover the
    whole run). ``results`` keyed by
    ``(variant, estimator, controller)`` or ``(estimator, controller)``; ``closed_loop``: the
    keys of the combinations that point (:func:`closed_loop_keys`), whose seeds can fail to
    acquire.
    """
    from workbench.scoring.verdict import TRACKING_KPIS, never_acquired

    out = []
    for key, runs in results.items():
        v, e, c = key if len(key) == 3 else (None, *key)
        keys = list(dict.fromkeys(k for r in runs for k in r))
        full = key if len(key) == 3 else (None, *key)
        lost = [full in closed_loop and never_acquired(r) for r in runs]
        kpis = {}
        for k in keys:
            vals = [x for x, gone in zip((_number(r.get(k)) for r in runs), lost, strict=True)
                    if x is not None and not (gone and k in TRACKING_KPIS)]
            kpis[k] = {"mean": float(np.mean(vals)) if vals else None,
                       "std": float(np.std(vals)) if vals else None, "n": len(vals)}
        out.append({"variant": v, "estimator": e, "controller": c, "kpis": kpis, "runs": runs,
                    "never_acquired": sum(lost)})
    return out


def label_of(variant, estimator, controller) -> str:
    """``[variant: ]estimator / controller``."""
    return (f"{variant}: " if variant is not None else "") + f"{estimator} / {controller}"


def label(entry: dict) -> str:
    """``estimator / controller`` of a summary entry (``variant: …`` before it when it has one)."""
    return label_of(entry.get("variant"), entry["estimator"], entry["controller"])


def group_labels(summary: list[dict]) -> list[str]:
    """The bar chart's group labels: the variant, and the estimator and controller where they
    vary (without variants: both, as before)."""
    if all(s.get("variant") is None for s in summary):
        return [f"{s['estimator']}\n{s['controller']}" for s in summary]
    parts = ["variant"] + [k for k in ("estimator", "controller")
                           if len({s[k] for s in summary}) > 1]
    return ["\n".join(str(s[k]) for k in parts) for s in summary]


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

    head = [[slot] + [str(s[slot]) for s in summary] for slot in ("estimator", "controller")]
    if any(s.get("variant") is not None for s in summary):
        head.insert(0, ["variant"] + [str(s.get("variant")) for s in summary])
    rows = [[k] + [cell(s, k) for s in summary] for k in keys]
    if any(s.get("never_acquired") for s in summary):
        rows.append(["never acquired (seeds, left out of the tracking KPIs)"]
                    + [str(s.get("never_acquired", 0)) for s in summary])
    return table(head + rows, rule_after=len(head)) + (
        f"\n(mean{' ± std' if seeds > 1 else ''} over {seeds} seed{'s' if seeds > 1 else ''};"
        " the same vehicle motion and sensor noise for every combination)")


def figure(summary: list[dict], title: str = ""):
    """The grouped bar chart as a matplotlib figure (see :func:`bar_chart`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(unit, [k for k in keys if any(k in s["kpis"] for s in summary)], limit)
              for unit, keys, limit in PLOT_PANELS]
    panels = [p for p in panels if p[1]]
    width_in = max(6.0, 1.4 * len(summary) + 1.5) + 2.6  # + the legends on the right
    fig, axes = plt.subplots(len(panels) or 1, 1, figsize=(width_in, 2.6 * max(1, len(panels))),
                             constrained_layout=True, squeeze=False)
    x = np.arange(len(summary))
    # a group is ~1.4 in wide: longer labels are wrapped (at spaces and hyphens), not overlapped
    names = [textwrap.fill(n, 15, break_long_words=False) for n in group_labels(summary)]
    for ax, (unit, keys, limit) in zip(axes[:, 0], panels, strict=False):
        bar = 0.8 / len(keys)
        for j, k in enumerate(keys):
            means = [(s["kpis"].get(k) or {}).get("mean") for s in summary]
            stds = [(s["kpis"].get(k) or {}).get("std") for s in summary]
            mean = np.array([np.nan if v is None else v for v in means])
            std = np.array([0.0 if v is None else v for v in stds])
            bars = ax.bar(x + (j - (len(keys) - 1) / 2) * bar, np.nan_to_num(mean), bar,
                          yerr=std, capsize=3, label=k)
            ax.bar_label(bars, labels=["n/a" if v is None else f"{v:.3g}" for v in means],
                         fontsize=7, padding=2)
        if limit is not None:
            ax.axhline(limit, color="k", lw=0.8, ls="--", label=LIMIT_LABEL.format(limit))
        ax.set_ylabel(unit)
        ax.set_xticks(x, names)
        ax.set_xlim(-0.5, len(summary) - 0.5)
        ax.margins(y=0.18)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.suptitle(title or "estimator / controller matrix")
    return fig


def bar_chart(summary: list[dict], path, title: str = "") -> Path:
    """Grouped bar chart: one group per combination, one bar per KPI (its mean over seeds written
    on it, ``n/a`` where no seed had a value), std over seeds as error bars; one panel per
    :data:`PLOT_PANELS` entry that has data."""

    fig = figure(summary, title)
    from workbench.io.plots import save_figure

    return save_figure(fig, path)


def main(scenario_path, estimators, controllers, seeds=1, sets=(), plot=None,
         as_json=False, variants=(), force=False) -> int:
    """CLI body of ``workbench matrix SCENARIO --estimator a,b --controller c,d --variant …``.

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
    variants : list of str
        ``NAME:KEY=VALUE;-KEY;…`` (:data:`VARIANT_SYNTAX`): named override sets, applied after
        ``sets``; the third axis of the matrix (outermost).
    force : bool
        Replace an existing plot (else a one-line error before any run).
    """
    import json

    from workbench.io.outputs import default_output, refuse_overwrite

    if seeds < 1:
        raise WorkbenchError(f"--seeds: must be >= 1, got {seeds}")
    named = parse_variants(variants)
    combos = scenarios(scenario_path, estimators, controllers, sets, named)
    name = combos[0][-1].name
    chart = refuse_overwrite(plot, force) if plot else default_output(f"matrix-{name}", ".png")
    progress = (lambda m: print(m, file=sys.stderr, flush=True)) if sys.stderr.isatty() else None
    summary = summarise(run_matrix(combos, seeds, progress), closed_loop_keys(combos))
    first = combos[0][-1].config.seed
    what = "variant × estimator × controller" if named else "estimator × controller"
    path = bar_chart(summary, chart,
                     f"{name}: {what}, {seeds} seed{'s' if seeds > 1 else ''} "
                     f"({first}{'–' + str(first + seeds - 1) if seeds > 1 else ''}), "
                     "same realisations")
    if as_json:
        print(json.dumps({"scenario": name, "seeds": list(range(first, first + seeds)),
                          "variants": [v.as_dict() for v in named],
                          "combinations": summary, "plot": str(path)}, indent=2))
    else:
        print(format_table(summary, seeds))
        print(f"wrote {path}")
    return 0
