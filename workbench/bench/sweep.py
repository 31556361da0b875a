"""Benchmark figures of ``workbench sweep`` and the ``sweep`` entry of ``workbench bench``.

Each function returns a plain dict of figures and is cheap in ``quick`` mode:

- :func:`sweep_throughput` — N closed-loop 20 s ``ship_tracking`` runs, each with different
  ``cascade`` gains, on local worker processes: runs/s and wall seconds (all N are run; nothing
  is extrapolated). Full mode N = 10 000 (the issue's target: ≤ 120 s on 2 cores).
- :func:`dask_scaling` — the same kind of sweep on a ``LocalCluster`` (processes, one thread per
  worker, 127.0.0.1) of 1 and of 2 workers, warmed up first: the points/s ratio.
- :func:`task_overhead` — what a task costs besides its runs, local processes vs Dask: empty
  tasks of 1 point and of :data:`BATCHED` points (the seconds per point are the dispatch cost),
  and very short (10 ms simulated) runs, which add loading and building the scenario.
"""

from __future__ import annotations

import contextlib
import tempfile
import time
from pathlib import Path
from typing import Any

from workbench.bench.harness import Context, Result, entry, with_target
from workbench.scenario import shipped

SHIP = shipped("ship_tracking")
GAINS = ("controller.position_gain_per_s=15:60", "controller.position_integral_per_s2=0:300")
"""The random ``cascade`` gains of the throughput sweeps: explicit outer-loop gains around the
designed ones (46 /s, no integral), so that no point pays for a loop-shaping design."""
FIXED = ("controller.position_gain_per_s=46.04",  # (drawn per point)
         "controller.rate_gain_nms_per_rad=[219.0, 109.5, 60.83]",
         "controller.rate_integral_nm_per_rad=[22100.0, 11053.0, 6142.6]")
"""The designed gains (explicit gains need the whole set); the drawn ones replace theirs."""
BATCHED = 50


def _sweep(pool, n, duration_s=20.0, out=None, batch=None, dry=False, sample_seed=0):
    from workbench.studies.sweep import run_sweep

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run_sweep(SHIP, randoms=GAINS, samples=n, sample_seed=sample_seed,
                        sets=[f"duration_s={duration_s!r}", *FIXED], out=Path(out or tmp) / "sweep",
                        batch=batch, progress=False, dry=dry, pool=pool, force=True)
        wall = time.perf_counter() - t0
    return res, wall


def _warm(pool, runs=None):
    """Every worker has loaded the compiled kernels (a short sweep, enough tasks for all)."""
    _sweep(pool, runs or 2 * pool.workers, duration_s=0.5, batch=1)


def sweep_throughput(quick: bool = False, n: int | None = None, workers: int | None = None,
                     duration_s: float = 20.0) -> dict:
    """``n`` (default 10 000, quick 100) runs of ``duration_s`` on local processes.

    ``seconds`` is the whole wall time as a user sees it (validation, pool start-up included);
    ``runs_per_s`` is ``n / seconds``.
    """
    from workbench.studies.sweep import Pool

    n = n or (100 if quick else 10_000)
    t0 = time.perf_counter()
    pool = Pool.local(workers)
    try:
        res, _ = _sweep(pool, n, duration_s)
    finally:
        pool.close()
    wall = time.perf_counter() - t0
    return {"runs": n, "duration_s": duration_s, "workers": pool.workers, "tasks": res.tasks,
            "failed": res.failed, "seconds": wall, "runs_per_s": n / wall,
            "compute_seconds": res.compute_seconds, "target_seconds": 120.0,
            "met": wall <= 120.0 if n >= 10_000 else None}


