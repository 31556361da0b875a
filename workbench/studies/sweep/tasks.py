"""Runs and tasks: what a worker process is given, and what it does with it.

A *run* is one point with one seed. Runs are grouped into tasks (:func:`make_tasks`): the runs of
one task share a seed, so when they differ only in gains :func:`workbench.sim.simulate_many` can
share the vehicle motion and sensor noise between them. :func:`evaluate_task` runs in a worker
process: it returns one row per run, a run that raises being a ``failed`` row with its error.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from workbench.studies.sweep.points import overrides_of

MAX_BATCH = 100
"""Largest default task (runs): big enough that task overhead is noise, small enough that an
interruption loses little and the progress bar moves."""


@dataclass
class Run:
    """One simulation: point id, seed and the complete override list."""

    point: int
    seed: int
    overrides: list


def make_runs(sets, keys, points, seeds: int, base_seed: int) -> list[Run]:
    """Every point × seed (seeds ``base_seed … base_seed + seeds − 1``)."""
    return [Run(p, base_seed + n, list(sets) + overrides_of(keys, v) + [f"seed={base_seed + n}"])
            for n in range(seeds) for p, v in enumerate(points)]


def make_tasks(runs: list[Run], batch: int) -> list[list[Run]]:
    """Runs grouped per seed, then cut into tasks of at most ``batch`` runs of equal size."""
    by_seed: dict[int, list[Run]] = {}
    for r in runs:
        by_seed.setdefault(r.seed, []).append(r)
    tasks = []
    for group in by_seed.values():
        n = math.ceil(len(group) / batch)
        size = math.ceil(len(group) / n)
        tasks += [group[i:i + size] for i in range(0, len(group), size)]
    return tasks


def default_batch(n_runs: int, workers: int) -> int:
    """Runs per task: about four tasks per worker, at most :data:`MAX_BATCH`."""
    return max(1, min(MAX_BATCH, math.ceil(n_runs / (4 * max(1, workers)))))


def _plain(value):
    """A KPI value as a plain Python scalar (picklable, CSV-able)."""
    import numpy as np

    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value)
    return value


def error_text(exc: BaseException) -> str:
    """One line: the message of the workbench's own errors (a user mistake, ``diverged at …``),
    else ``Type: message``."""
    own = type(exc).__module__ == "workbench.errors" and str(exc)
    text = str(exc) if own else f"{type(exc).__name__}: {exc}"
    return " ".join(text.split())


def _simulate(scenarios) -> list:
    from workbench.sim import simulate_many

    return list(simulate_many(scenarios))


def evaluate_task(scenario_path: str, runs, dry: bool = False) -> dict:
    """Run one task: ``runs`` is ``[(point, seed, overrides)]``.

    Returns ``{"rows": [(point, seed, status, error, kpis)], "seconds": compute time}``. A run
    that raises is a ``failed`` row (the others of the task still run); ``dry`` skips the
    simulation (task-overhead benchmarks).
    """
    t0 = time.perf_counter()
    if dry:
        return {"rows": [(p, s, "ok", "", {}) for p, s, _ in runs],
                "seconds": time.perf_counter() - t0}
    from workbench.scenario import load_scenario

    rows: list[tuple | None] = [None] * len(runs)
    built = []
    base = None
    for j, (p, s, ov) in enumerate(runs):
        try:
            if base is None:  # the file once per task; each run re-validates its overrides
                base = load_scenario(scenario_path)
            built.append((j, base.with_overrides(ov)))
        except Exception as exc:  # noqa: BLE001 - a failed point, recorded with its error
            rows[j] = (p, s, "failed", error_text(exc), {})
    try:
        results = _simulate([sc for _, sc in built]) if built else []
    except Exception:  # noqa: BLE001 - find out which runs fail: one at a time
        results = None
    for n, (j, sc) in enumerate(built):
        p, s, _ = runs[j]
        try:
            kpis = results[n] if results is not None else _simulate([sc])[0]
            if isinstance(kpis, BaseException):  # simulate_many's diverged runs
                raise kpis
            rows[j] = (p, s, "ok", "", {k: _plain(v) for k, v in dict(kpis).items()})
        except Exception as exc:  # noqa: BLE001
            rows[j] = (p, s, "failed", error_text(exc), {})
    return {"rows": rows, "seconds": time.perf_counter() - t0}
