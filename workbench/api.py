"""The Python API, for notebooks and scripts: ``import workbench as wb``.

Everything the command line does, as functions that return data instead of printing::

    import workbench as wb

    sc = wb.load("scenarios/ship_tracking.toml", ["vehicle.roll_amp_deg=10"], duration=20)
    r = wb.simulate(sc)
    r.kpis["pointing_error_p95_deg"]
    df = r.to_frame()          # pandas, time index [s], named columns, units in df.attrs
    r.plot()                   # the usual figures (matplotlib)

    wb.matrix("scenarios/estimator_bench.toml", ["kalman", "complementary"], seeds=3)
    wb.compare_estimators(sc, ["kalman", "complementary"])
    wb.sweep("scenarios/ship_tracking.toml", grid=["controller.design.position_crossover_hz=6,8"])
    loops = wb.design(sc)      # python-control objects: control.bode_plot(loops["azimuth"][0].loop)

A component of your own (a compiled step following :mod:`workbench.components.contract`) is
registered in-process with :func:`register` and used like a built-in one, in runs, matrices and
sweeps on local workers (see ``docs/components.md`` and ``docs/examples/``).
"""

from __future__ import annotations

from pathlib import Path

from workbench.components.registry import REGISTRIES


def load(path, sets=(), *, duration: float | None = None, seed: int | None = None):
    """A scenario file, with ``key.path=value`` overrides (as ``--set``), validated.

    Parameters
    ----------
    path : str or Path
        The scenario TOML file.
    sets : iterable of str
        Overrides, e.g. ``["vehicle.roll_amp_deg=10", "controller.type=pid"]``.
    duration, seed : optional
        ``duration_s`` and ``seed`` overrides (as ``workbench run --duration/--seed``).

    Returns
    -------
    workbench.scenario.Scenario
    """
    from workbench.scenario import load_scenario

    overrides = list(sets)
    if duration is not None:
        overrides.append(f"duration_s={float(duration)!r}")
    if seed is not None:
        overrides.append(f"seed={int(seed)}")
    return load_scenario(path, overrides)


def _scenario(scenario, sets=()):
    if isinstance(scenario, (str, Path)):
        return load(scenario, sets)
    return scenario.with_overrides(sets) if sets else scenario


def simulate(scenario, log=None, *, sets=(), keep: bool = True, overwrite: bool = False):
    """Run a scenario (a :class:`~workbench.scenario.Scenario` or a path) and return its
    :class:`~workbench.sim.Result`: the KPIs and, with ``keep``, every signal. ``log``: an MCAP
    file to write (as ``workbench run --out``)."""
    from workbench.sim import simulate as run

    return run(_scenario(scenario, sets), log, keep=keep, overwrite=overwrite)


def matrix(scenario_path, estimators=(), controllers=(), *, seeds: int = 1, sets=()) -> list:
    """Every estimator × controller combination on the same realisations: the ``combinations``
    of ``workbench matrix --json`` (per combination the KPIs' mean, std and count over seeds)."""
    from workbench.studies import matrix as m

    combos = m.scenarios(scenario_path, estimators, controllers, sets)
    return m.summarise(m.run_matrix(combos, seeds), m.closed_loop_keys(combos))


def compare_estimators(scenario, estimators, *, seeds: int = 1, sets=()) -> dict:
    """Several estimators on the same sensor data: the ``estimators`` of ``workbench
    compare-estimators --json`` (per estimator the figures' mean and std over seeds)."""
    from workbench.studies import compare_estimators as c

    per_seed, _ = c.compare_estimators(_scenario(scenario, sets), list(estimators), seeds)
    return c.summarise(per_seed)


def sweep(scenario_path, *, grid=(), random=(), samples: int | None = None, seeds: int = 1,
          sets=(), workers: int | None = None, scheduler: str | None = None, out=None,
          resume: bool = False, force: bool = False, batch: int | None = None,
          sample_seed: int = 0, progress: bool = False):
    """A sweep as ``workbench sweep`` runs it (the same table in ``out/results.csv``); returns the
    :class:`~workbench.studies.sweep.SweepResult` (``.rows``: the table by (point, seed))."""
    from workbench.studies.sweep import run_sweep

    out = Path(out) if out is not None else Path("logs") / f"sweep-{Path(scenario_path).stem}"
    return run_sweep(scenario_path, grids=list(grid), randoms=list(random), samples=samples,
                     sample_seed=sample_seed, seeds=seeds, sets=list(sets), workers=workers,
                     scheduler=scheduler, out=out, resume=resume, force=force, batch=batch,
                     progress=progress)


def design(scenario, axes=None, *, sets=()) -> dict:
    """The design report of the scenario's controller, per axis name: the gains and the designed
    loops as :class:`~controllers.report.LoopReport` objects, whose ``loop`` (open loop) and
    ``closed`` (closed loop from the reference) are python-control systems, ready for
    ``control.bode_plot``, ``control.margin``, ``control.step_response``."""
    from controllers.report import design_report

    return design_report(_scenario(scenario, sets), axes)


def register(kind: str, name: str, config: type, spec, step, summary: str = "", *,
             replace: bool = False):
    """Decorator registering ``build(cfg, ctx) -> Model`` as the component ``name`` of ``kind``
    (``"sensor"``, ``"estimator"``, ``"tracker"``, ``"controller"``) from Python: the
    in-process route for notebooks (``replace=True`` lets a re-run cell replace its component)."""
    try:
        registry = REGISTRIES[kind]
    except KeyError:
        raise ValueError(f"unknown component kind {kind!r} (one of {', '.join(REGISTRIES)})") \
            from None
    return registry.register(name, config, spec, step, summary, replace=replace)