@contextlib.contextmanager
def local_cluster(workers: int):
    """A Dask ``LocalCluster`` on 127.0.0.1 (processes, one thread each) and its :class:`Pool`."""
    from distributed import LocalCluster

    from workbench.studies.sweep import Pool

    # No dashboard; the scheduler's HTTP endpoints on a free loopback port (the default would
    # be 8787, perhaps taken).
    with LocalCluster(n_workers=workers, processes=True, threads_per_worker=1, host="127.0.0.1",
                      dashboard_address=None, silence_logs=50,
                      scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as cluster:
        pool = Pool.dask(cluster.scheduler_address)
        try:
            yield pool
        finally:
            pool.close()


def dask_scaling(quick: bool = False, n: int | None = None, duration_s: float = 20.0) -> dict:
    """Runs/s of a sweep on a LocalCluster of 1 and of 2 workers (warmed up), and their ratio
    (the issue's target: ≥ 1.7)."""
    n = n or (40 if quick else 800)
    out: dict[str, Any] = {"runs": n, "duration_s": duration_s}
    for k in (1, 2):
        with local_cluster(k) as pool:
            _warm(pool)
            # about 20 tasks per worker: the last task's tail is a small part of the sweep
            res, _ = _sweep(pool, n, duration_s, batch=max(1, n // (20 * k)))
            out[f"workers_{k}"] = {"seconds": res.seconds, "runs_per_s": n / res.seconds,
                                   "tasks": res.tasks}
    out["ratio"] = out["workers_2"]["runs_per_s"] / out["workers_1"]["runs_per_s"]
    out["target_ratio"] = 1.7
    out["met"] = out["ratio"] >= 1.7
    return out


def _overhead(pool, tasks: int) -> dict:
    # res.seconds: from the first submission to the last row written (validation excluded)
    w1 = _sweep(pool, tasks, batch=1, dry=True)[0].seconds
    wb = _sweep(pool, tasks * BATCHED // 4, batch=BATCHED, dry=True)[0].seconds
    short_n = max(8, tasks // 4)
    ws = _sweep(pool, short_n, duration_s=0.01, batch=1)[0].seconds
    return {"empty_task_ms": 1e3 * w1 / tasks,
            f"empty_point_ms_batch_{BATCHED}": 1e3 * wb / (tasks * BATCHED // 4),
            "short_run_ms_batch_1": 1e3 * ws / short_n}


def task_overhead(quick: bool = False, workers: int = 2) -> dict:
    """Per-point cost of the machinery, local processes vs a Dask LocalCluster (both warm, both
    ``workers`` processes). Wall milliseconds per point, aggregated over the workers."""
    from workbench.studies.sweep import Pool

    tasks = 40 if quick else 400
    out: dict[str, Any] = {"workers": workers, "tasks": tasks}
    pool = Pool.local(workers)
    try:
        _warm(pool)
        out["local"] = _overhead(pool, tasks)
    finally:
        pool.close()
    with local_cluster(workers) as pool:
        _warm(pool)
        out["dask"] = _overhead(pool, tasks)
    out["dask_over_local_empty_task"] = out["dask"]["empty_task_ms"] / out["local"]["empty_task_ms"]
    return out


@entry("sweep", "10 000 closed-loop 20 s runs on local workers; Dask 2 vs 1 workers; task "
       "overhead")
def _bench_sweep(ctx: Context) -> list[Result]:
    """The figures of this module: the whole sweep as a user runs it (pool start-up and
    validation included; quick: 200 runs), a Dask ``LocalCluster`` on 127.0.0.1 of 1 and of 2
    workers (warmed up), and what a task costs besides its runs, local processes vs Dask."""
    thr = sweep_throughput(n=200 if ctx.quick else 10_000)
    dsk = dask_scaling(n=80 if ctx.quick else 800)
    ovh = task_overhead(quick=ctx.quick)
    n = thr["runs"]
    res = [Result(f"sweep_{n}_runs_of_20s_wall", thr["seconds"], "s"),
           Result("sweep_runs_per_s", thr["runs_per_s"], "runs/s"),
           Result("dask_1_worker_runs_per_s", dsk["workers_1"]["runs_per_s"], "runs/s"),
           Result("dask_2_workers_runs_per_s", dsk["workers_2"]["runs_per_s"], "runs/s",
                  "dask_1_worker_runs_per_s", dsk["ratio"]),
           with_target(Result("dask_2_vs_1_worker_speedup", dsk["ratio"], "x",
                              "dask_1_worker_runs_per_s", dsk["ratio"]), ">=", 1.7),
           Result("task_overhead_local_empty_task", ovh["local"]["empty_task_ms"] / 1e3, "s"),
           Result("task_overhead_dask_empty_task", ovh["dask"]["empty_task_ms"] / 1e3, "s",
                  "task_overhead_local_empty_task", ovh["dask_over_local_empty_task"]),
           Result(f"task_overhead_local_per_point_batch_{BATCHED}",
                  ovh["local"][f"empty_point_ms_batch_{BATCHED}"] / 1e3, "s"),
           Result(f"task_overhead_dask_per_point_batch_{BATCHED}",
                  ovh["dask"][f"empty_point_ms_batch_{BATCHED}"] / 1e3, "s")]
    if n >= 10_000:
        with_target(res[0], "<=", 120.0)
    return res


def run_all(quick: bool = False) -> dict:
    """All three groups."""
    return {"sweep_throughput": sweep_throughput(quick), "dask_scaling": dask_scaling(quick),
            "task_overhead": task_overhead(quick)}


if __name__ == "__main__":  # pragma: no cover
    import json
    import sys

    print(json.dumps(run_all(quick="--quick" in sys.argv), indent=2))
