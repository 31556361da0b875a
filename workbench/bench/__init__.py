"""The speed benchmarks of ``workbench bench``.

- :mod:`~workbench.bench.harness` — results, the entry registry, timing, machine calibration, the
  JSON report and ``--compare``;
- the entries, by area: :mod:`~workbench.bench.plant` (SISO vs multibody, batch throughput, first
  call), :mod:`~workbench.bench.logging` (logged vs unlogged runs), :mod:`~workbench.bench.estimators`,
  :mod:`~workbench.bench.loop` (the closed loop's real-time factor), :mod:`~workbench.bench.memory`
  (a long logged run's peak memory), :mod:`~workbench.bench.sweep` (sweep throughput, Dask scaling,
  task overhead);
- :mod:`~workbench.bench.baseline` — the closed loop as a plain Python loop, the loop entry's
  baseline;
- :mod:`~workbench.bench.validation` — the paper's validation case (SISO against multibody:
  accuracy and speed), the work of ``workbench validate`` and of the ``siso_vs_multibody`` entry.
"""
