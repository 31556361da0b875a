"""``workbench tune``: optimise scenario parameters for one KPI with optuna.

Each trial is a point of ``--param key.path=lo:hi[:log]`` values (``--set``-style overrides)
run for ``--seeds`` seeds; its value is the mean ``--objective`` KPI. Trials are asked in
batches (``study.ask``), evaluated in parallel through the same executor as ``workbench sweep``
(:mod:`workbench.studies.sweep.executor`: local processes or a Dask cluster, whose workers load
the components this process loaded) and told back in trial order, so a study with a fixed
``--seed`` is reproducible whatever order the workers finish in. A trial whose
run raises (e.g. an infeasible design) or whose KPI is missing / not finite is told ``FAIL``.

The study lives in ``--storage`` (default ``sqlite:///<out>/study.db``): running the same command
again continues it with ``--trials`` more. Outputs (in ``--out``): ``best-overrides.toml`` (the
best values as nested TOML), ``best-set.txt`` (the same as a ``--set`` line) and
``history.png`` (optuna's optimisation history with the untuned scenario's value drawn in).
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Literal, cast

from workbench.errors import Terminated, WorkbenchError, check_stop, deferred, interruptible
from workbench.studies.sweep import (
    CONNECT_TIMEOUT_S,
    Run,
    error_text,
    evaluate_task,
    format_value,
    kpi_checker,
    make_tasks,
    open_pool,
    parse_range,
    progress_bar,
    run_tasks,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

DEFAULT_POINT = -1
"""Point id of the untuned scenario, evaluated once per invocation for reference."""


def _validate(scenario_path, sets, ranges):
    """The scenario with ``sets``, and each range's ends, validate; returns (name, base seed)."""
    from workbench.scenario import Scenario, apply_overrides, read_toml, validate

    path = Path(scenario_path)
    base = apply_overrides(read_toml(path), sets)
    config = validate(base, str(path))
    for r in ranges:
        for v in (r.lo, r.hi):
            ov = f"{r.key}={format_value(v)}"
            try:
                validate(apply_overrides(base, [ov]), str(path))
            except WorkbenchError as exc:
                raise WorkbenchError(f"--param {r.key}: {ov} is not valid: {exc}") from None
    return Scenario(config, path, base).name, config.seed


def _sampler(name: str, seed):
    import optuna

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if name == "cmaes":
            return optuna.samplers.CmaEsSampler(seed=seed)
        # constant_liar: trials of one batch are asked before any is told; the liar keeps them
        # apart instead of sampling the same region n times.
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True)


def open_study(storage: str, name: str, maximize: bool, sampler, attrs: dict):
    """Create or load the study; refuse to continue one with another objective or direction."""
    import optuna

    direction: Literal["minimize", "maximize"] = "maximize" if maximize else "minimize"
    try:
        study = optuna.create_study(storage=storage, study_name=name, direction=direction,
                                    sampler=sampler, load_if_exists=True)
    except (ValueError, ImportError) as exc:  # bad URL, unknown dialect
        raise WorkbenchError(f"--storage {storage}: {' '.join(str(exc).split())}") from None
    except Exception as exc:  # sqlalchemy: unwritable / not a database
        if type(exc).__module__.startswith("sqlalchemy"):
            raise WorkbenchError(f"--storage {storage}: {type(exc).__name__}: "
                                 f"{' '.join(str(exc).split())[:200]}") from None
        raise
    if study.direction.name.lower() != direction:
        raise WorkbenchError(f"study {name!r} in {storage} is to {study.direction.name.lower()}; "
                             f"it cannot continue with --{direction[:8]}")
    old = study.user_attrs
    for k, v in attrs.items():
        if k in old and old[k] != v:
            raise WorkbenchError(f"study {name!r} in {storage} was made with {k} {old[k]!r}, "
                                 f"not {v!r}: use another --study or --storage")
        if k not in old:
            study.set_user_attr(k, v)
    # Trials left RUNNING by a killed invocation would stay 'running' forever (one tune per
    # study at a time): close them as failed.
    fail_running(study, "left running by an earlier invocation")
    return study


def fail_running(study, why: str) -> int:
    """Tell every RUNNING trial of ``study`` as FAIL; returns how many (``why``: for the log)."""
    import optuna

    n = 0
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        with contextlib.suppress(Exception):
            study.tell(t.number, state=optuna.trial.TrialState.FAIL)
            n += 1
    if n:
        optuna.logging.get_logger("optuna").info("%d running trial(s) failed: %s", n, why)
    return n


