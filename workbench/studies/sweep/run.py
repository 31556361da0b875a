"""The sweep itself: validate every point, run the tasks, record the rows (``workbench sweep``).

:func:`run_sweep` is the API behind the command: points (:mod:`.points`) × seeds become tasks
(:mod:`.tasks`) on a :class:`~.executor.Pool`; every finished task's rows are appended to the
results table (:mod:`.results`). A run that raises is a ``failed`` row with its error and the sweep
goes on. Ctrl-C / SIGTERM stop the sweep with what is finished on disk, exit status 130 / 143.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from workbench.errors import Terminated, WorkbenchError, check_stop, interruptible
from workbench.studies.sweep.executor import CONNECT_TIMEOUT_S, open_pool, run_tasks
from workbench.studies.sweep.points import make_points, validate_points
from workbench.studies.sweep.results import ResultsTable, manifest, prepare_out
from workbench.studies.sweep.summary import format_summary, summarise
from workbench.studies.sweep.tasks import (
    default_batch,
    error_text,
    evaluate_task,
    make_runs,
    make_tasks,
)


@dataclass
class SweepResult:
    """What :func:`run_sweep` did."""

    results: Path
    params: list
    rows: dict  # (point, seed) -> row (text values), the whole table
    evaluated: int = 0
    skipped: int = 0
    failed: int = 0
    seconds: float = 0.0
    compute_seconds: float = 0.0
    tasks: int = 0
    workers: int = 0
    executor: str = ""
    interrupted: str | None = None
    new_failures: list = field(default_factory=list)
    closed_loop: bool = False  # a [tracking] scenario: its seeds that never acquired are marked

    @property
    def runs_per_s(self) -> float:
        return self.evaluated / self.seconds if self.seconds > 0 else 0.0


def run_sweep(scenario_path, *, grids=(), randoms=(), samples=None, sample_seed=0, seeds=1,
              sets=(), workers=None, scheduler=None, out="logs/sweep", resume=False,
              force=False, batch=None, connect_timeout=CONNECT_TIMEOUT_S, progress=True,
              check_kpi=None, dry=False, pool=None) -> SweepResult:
    """Validate, run and record a sweep (the API behind ``workbench sweep``).

    ``check_kpi(kpis)`` is called with the first successful run's KPIs (e.g. to reject an
    unknown ``--sort`` key early). ``pool``: an open :class:`Pool` to use (else one is opened
    from ``workers`` / ``scheduler`` and closed). Ctrl-C / SIGTERM end the sweep early with
    ``interrupted`` set to ``"SIGINT"`` / ``"SIGTERM"``; what finished is in the table.
    """
    if seeds < 1:
        raise WorkbenchError(f"--seeds must be >= 1, got {seeds}")
    if batch is not None and batch < 1:
        raise WorkbenchError(f"--batch must be >= 1, got {batch}")
    sets = list(sets or ())
    path = Path(scenario_path).resolve()
    keys, points = make_points(grids, randoms, samples, sample_seed)
    base = validate_points(scenario_path, sets, keys, points)
    base_seed = base.seed
    spec = manifest(scenario_path, sets, grids, randoms, samples, sample_seed, seeds)
    results_path = prepare_out(Path(out), spec, resume, force)
    table = ResultsTable(results_path, keys)
    if resume and results_path.exists():
        table.load()
    runs = make_runs(sets, keys, points, seeds, base_seed)
    todo = [r for r in runs if (r.point, r.seed) not in table.done]
    res = SweepResult(results_path, keys, table.done, skipped=len(runs) - len(todo),
                      closed_loop=base.tracking is not None)
    wall0 = time.perf_counter()
    checked = check_kpi is None
    with contextlib.ExitStack() as stack:
        if pool is None and todo:
            pool = stack.enter_context(open_pool(workers, scheduler, connect_timeout))
        stack.callback(table.close)
        res.workers = pool.workers if pool else 0
        res.executor = pool.describe if pool else ""
        tasks = make_tasks(todo, batch or default_batch(len(todo), res.workers)) if todo else []
        res.tasks = len(tasks)
        bar = stack.enter_context(progress_bar(len(todo), "sweep", progress and bool(todo)))
        args = [(str(path), [(r.point, r.seed, r.overrides) for r in t], dry) for t in tasks]
        try:
            with interruptible():
                def note(message):
                    bar.write(message, file=sys.stderr)

                for i, result, error in run_tasks(pool, evaluate_task, args, notify=note):
                    rows: list[tuple]
                    if error is not None:
                        rows = [(r.point, r.seed, "failed", error_text(error), {})
                                for r in tasks[i]]
                    else:
                        rows = result["rows"]
                        res.compute_seconds += result["seconds"]
                    out_rows = []
                    for p, s, status, err, kpis in rows:
                        row = {"point": p, "seed": s, **dict(zip(keys, points[p], strict=True)), **kpis,
                               "status": status, "error": err}
                        out_rows.append(row)
                        if status != "ok":
                            res.failed += 1
                            res.new_failures.append((p, s, err))
                    table.append(out_rows)
                    res.evaluated += len(rows)
                    bar.update(len(rows))
                    check_stop()
                    if not checked and any(r[2] == "ok" for r in rows):
                        check_kpi(next(r[4] for r in rows if r[2] == "ok"))
                        checked = True
        except KeyboardInterrupt:
            res.interrupted = "SIGINT"
        except Terminated:
            res.interrupted = "SIGTERM"
        finally:
            res.seconds = time.perf_counter() - wall0
            if res.interrupted and pool is not None:
                pool.shutdown()
    return res


def progress_bar(total: int, desc: str, enabled: bool = True):
    """A tqdm bar on stderr (rate and ETA), or a no-op."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="run", file=sys.stderr, disable=not enabled,
                dynamic_ncols=True, mininterval=0.5, smoothing=0.1)


