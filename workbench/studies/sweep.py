"""``workbench sweep``: many variants of a scenario on all local cores or on a Dask cluster.

A *point* is a list of ``--set``-style overrides (``key.path=value``); a *run* is a point with
one seed. Every point is validated before anything runs, so a typo fails in a second. Runs are
grouped into tasks (:func:`make_tasks`): the runs of one task share a seed, so when they differ
only in gains :func:`workbench.sim.simulate_many` can share the vehicle motion and sensor noise
between them. Tasks go through one :class:`concurrent.futures.Executor` (:class:`Pool`): a
``ProcessPoolExecutor`` (forkserver context) locally, ``distributed.Client(...).get_executor()`` with
``--scheduler`` — the same code path for both.

Results are appended to ``DIR/results.csv`` as tasks finish (one flushed write per task): one
row per point × seed with the point id, seed, parameter values, KPIs, ``status`` (``ok`` /
``failed``) and ``error``. ``DIR/sweep.json`` records what the sweep is; ``--resume`` checks it
and skips every (point, seed) already in the table.

Faults: a run that raises is a ``failed`` row with its error and the sweep goes on; a local
worker process that dies (``BrokenProcessPool``) costs a new pool and a retry of the unfinished
tasks (:data:`MAX_ATTEMPTS` per task); a Dask worker that dies is handled by the scheduler,
which reschedules its tasks. Ctrl-C / SIGTERM stop the sweep with what is finished on disk,
exit status 130 / 143.
"""

from __future__ import annotations

import contextlib
import csv
import itertools
import json
import math
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from workbench.errors import Terminated, WorkbenchError, check_stop, interruptible

RESULTS = "results.csv"
MANIFEST = "sweep.json"
MAX_ATTEMPTS = 3
"""Tries of one task whose local worker process died before it gets ``failed`` rows."""
MAX_BATCH = 100
"""Largest default task (runs): big enough that task overhead is noise, small enough that an
interruption loses little and the progress bar moves."""
CONNECT_TIMEOUT_S = 5.0
PRELOAD = ("workbench.studies.sweep", "workbench.sim.run", "workbench.scenario.config", "workbench.scoring.kpi",
           "workbench.trackers.ik", "workbench.models.vehicle", "workbench.scoring.compliance", "workbench.sensors",
           "estimators", "controllers")
"""Modules the local forkserver imports before forking workers (a missing one is skipped)."""
SUMMARY_KPIS = ("pointing_error_rms_deg", "pointing_error_p95_deg", "pointing_error_max_deg",
                "time_within_0_2deg_fraction", "acquisition_time_s")


# --------------------------------------------------------------------------------------------
# Points

def split_values(text: str) -> list[str]:
    """``"1,2,[3,4],'a,b'"`` → ``["1", "2", "[3,4]", "'a,b'"]``: commas outside brackets and
    quotes separate values (each is then read as TOML, like ``--set``)."""
    out, depth, quote, cur = [], 0, None, []
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur).strip())
    return out