def nested(overrides: dict) -> dict:
    """``{"a.b.c": v}`` → ``{"a": {"b": {"c": v}}}``."""
    out: dict = {}
    for key, v in overrides.items():
        node = out
        *parents, last = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = v
    return out


def _evaluate(pool, scenario_path, sets, points, seeds, base_seed) -> dict[int, list]:
    """Mean objective inputs: ``{point: [(status, error, kpis) per seed]}`` for ``points``
    (``{point id: overrides}``), on ``pool``."""
    runs = [Run(p, base_seed + n, list(sets) + ov + [f"seed={base_seed + n}"])
            for p, ov in points.items() for n in range(seeds)]
    tasks = make_tasks(runs, max(1, math.ceil(len(runs) / pool.workers)))
    args = [(str(Path(scenario_path).resolve()), [(r.point, r.seed, r.overrides) for r in t])
            for t in tasks]
    out: dict = {p: [] for p in points}
    for i, result, error in run_tasks(pool, evaluate_task, args):
        if error is not None:
            for r in tasks[i]:
                out[r.point].append(("failed", error_text(error), {}))
        else:
            for p, _s, status, err, kpis in result["rows"]:
                out[p].append((status, err, kpis))
    return out


def _value(rows, objective):
    """The trial value (mean over seeds) or ``(None, reason)``."""
    vals = []
    for status, err, kpis in rows:
        if status != "ok":
            return None, err
        v = kpis.get(objective)
        if v is None or isinstance(v, bool) or not math.isfinite(float(v)):
            return None, f"{objective} is {v!r}"
        vals.append(float(v))
    return sum(vals) / len(vals), ""


def history_plot(study, path: Path, objective: str, default=None) -> Path:
    """optuna's optimisation history, with the untuned value as a horizontal line."""
    import matplotlib

    matplotlib.use("Agg")
    import optuna

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        ax = optuna.visualization.matplotlib.plot_optimization_history(study,
                                                                       target_name=objective)
    if default is not None:
        ax.axhline(default, color="tab:gray", linestyle="--", label=f"untuned ({default:.4g})")
        ax.legend()
    ax.set_title(f"{study.study_name}: optimisation history")
    fig = cast("Figure", ax.figure)  # the axes optuna drew on a figure of its own
    fig.set_size_inches(8, 4.5)
    fig.tight_layout()
    from workbench.io.plots import save_figure

    return save_figure(fig, path)


