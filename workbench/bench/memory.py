"""Benchmark entry of memory: the peak resident memory of a long, fully logged run.

A logged run streams its log, so its memory grows only by the per-sample KPI inputs. The run is a
``workbench run`` in a child process (:func:`peak_rss_of_run`), measured from inside it, so that
the figure is that program's alone.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from workbench.bench.harness import Context, Result, entry, with_target
from workbench.errors import WorkbenchError

_PEAK_RSS = """
import runpy, sys
try:  # as `python -m workbench ...`
    runpy.run_module("workbench", run_name="__main__")
except SystemExit as stop:
    status = stop.code
with open("/proc/self/status") as fh:  # VmHWM: this program's peak (ru_maxrss would include
    hwm = [ln for ln in fh if ln.startswith("VmHWM:")]  # the forking parent's, before exec)
print(int(hwm[0].split()[1]) if hwm else -1, file=sys.stderr)
sys.exit(status)
"""


def peak_rss_of_run(scenario_path, duration_s: float, log_path) -> tuple[float, float]:
    """``workbench run`` of ``scenario_path`` for ``duration_s`` with its full log, in a child
    process: (peak resident memory [MiB], wall seconds)."""
    cmd = [sys.executable, "-c", _PEAK_RSS, "run", str(scenario_path), "--set",
           f"duration_s={duration_s!r}", "--out", str(log_path), "--force"]
    t0 = time.perf_counter()
    out = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    lines = out.stderr.strip().splitlines()
    if out.returncode != 0 or not lines or not lines[-1].lstrip("-").isdigit():
        raise WorkbenchError(f"memory run failed: {out.stderr.strip()}")
    return int(lines[-1]) / 1024.0, wall  # VmHWM is in KiB


@entry("memory_1h_logged", "peak resident memory of a 1 h closed-loop run at 1 kHz, fully "
       "logged (streamed)")
def _bench_memory(ctx: Context) -> list[Result]:
    """Peak RSS of ``ship_tracking`` closed loop with every topic logged: one hour (quick: five
    minutes), against the same run for one minute as the baseline — a streaming run grows only by
    the per-sample KPI inputs (about 0.15 MB per simulated second), not by the log."""
    from workbench.scenario import shipped

    scenario = shipped("ship_tracking")
    long_s = 300.0 if ctx.quick else 3600.0
    with tempfile.TemporaryDirectory(prefix="wb-mem-") as tmp:
        short_mb, _ = peak_rss_of_run(scenario, 60.0, Path(tmp) / "short.mcap")
        long_mb, wall = peak_rss_of_run(scenario, long_s, Path(tmp) / "long.mcap")
        size = (Path(tmp) / "long.mcap").stat().st_size / 1e6
    label = "1h" if not ctx.quick else "5min"
    return [
        Result("memory_1min_logged_peak_rss", short_mb, "MiB"),
        with_target(Result(f"memory_{label}_logged_peak_rss", long_mb, "MiB"), "<=", 2048.0),
        Result(f"memory_{label}_logged_log_size", size, "MB"),
        Result(f"memory_{label}_logged_wall", wall, "s"),
    ]