def kpi_checker(key: str, option: str):
    """``check(kpis)``: a :class:`WorkbenchError` if ``key`` is not a KPI (closest ones named)."""
    import difflib

    def check(kpis):
        if key not in kpis:
            near = difflib.get_close_matches(key, list(kpis), n=3)
            hint = f" (did you mean {', '.join(near)}?)" if near else \
                " (see workbench/scoring/kpi.py for the keys)"
            raise WorkbenchError(f"{option} {key!r}: not a KPI of this scenario{hint}")
    return check


def main(scenario, *, grids=(), randoms=(), samples=None, sample_seed=0, seeds=1, sets=(),
         workers=None, scheduler=None, out=None, resume=False, force=False, batch=None,
         sort="pointing_error_p95_deg", maximize=False, top=10, as_json=False, progress=True,
         connect_timeout=CONNECT_TIMEOUT_S) -> int:
    """``workbench sweep``: returns the exit status (130 / 143 when interrupted)."""
    out = Path(out) if out else Path("logs") / f"sweep-{Path(scenario).stem}"
    res = run_sweep(scenario, grids=grids, randoms=randoms, samples=samples,
                    sample_seed=sample_seed, seeds=seeds, sets=sets, workers=workers,
                    scheduler=scheduler, out=out, resume=resume, force=force, batch=batch,
                    connect_timeout=connect_timeout, progress=progress,
                    check_kpi=kpi_checker(sort, "--sort"))
    best = summarise(res, sort, maximize, top)
    if res.interrupted:
        print(f"interrupted ({res.interrupted}): {len(res.rows)} row(s) in {res.results}; "
              "continue with --resume", file=sys.stderr)
        return 130 if res.interrupted == "SIGINT" else 143
    total_failed = sum(1 for r in res.rows.values() if r.get("status") != "ok")
    if as_json:
        print(json.dumps({"results": str(res.results), "rows": len(res.rows),
                          "evaluated": res.evaluated, "skipped": res.skipped,
                          "failed": total_failed, "tasks": res.tasks, "workers": res.workers,
                          "executor": res.executor, "seconds": res.seconds,
                          "runs_per_s": res.runs_per_s, "sort": sort, "best": best}, indent=2))
        return 0
    print(f"{len(res.rows)} row(s) in {res.results}: {res.evaluated} run(s) evaluated"
          + (f", {res.skipped} already there (--resume)" if res.skipped else "")
          + (f", {total_failed} failed (see the status and error columns)" if total_failed
             else ""))
    if res.evaluated:
        print(f"{res.evaluated} runs in {res.seconds:.2f} s on {res.executor} "
              f"({res.tasks} tasks): {res.runs_per_s:.1f} runs/s")
    for p, s, err in res.new_failures[:3]:
        print(f"  failed: point {p} seed {s}: {err}")
    if len(res.new_failures) > 3:
        print(f"  … and {len(res.new_failures) - 3} more")
    print(f"\nbest {len(best)} by {sort} ({'highest' if maximize else 'lowest'} first"
          f"{', mean over seeds' if seeds > 1 else ''}):")
    print(format_summary(best, res.params, sort))
    return 0
