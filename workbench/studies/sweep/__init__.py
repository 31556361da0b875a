"""``workbench sweep``: many variants of a scenario on all local cores or on a Dask cluster.

A *point* is a list of ``--set``-style overrides; a *run* is a point with one seed; runs are
grouped into tasks that run in worker processes; every finished task's rows are appended to
``DIR/results.csv``. One module per concept:

- :mod:`~workbench.studies.sweep.points` — ``--grid`` / ``--random`` into points, validated
  before anything runs (:class:`Range` is also ``tune --param``);
- :mod:`~workbench.studies.sweep.tasks` — runs, tasks, and what a worker does with a task
  (:func:`evaluate_task`);
- :mod:`~workbench.studies.sweep.executor` — local processes or a Dask cluster behind one
  :class:`Pool`, workers that load the parent's components, retries after a worker died;
- :mod:`~workbench.studies.sweep.results` — the incremental results table, ``sweep.json`` and
  ``--resume``;
- :mod:`~workbench.studies.sweep.run` — :func:`run_sweep` and ``workbench sweep`` (:func:`main`);
- :mod:`~workbench.studies.sweep.summary` — the points ranked by a KPI, as a table.
"""

from workbench.studies.sweep.executor import (
    CONNECT_TIMEOUT_S,
    MAX_ATTEMPTS,
    PRELOAD,
    Pool,
    check_scheduler_address,
    load_worker_code,
    open_pool,
    run_tasks,
)
from workbench.studies.sweep.points import (
    Range,
    format_value,
    make_points,
    overrides_of,
    parse_grid,
    parse_range,
    split_values,
    validate_points,
)
from workbench.studies.sweep.results import (
    MANIFEST,
    RESULTS,
    ResultsTable,
    manifest,
    prepare_out,
)
from workbench.studies.sweep.run import (
    SweepResult,
    kpi_checker,
    main,
    progress_bar,
    run_sweep,
)
from workbench.studies.sweep.summary import SUMMARY_KPIS, format_summary, summarise
from workbench.studies.sweep.tasks import (
    MAX_BATCH,
    Run,
    default_batch,
    error_text,
    evaluate_task,
    make_runs,
    make_tasks,
)

__all__ = [
    "CONNECT_TIMEOUT_S", "MANIFEST", "MAX_ATTEMPTS", "MAX_BATCH", "PRELOAD", "RESULTS",
    "SUMMARY_KPIS", "Pool", "Range", "ResultsTable", "Run", "SweepResult",
    "check_scheduler_address", "default_batch", "error_text", "evaluate_task", "format_summary",
    "format_value", "kpi_checker", "load_worker_code", "main", "make_points", "make_runs",
    "make_tasks", "manifest", "open_pool", "overrides_of", "parse_grid", "parse_range",
    "prepare_out", "progress_bar", "run_sweep", "run_tasks", "split_values", "summarise",
    "validate_points",
]
