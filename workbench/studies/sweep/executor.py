"""Where tasks run: local worker processes or a Dask cluster, behind one interface.

Tasks go through one :class:`concurrent.futures.Executor` (:class:`Pool`): a
``ProcessPoolExecutor`` locally, ``distributed.Client(...).get_executor()`` with ``--scheduler`` —
the same code path for both (:func:`run_tasks`).

Workers load the components the parent process loaded (:func:`workbench.components.registry.user_code`):
installed plugins and component files again, by name and by path — local workers in their
initializer, Dask workers before their first task. Components registered in-process (a notebook
cell, code no worker can import) reach local workers only by forking them from the parent; a
Dask worker cannot have them, which is an error that says what to do instead.

Faults: a local worker process that dies (``BrokenProcessPool``) costs a new pool and a retry of
the unfinished tasks (:data:`MAX_ATTEMPTS` per task); a Dask worker that dies is handled by the
scheduler, which reschedules its tasks.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sys
import threading

from workbench.components.registry import PACKAGES, load_user_code, user_code
from workbench.errors import WorkbenchError
from workbench.studies.sweep.tasks import error_text

MAX_ATTEMPTS = 3
"""Tries of one task whose local worker process died before it gets ``failed`` rows."""
CONNECT_TIMEOUT_S = 5.0
PRELOAD = ("workbench.sim", "workbench.scenario.load", "workbench.components.registry",
           "workbench.scoring.kpi", "workbench.scoring.compliance", "workbench.models.vehicle",
           "workbench.sensors", "workbench.trackers", "estimators", "controllers",
           "workbench.studies.sweep.tasks")
"""Modules the local forkserver imports before forking workers (a missing one is skipped), besides
the built-in component modules the parent has imported (:func:`_preload`)."""


# --------------------------------------------------------------------------------------------
# The worker side: the parent's components, loaded once per worker process

_USER_CODE: tuple[str, str] | None = None
"""What this worker process loaded (the spec as JSON) and the error doing so ("": none)."""
_USER_CODE_LOCK = threading.Lock()  # a Dask worker may run several tasks at once, in threads


def load_worker_code(spec: dict | None) -> None:
    """Load the user code ``spec`` (:func:`~workbench.components.registry.user_code` of the parent)
    once per process; a failure to load it is raised again for every task."""
    global _USER_CODE
    key = json.dumps(spec or {}, sort_keys=True)
    with _USER_CODE_LOCK:
        if _USER_CODE is None or _USER_CODE[0] != key:
            try:
                load_user_code(spec)
                _USER_CODE = (key, "")
            except Exception as exc:  # noqa: BLE001 - reported with every task's rows
                _USER_CODE = (key, f"a worker could not load the components the sweep was "
                                   f"started with: {error_text(exc)}")
        error = _USER_CODE[1]
    if error:
        raise WorkbenchError(error)


def _worker_init(spec=None):
    """Local worker processes leave Ctrl-C to the main process (which stops them) and load the
    parent's components before their first task."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # An initializer that raises breaks the whole pool (and prints a traceback): the error is
    # kept instead and fails the tasks, one line each.
    with contextlib.suppress(Exception):
        load_worker_code(spec)


class WithUserCode:
    """``fn`` run after the parent's components are loaded in the worker (picklable: a Dask task)."""

    def __init__(self, fn, spec: dict):
        self.fn = fn
        self.spec = spec

    def __call__(self, *args):
        load_worker_code(self.spec)
        return self.fn(*args)


def _preload() -> list[str]:
    """:data:`PRELOAD` and the built-in component modules the parent imported (discovery): workers
    forked from the forkserver start with them, their kernels loaded."""
    prefixes = tuple(f"{p}." for p in PACKAGES)
    return [*PRELOAD, *sorted(m for m in list(sys.modules) if m.startswith(prefixes))]


# --------------------------------------------------------------------------------------------
# The pool

def check_scheduler_address(address: str) -> str:
    if "://" not in address or not address.split("://", 1)[1]:
        raise WorkbenchError(f"--scheduler {address!r}: expected an address like "
                             "tcp://127.0.0.1:8786")
    return address


class Pool:
    """A :class:`concurrent.futures.Executor` that can be recreated after a worker died.

    ``Pool.local(n)``: a ``ProcessPoolExecutor`` of ``n`` processes (forked from a forkserver, or
    from this process when components were registered in-process); ``Pool.dask(address)``: the
    executor of a ``distributed.Client`` connected to a running scheduler (unreachable within
    ``timeout`` seconds: a :class:`WorkbenchError`). ``user_code`` is what the workers load.
    """

    def __init__(self, make, workers: int, kind: str, closer=None, describe="", user_code=None):
        self._make = make
        self.workers = workers
        self.kind = kind
        self._closer = closer
        self.describe = describe
        self.user_code = user_code or {}
        self.executor = make()

    @classmethod
    def local(cls, workers: int | None = None) -> Pool:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        n = workers or os.cpu_count() or 1
        if n < 1:
            raise WorkbenchError(f"--workers must be >= 1, got {n}")
        spec = user_code()
        ctx: multiprocessing.context.BaseContext
        if spec["in_process"]:
            # components registered from code no worker can import (a notebook cell): only a
            # child forked from this process has them
            ctx = multiprocessing.get_context("fork")
        elif "forkserver" in multiprocessing.get_all_start_methods():
            # forkserver: one clean server process imports the simulation (and loads its
            # compiled kernels) once; every worker, and every replacement after a worker died,
            # is forked from it in milliseconds.
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload(_preload())
        else:  # pragma: no cover - not on Linux / macOS
            ctx = multiprocessing.get_context("spawn")
        return cls(lambda: ProcessPoolExecutor(max_workers=n, mp_context=ctx,
                                               initializer=_worker_init, initargs=(spec,)),
                   n, "local", describe=f"{n} local worker process{'es' if n > 1 else ''}",
                   user_code=spec)

    @classmethod
    def dask(cls, address: str, timeout: float = CONNECT_TIMEOUT_S) -> Pool:
        import logging

        check_scheduler_address(address)
        spec = user_code()
        if spec["in_process"]:
            raise WorkbenchError(
                f"--scheduler: Dask workers cannot load components registered in this process "
                f"({', '.join(spec['in_process'])}); put them in a .py file and load it with "
                "--components FILE.py (from Python: workbench.components.registry."
                "load_module_file)")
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
            for q, lv in zip(quiet, levels, strict=True):
                q.setLevel(lv)
        n = max(1, sum(client.nthreads().values()))
        return cls(lambda: client.get_executor(pure=False), n, "dask",
                   closer=client.close, describe=f"Dask scheduler {address} ({n} worker threads)",
                   user_code=spec)

    def submit(self, fn, *args):
        """``fn(*args)`` on a worker that has loaded the parent's components (a local worker did
        in its initializer: then this only reports a failure to)."""
        return self.executor.submit(WithUserCode(fn, self.user_code), *args)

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
        futures = {pool.submit(fn, *args): i for i, args in pending.items()}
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