def _key_value(text: str, option: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip() or not value.strip():
        raise WorkbenchError(f"{option} {text!r}: expected key.path=value")
    return key.strip(), value.strip()


def parse_grid(text: str) -> tuple[str, list[str]]:
    """``key.path=v1,v2,…`` → (key, [value texts])."""
    key, raw = _key_value(text, "--grid")
    values = split_values(raw)
    if any(not v for v in values):
        raise WorkbenchError(f"--grid {text!r}: empty value in the list")
    if len(set(values)) != len(values):
        raise WorkbenchError(f"--grid {text!r}: a value is repeated")
    return key, values


@dataclass(frozen=True)
class Range:
    """``key.path=lo:hi[:log]``: a continuous parameter (``--random``, ``tune --param``)."""

    key: str
    lo: float
    hi: float
    log: bool = False

    def draw(self, rng) -> float:
        """A uniform (or log-uniform) sample."""
        if self.log:
            return float(math.exp(rng.uniform(math.log(self.lo), math.log(self.hi))))
        return float(rng.uniform(self.lo, self.hi))


def parse_range(text: str, option: str) -> Range:
    """``key.path=lo:hi`` or ``key.path=lo:hi:log`` → :class:`Range` (checked)."""
    key, raw = _key_value(text, option)
    parts = raw.split(":")
    if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2].strip() != "log"):
        raise WorkbenchError(f"{option} {text!r}: expected key.path=lo:hi or key.path=lo:hi:log")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise WorkbenchError(f"{option} {text!r}: lo and hi must be numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise WorkbenchError(f"{option} {text!r}: need finite lo < hi")
    log = len(parts) == 3
    if log and lo <= 0:
        raise WorkbenchError(f"{option} {text!r}: a log range needs lo > 0")
    return Range(key, lo, hi, log)


def format_value(value: float) -> str:
    """A float as TOML text that reads back to the same float."""
    return repr(float(value))


def make_points(grids=(), randoms=(), samples=None, sample_seed: int = 0):
    """The sweep's points: ``(parameter keys, [[value text per key] per point])``.

    The grid is the Cartesian product of the ``--grid`` lists (first option outermost); with
    ``--random`` every grid point is combined with each of the ``samples`` random draws (the same
    draws for every grid point, from ``sample_seed``). Neither: one point, the scenario itself.
    """
    import numpy as np

    grid = [parse_grid(g) for g in grids]
    ranges = [parse_range(r, "--random") for r in randoms]
    keys = [k for k, _ in grid] + [r.key for r in ranges]
    if len(set(keys)) != len(keys):
        raise WorkbenchError("a parameter is given twice in --grid/--random")
    if ranges and not samples:
        raise WorkbenchError("--random needs --samples N")
    if samples and not ranges:
        raise WorkbenchError("--samples needs at least one --random key.path=lo:hi")
    if samples is not None and samples < 1:
        raise WorkbenchError(f"--samples must be >= 1, got {samples}")
    draws = [[]]
    if ranges:
        rng = np.random.default_rng(sample_seed)
        draws = [[format_value(r.draw(rng)) for r in ranges] for _ in range(samples)]
    points = [list(g) + d for g in itertools.product(*(v for _, v in grid)) for d in draws]
    return keys, points


def overrides_of(keys, values) -> list[str]:
    """One point as ``--set`` strings."""
    return [f"{k}={v}" for k, v in zip(keys, values)]


def validate_points(scenario_path, sets, keys, points):
    """Validate the scenario with ``sets`` and every point; returns the base seed.

    Raises a one-line :class:`WorkbenchError` naming the point's overrides and the key at fault.
    """
    from workbench.scenario import apply_overrides, read_toml, validate

    path = Path(scenario_path)
    base = apply_overrides(read_toml(path), sets)
    config = validate(base, str(path))
    for values in points:
        ov = overrides_of(keys, values)
        try:
            validate(apply_overrides(base, ov), str(path))
        except WorkbenchError as exc:
            raise WorkbenchError(f"point {' '.join(ov)}: {exc}") from None
    return config.seed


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


# --------------------------------------------------------------------------------------------
# The task (runs in a worker process)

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


def _error_text(exc: BaseException) -> str:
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

    rows = [None] * len(runs)
    built = []
    base = None
    for j, (p, s, ov) in enumerate(runs):
        try:
            if base is None:  # the file once per task; each run re-validates its overrides
                base = load_scenario(scenario_path)
            built.append((j, base.with_overrides(ov)))
        except Exception as exc:  # noqa: BLE001 - a failed point, recorded with its error
            rows[j] = (p, s, "failed", _error_text(exc), {})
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
            rows[j] = (p, s, "failed", _error_text(exc), {})
    return {"rows": rows, "seconds": time.perf_counter() - t0}


def _worker_init():
    """Local worker processes leave Ctrl-C to the main process (which stops them)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


# --------------------------------------------------------------------------------------------
# The executor: local processes or a Dask cluster, one interface

def check_scheduler_address(address: str) -> str:
    if "://" not in address or not address.split("://", 1)[1]:
        raise WorkbenchError(f"--scheduler {address!r}: expected an address like "
                             "tcp://127.0.0.1:8786")
    return address


class Pool:
    """A :class:`concurrent.futures.Executor` that can be recreated after a worker died.

    ``Pool.local(n)``: a ``ProcessPoolExecutor`` of ``n`` processes (forked from a forkserver);
    ``Pool.dask(address)``: the executor of a ``distributed.Client`` connected to a running
    scheduler (unreachable within ``timeout`` seconds: a :class:`WorkbenchError`).
    """

    def __init__(self, make, workers: int, kind: str, closer=None, describe=""):
        self._make = make
        self.workers = workers
        self.kind = kind
        self._closer = closer
        self.describe = describe
        self.executor = make()

    @classmethod
    def local(cls, workers: int | None = None) -> Pool:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        n = workers or os.cpu_count() or 1
        if n < 1:
            raise WorkbenchError(f"--workers must be >= 1, got {n}")
        # forkserver: one clean server process imports the simulation (and loads its compiled
        # kernels) once; every worker, and every replacement after a worker died, is forked
        # from it in milliseconds. spawn where there is no forkserver.
        if "forkserver" in multiprocessing.get_all_start_methods():
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload(list(PRELOAD))
        else:  # pragma: no cover - not on Linux / macOS
            ctx = multiprocessing.get_context("spawn")
        return cls(lambda: ProcessPoolExecutor(max_workers=n, mp_context=ctx,
                                               initializer=_worker_init),
                   n, "local", describe=f"{n} local worker process{'es' if n > 1 else ''}")

    @classmethod
    def dask(cls, address: str, timeout: float = CONNECT_TIMEOUT_S) -> Pool:
        import logging

        check_scheduler_address(address)
        from distributed import Client

        quiet = [logging.getLogger(n) for n in ("distributed", "tornado", "asyncio")]
        levels = [q.level for q in quiet]
        for q in quiet:
            q.setLevel(logging.CRITICAL)
        try:
            client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            reason = " ".join(str(exc).split()) or type(exc).__name__
            if len(reason) > 160:
                reason = reason[:157] + "..."
            raise WorkbenchError(f"--scheduler {address}: cannot reach the Dask scheduler within "
                                 f"{timeout:g} s ({reason})") from None
        finally:
            for q, lv in zip(quiet, levels):
                q.setLevel(lv)
        n = max(1, sum(client.nthreads().values()))
        return cls(lambda: client.get_executor(pure=False), n, "dask",
                   closer=client.close, describe=f"Dask scheduler {address} ({n} worker threads)")

    def restart(self):
        """A new local pool after a worker process died."""
        self.shutdown()
        self.executor = self._make()

    def shutdown(self):
        """Stop now: cancel queued tasks, end local worker processes."""
        ex = self.executor
        if self.kind == "local":
            procs = list((getattr(ex, "_processes", None) or {}).values())
            ex.shutdown(wait=False, cancel_futures=True)
            for p in procs:  # running tasks are not waited for (Ctrl-C must be prompt)
                with contextlib.suppress(Exception):
                    p.terminate()
            for p in procs:
                with contextlib.suppress(Exception):
                    p.join(5)
        else:
            with contextlib.suppress(Exception):
                ex.shutdown(wait=False)

    def close(self):
        self.shutdown()
        if self._closer is not None:
            with contextlib.suppress(Exception):
                self._closer()


@contextlib.contextmanager
def open_pool(workers=None, scheduler=None, timeout: float = CONNECT_TIMEOUT_S):
    """The sweep's :class:`Pool` (closed, its workers stopped, on the way out)."""
    if workers is not None and scheduler is not None:
        raise WorkbenchError("give either --workers or --scheduler, not both")
    if workers is not None and workers < 1:
        raise WorkbenchError(f"--workers must be >= 1, got {workers}")
    pool = Pool.dask(scheduler, timeout) if scheduler else Pool.local(workers)
    try:
        yield pool
    finally:
        pool.close()


def run_tasks(pool: Pool, fn, task_args, notify=None):
    """Run ``fn(*args)`` for every ``args`` in ``task_args`` on ``pool``; yields
    ``(index, result, error)`` as tasks finish (``error`` an exception or ``None``).

    A local worker process that dies breaks the whole ``ProcessPoolExecutor``: the pool is
    recreated and every unfinished task resubmitted; a task caught in :data:`MAX_ATTEMPTS`
    breaks is given up (``error`` set). With Dask the scheduler reschedules by itself (its own
    ``KilledWorker`` after repeated deaths arrives here as ``error``).
    """
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    pending = dict(enumerate(task_args))
    attempts = dict.fromkeys(pending, 0)
    while pending:
        futures = {pool.executor.submit(fn, *args): i for i, args in pending.items()}
        broken = False
        try:
            for fut in as_completed(futures):
                i = futures[fut]
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    broken = True
                    continue
                except Exception as exc:  # noqa: BLE001 - infrastructure error of one task
                    del pending[i]
                    yield i, None, exc
                    continue
                del pending[i]
                yield i, result, None
        finally:
            if not broken:
                for fut in futures:
                    fut.cancel()
        if broken:
            for i in list(pending):
                attempts[i] += 1
                if attempts[i] >= MAX_ATTEMPTS:
                    del pending[i]
                    yield i, None, RuntimeError(f"worker process died {MAX_ATTEMPTS} times "
                                                "running this task")
            if notify:
                notify(f"a worker process died; restarting the pool and retrying "
                       f"{len(pending)} unfinished task(s)")
            pool.restart()


def progress_bar(total: int, desc: str, enabled: bool = True):
    """A tqdm bar on stderr (rate and ETA), or a no-op."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="run", file=sys.stderr, disable=not enabled,
                dynamic_ncols=True, mininterval=0.5, smoothing=0.1)


# --------------------------------------------------------------------------------------------
# The results table

FIXED_HEAD = ("point", "seed")
FIXED_TAIL = ("status", "error")


class ResultsTable:
    """``results.csv``: rows appended as tasks finish, one flush per task.

    The KPI columns are those of the first rows written; a later row with a new KPI makes the
    file be rewritten with the wider header (to a temporary name, then renamed).
    """

    def __init__(self, path: Path, params):
        self.path = Path(path)
        self.params = list(params)
        self.kpis: list[str] = []
        self.done: dict[tuple[int, int], dict] = {}
        self._fh = None
        self._writer = None

    @property
    def header(self):
        return [*FIXED_HEAD, *self.params, *self.kpis, *FIXED_TAIL]

    def load(self):
        """Read an existing table (resume): complete rows only; a torn last line is dropped."""
        with open(self.path, newline="") as fh:
            reader = csv.reader(fh)
            head = next(reader, None)
            if head is None:
                return
            params = [c for c in head[len(FIXED_HEAD):] if c in self.params]
            if head[:2] != list(FIXED_HEAD) or head[-2:] != list(FIXED_TAIL) or \
                    params != self.params:
                raise WorkbenchError(f"{self.path}: not the results table of this sweep "
                                     f"(columns {', '.join(head[:6])}…)")
            self.kpis = head[len(FIXED_HEAD) + len(self.params):-len(FIXED_TAIL)]
            torn = False
            for row in reader:
                if len(row) != len(head):
                    torn = True
                    continue
                d = dict(zip(head, row))
                try:
                    key = (int(d["point"]), int(d["seed"]))
                except ValueError:
                    torn = True
                    continue
                self.done[key] = d
        if torn:
            self._rewrite()

    def _rewrite(self):
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, self.header, restval="")
            w.writeheader()
            w.writerows(self.done.values())
        os.replace(tmp, self.path)

    def append(self, rows):
        """Write finished rows (dicts with the header's keys) and flush."""
        rows = list(rows)
        if not rows:
            return
        new = [k for r in rows for k in r if k not in self.header]
        if new:
            self.kpis += list(dict.fromkeys(new))
            self.close()
            if self.path.exists() and self.path.stat().st_size > 0:
                self._rewrite()
        if self._fh is None:
            fresh = not self.path.exists() or self.path.stat().st_size == 0
            self._fh = open(self.path, "a", newline="")
            self._writer = csv.DictWriter(self._fh, self.header, restval="")
            if fresh:
                self._writer.writeheader()
        self._writer.writerows(rows)
        self._fh.flush()
        for r in rows:
            self.done[(int(r["point"]), int(r["seed"]))] = {k: _csv_text(v) for k, v in r.items()}

    def close(self):
        if self._fh is not None:
            self._fh.close()
            self._fh = self._writer = None


def _csv_text(v) -> str:
    return "" if v is None else str(v)


def _number(text):
    try:
        v = float(text)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


# --------------------------------------------------------------------------------------------
# The sweep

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

    @property
    def runs_per_s(self) -> float:
        return self.evaluated / self.seconds if self.seconds > 0 else 0.0


def manifest(scenario_path, sets, grids, randoms, samples, sample_seed, seeds) -> dict:
    return {"scenario": str(Path(scenario_path).resolve()), "set": list(sets),
            "grid": list(grids), "random": list(randoms), "samples": samples,
            "sample_seed": sample_seed, "seeds": seeds}


def prepare_out(out: Path, spec: dict, resume: bool, force: bool) -> Path:
    """Create ``out``; refuse to mix sweeps. Returns the results path."""
    out = Path(out)
    results, man = out / RESULTS, out / MANIFEST
    if resume:
        if man.exists():
            try:
                old = json.loads(man.read_text())
            except (OSError, ValueError) as exc:
                raise WorkbenchError(f"{man}: unreadable ({exc})") from None
            diff = [k for k in spec if old.get(k) != spec[k]]
            if diff:
                raise WorkbenchError(f"--resume: {out} holds a different sweep ({', '.join(diff)} "
                                     f"differ{'s' if len(diff) == 1 else ''}); use the same "
                                     "options or another --out")
        elif results.exists():
            raise WorkbenchError(f"--resume: {results} exists but {man} is missing")
    elif results.exists() and not force:
        raise WorkbenchError(f"{results} exists: --resume to continue that sweep, --force to "
                             "start over, or another --out")
    out.mkdir(parents=True, exist_ok=True)
    if force and not resume:
        results.unlink(missing_ok=True)
    tmp = man.with_name(man.name + ".tmp")
    tmp.write_text(json.dumps(spec, indent=2) + "\n")
    os.replace(tmp, man)
    return results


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
    base_seed = validate_points(scenario_path, sets, keys, points)
    spec = manifest(scenario_path, sets, grids, randoms, samples, sample_seed, seeds)
    results_path = prepare_out(Path(out), spec, resume, force)
    table = ResultsTable(results_path, keys)
    if resume and results_path.exists():
        table.load()
    runs = make_runs(sets, keys, points, seeds, base_seed)
    todo = [r for r in runs if (r.point, r.seed) not in table.done]
    res = SweepResult(results_path, keys, table.done, skipped=len(runs) - len(todo))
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
                    if error is not None:
                        rows = [(r.point, r.seed, "failed", _error_text(error), {})
                                for r in tasks[i]]
                    else:
                        rows = result["rows"]
                        res.compute_seconds += result["seconds"]
                    out_rows = []
                    for p, s, status, err, kpis in rows:
                        row = {"point": p, "seed": s, **dict(zip(keys, points[p])), **kpis,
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


# --------------------------------------------------------------------------------------------
# Summary

def summarise(res: SweepResult, sort: str, maximize: bool = False, top: int = 10) -> list[dict]:
    """Points ranked by the mean of ``sort`` over their successful seeds (best first)."""
    by_point: dict[int, list[dict]] = {}
    for (p, _), row in res.rows.items():
        by_point.setdefault(p, []).append(row)
    ranked = []
    for p, rows in by_point.items():
        ok = [r for r in rows if r.get("status") == "ok"]
        vals = [v for v in (_number(r.get(sort)) for r in ok) if v is not None]
        if not vals:
            continue
        entry = {"point": p, "params": {k: rows[0].get(k) for k in res.params},
                 "seeds": len(ok), sort: sum(vals) / len(vals)}
        if len(vals) > 1:
            mean = entry[sort]
            entry[f"{sort}_std"] = math.sqrt(sum((v - mean) ** 2 for v in vals) / len(vals))
        for k in SUMMARY_KPIS:
            if k != sort:
                kv = [v for v in (_number(r.get(k)) for r in ok) if v is not None]
                entry[k] = sum(kv) / len(kv) if kv else None
        ranked.append(entry)
    ranked.sort(key=lambda e: e[sort], reverse=maximize)
    return ranked[:top]


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _fmt_param(text: str) -> str:
    """A parameter value as given, a long float (a random draw) shortened for the table."""
    v = _number(text)
    return f"{v:.6g}" if v is not None and len(text) > 8 else text


def format_summary(best: list[dict], params, sort: str) -> str:
    """The best points as a table: point, parameters, the sort KPI, a few pointing KPIs."""
    if not best:
        return "(no successful point)"
    kpis = [sort] + [k for k in SUMMARY_KPIS if k != sort and any(e.get(k) is not None
                                                                   for e in best)]
    short = [k.rsplit(".", 1)[-1] for k in params]  # the last key part, when that is unique
    head = ["point", *(short if len(set(short)) == len(short) else params), *kpis]
    rows = []
    for e in best:
        cell = _fmt(e[sort])
        if f"{sort}_std" in e:
            cell += f" ± {e[f'{sort}_std']:.2g}"
        rows.append([str(e["point"]), *(_fmt_param(str(e["params"][k])) for k in params), cell,
                     *(_fmt(e.get(k)) for k in kpis[1:])])
    widths = [max(len(r[i]) for r in [head] + rows) for i in range(len(head))]
    lines = ["  ".join(f"{v:>{w}}" for v, w in zip(r, widths)) for r in [head] + rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def kpi_checker(key: str, option: str):
    """``check(kpis)``: a :class:`WorkbenchError` if ``key`` is not a KPI (closest ones named)."""
    import difflib

    def check(kpis):
        if key not in kpis:
            near = difflib.get_close_matches(key, list(kpis), n=3)
            hint = f" (did you mean {', '.join(near)}?)" if near else \
                " (see workbench/kpi.py for the keys)"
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