def main(scenario, *, params, objective="pointing_error_p95_deg", maximize=False, trials=50,
         sampler="tpe", seed=None, seeds=1, storage=None, study=None, workers=None,
         scheduler=None, out=None, batch=None, sets=(), as_json=False, progress=True,
         connect_timeout=CONNECT_TIMEOUT_S) -> int:
    """``workbench tune``: returns the exit status (130 / 143 when interrupted)."""
    import optuna

    if trials < 1:
        raise WorkbenchError(f"--trials must be >= 1, got {trials}")
    if seeds < 1:
        raise WorkbenchError(f"--seeds must be >= 1, got {seeds}")
    if batch is not None and batch < 1:
        raise WorkbenchError(f"--batch must be >= 1, got {batch}")
    sets = list(sets or ())
    ranges = [parse_range(p, "--param") for p in params]
    if len({r.key for r in ranges}) != len(ranges):
        raise WorkbenchError("a --param key is given twice")
    name, base_seed = _validate(scenario, sets, ranges)
    out = Path(out) if out else Path("logs") / f"tune-{Path(scenario).stem}"
    out.mkdir(parents=True, exist_ok=True)
    storage = storage or f"sqlite:///{(out / 'study.db').resolve()}"
    study_name = study or f"{name}-{objective}"
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    dists = {r.key: optuna.distributions.FloatDistribution(r.lo, r.hi, log=r.log)
             for r in ranges}
    st = open_study(storage, study_name, maximize, _sampler(sampler, seed),
                    {"objective": objective, "scenario": str(Path(scenario).resolve()),
                     "set": sets, "seeds": seeds})
    before = len(st.trials)
    check = kpi_checker(objective, "--objective")
    interrupted, default, told = None, None, 0
    wall0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        pool = stack.enter_context(open_pool(workers, scheduler, connect_timeout))
        per_round = batch or 2 * pool.workers
        bar = stack.enter_context(progress_bar(trials, "tune", progress))
        bar.unit = "trial"
        try:
            with interruptible():
                rows = _evaluate(pool, scenario, sets, {DEFAULT_POINT: []}, seeds, base_seed)
                ok = [k for s, _e, k in rows[DEFAULT_POINT] if s == "ok"]
                if ok:
                    check(ok[0])
                    default, _ = _value(rows[DEFAULT_POINT], objective)
                while told < trials:
                    n = min(per_round, trials - told)
                    with deferred():  # a storage write cut by a signal breaks the session
                        asked = [st.ask(dists) for _ in range(n)]
                    points = {t.number: [f"{k}={format_value(v)}" for k, v in t.params.items()]
                              for t in asked}
                    results = _evaluate(pool, scenario, sets, points, seeds, base_seed)
                    with deferred():
                        for t in asked:  # in trial order: reproducible with a fixed --seed
                            value, why = _value(results[t.number], objective)
                            if value is None:
                                t.set_user_attr("error", why)
                                st.tell(t, state=optuna.trial.TrialState.FAIL)
                            else:
                                st.tell(t, value)
                    told += n
                    bar.update(n)
                    check_stop()
        except KeyboardInterrupt:
            interrupted = "SIGINT"
        except Terminated:
            interrupted = "SIGTERM"
        finally:
            if interrupted:
                # asked, not finished (perhaps interrupted inside ask): closed as failed so the
                # study stays clean
                with deferred(reraise=False):
                    fail_running(st, f"interrupted ({interrupted})")
                    pool.shutdown()
    seconds = time.perf_counter() - wall0
    report = _report(st, out, objective, default, maximize, storage, before, seconds)
    if interrupted:
        print(f"interrupted ({interrupted}): {report['trials']} trial(s) stored in {storage}; "
              "run the same command again to continue", file=sys.stderr)
        return 130 if interrupted == "SIGINT" else 143
    if as_json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"study {study_name!r} ({storage}): {report['new_trials']} new trial(s), "
          f"{report['trials']} in all ({report['complete']} complete, {report['failed']} failed), "
          f"{seconds:.1f} s on {pool.describe}")
    if default is not None:
        print(f"untuned {objective}: {default:.6g}")
    if report["best"] is None:
        print("no complete trial yet")
        return 0
    gain = ""
    if default:
        gain = f" ({100 * (report['best'] - default) / abs(default):+.1f} % vs untuned)"
    print(f"best {objective}: {report['best']:.6g}{gain}, trial {report['best_trial']}")
    for k, v in report["best_params"].items():
        print(f"  {k} = {v:.6g}")
    print(f"--set line: {report['set']}")
    for v in report["files"].values():
        print(f"wrote {v}")
    return 0


def _report(st, out: Path, objective, default, maximize, storage, before, seconds) -> dict:
    import optuna
    import tomli_w

    states = [t.state for t in st.trials]
    done = optuna.trial.TrialState.COMPLETE
    rep = {"study": st.study_name, "storage": storage, "objective": objective,
           "direction": "maximize" if maximize else "minimize", "trials": len(states),
           "new_trials": len(states) - before, "complete": states.count(done),
           "failed": states.count(optuna.trial.TrialState.FAIL), "default": default,
           "best": None, "best_trial": None, "best_params": {}, "set": "", "files": {},
           "seconds": seconds}
    if not rep["complete"]:
        return rep
    best = st.best_trial
    rep.update(best=best.value, best_trial=best.number, best_params=dict(best.params))
    rep["set"] = " ".join(f"--set {k}={format_value(v)}" for k, v in best.params.items())
    toml_path, set_path = out / "best-overrides.toml", out / "best-set.txt"
    head = (f"# workbench tune: best of study {st.study_name!r} (trial {best.number}), "
            f"{objective} = {best.value:.6g}" +
            (f" (untuned {default:.6g})" if default is not None else "") + "\n")
    toml_path.write_text(head + tomli_w.dumps(nested(best.params)))
    set_path.write_text(rep["set"] + "\n")
    rep["files"] = {"overrides": str(toml_path), "set": str(set_path),
                    "plot": str(history_plot(st, out / "history.png", objective, default))}
    return rep
