"""``workbench bench``: speed benchmarks, each against a baseline measured in the same run.

This machine is shared and noisy, so a raw figure means little; every entry names the entry it
is compared with (``baseline``) and reports ``ratio`` = its speed-up over that baseline. Entries
register themselves with :func:`entry`; later features add theirs the same way.

JSON (``--json FILE``)::

    {"machine": {...},
     "results": [{"name", "value", "unit", "baseline", "ratio", "target", "met"}, ...]}
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from typing import Callable

import numba
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.errors import WorkbenchError


@dataclass
class Result:
    """One benchmark figure. ``ratio`` is this entry's speed-up over ``baseline``.

    ``normalised`` is the figure in units of this machine's speed, so that figures from different
    machines compare (``workbench bench --compare``): a rate or speed-up times the seconds of the
    fixed calibration workload measured in the same run (:func:`calibrate`), a time divided by
    them.
    """

    name: str
    value: float
    unit: str
    baseline: str | None = None
    ratio: float | None = None
    target: str | None = None
    met: bool | None = None
    normalised: float | None = None
    interpreted: bool = False  # a plain-Python workload: normalised by the Python calibration


@dataclass
class _Entry:
    name: str
    fn: Callable[["Context"], list[Result]]
    help: str


_ENTRIES: dict[str, _Entry] = {}


def entry(name: str, help: str):
    """Register a benchmark group; ``fn(ctx)`` returns its :class:`Result` list."""

    def register(fn):
        _ENTRIES[name] = _Entry(name, fn, help)
        return fn

    return register


@dataclass
class Context:
    """Settings shared by the entries of one run."""

    repeats: int = 15
    quick: bool = False


def median_time(fn, repeats: int, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` over ``repeats`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _check(value: float, op: str, limit: float) -> bool:
    return value >= limit if op == ">=" else value <= limit


def _with_target(result: Result, op: str, limit: float) -> Result:
    result.target = f"{op} {limit:g}"
    result.met = _check(result.value, op, limit)
    return result


# --------------------------------------------------------------------------------------------
# Plant entries (the paper's claim): SISO vs multibody, batch throughput, compile cost.

def python_rk4_reference(tau, dt, J, b, T):
    """The baseline: the same model (sign law, RK4, ZOH torque) as a plain Python loop."""
    steps = tau.shape[0]
    q_out = [[0.0] * 3 for _ in range(steps)]
    v_out = [[0.0] * 3 for _ in range(steps)]
    for ax in range(3):
        Ji, bi, Ti = float(J[ax]), float(b[ax]), float(T[ax])
        q = v = 0.0

        def acc(v_, u_):
            s = (v_ > 0) - (v_ < 0)
            return (u_ - bi * v_ - Ti * s) / Ji

        for k in range(steps):
            u = float(tau[k, ax])
            k1 = acc(v, u)
            v2 = v + 0.5 * dt * k1
            k2 = acc(v2, u)
            v3 = v + 0.5 * dt * k2
            k3 = acc(v3, u)
            v4 = v + dt * k3
            k4 = acc(v4, u)
            q += dt / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
            v += dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            q_out[k][ax] = q
            v_out[k][ax] = v
    return np.array(q_out), np.array(v_out)


@entry("siso_vs_multibody", "validation case: SISO vs MuJoCo native (and plain-Python RK4)")
def _bench_siso_vs_multibody(ctx: Context) -> list[Result]:
    from workbench.models.plant import multibody, simulate_siso
    from workbench.models.plant.mechanism import paper_tab1, siso_inertias
    from workbench.commands.validate import DT, harmonic_torque

    mech = paper_tab1()
    J, b, T = siso_inertias(mech), mech.damping, mech.coulomb
    tau = harmonic_torque(20.0)
    siso_s = median_time(lambda: simulate_siso(tau, DT, J, b, T, friction="sign"), ctx.repeats)
    model = multibody.build_model(mech, DT, native_friction=True)
    mj_s = median_time(lambda: multibody.simulate_native(model, tau), max(3, ctx.repeats // 3))
    short = tau[:2000]  # the Python loop is slow: time 2 s and scale to 20 s
    py_s = median_time(lambda: python_rk4_reference(short, DT, J, b, T), 1 if ctx.quick else 3,
                       warmup=0) * tau.shape[0] / short.shape[0]
    ratio = mj_s / siso_s
    return [
        Result("multibody_validation_run", mj_s, "s"),
        Result("python_rk4_validation_run", py_s, "s", interpreted=True),
        _with_target(Result("siso_validation_run", siso_s, "s", "multibody_validation_run",
                            ratio), "<=", 2e-3),
        _with_target(Result("siso_vs_multibody", ratio, "x", "multibody_validation_run", ratio),
                     ">=", 50.0),
        Result("siso_vs_python_rk4", py_s / siso_s, "x", "python_rk4_validation_run",
               py_s / siso_s),
    ]


@entry("batch_axis_steps_per_s", "batch throughput (stick-slip law) for batch 1, 100, 10 000")
def _bench_batch(ctx: Context) -> list[Result]:
    """A parameter sweep of the validation case: each run its own J and T, the Tab. 1 input.

    With T drawn in [0.5, 10] N·m under the 11 N·m harmonic, some axes slide most of the time and
    others stick and break away twice a period, so both the RK4 path and the stick-slip events are
    exercised. A white-noise torque (an event almost every step) is reported too, as a worst case.
    """
    from workbench.models.plant import simulate_siso

    rng = np.random.default_rng(0)
    dt = 1e-3
    tau_py = 11.0 * np.sin(0.4 * np.pi * np.arange(1000) * dt)[:, None].repeat(3, 1)
    t_py = median_time(lambda: python_rk4_reference(tau_py, dt, np.ones(3), np.full(3, 0.2),
                                                    np.full(3, 10.0)), 1 if ctx.quick else 3, 0)
    py_rate = tau_py.size / t_py
    results = [Result("python_rk4_axis_steps_per_s", py_rate, "axis-steps/s", interpreted=True)]
    sizes = (1, 100, 1000) if ctx.quick else (1, 100, 10_000)
    for n in sizes:
        steps = 20_000 if n <= 100 else 2_000
        t = np.arange(steps) * dt
        tau = (11.0 * np.sin(0.4 * np.pi * t))[:, None].repeat(3, 1)
        J = rng.uniform(0.5, 3.0, (n, 3))
        T = rng.uniform(0.5, 10.0, (n, 3))
        out = (np.empty((n, steps, 3)), np.empty((n, steps, 3)))
        secs = median_time(lambda: simulate_siso(tau, dt, J, 0.2, T, out=out),
                           max(3, ctx.repeats // 3))
        rate = n * steps * 3 / secs
        name = "batch_axis_steps_per_s" if n == sizes[-1] else f"batch_axis_steps_per_s[{n}]"
        res = Result(name, rate, "axis-steps/s", "python_rk4_axis_steps_per_s", rate / py_rate)
        results.append(_with_target(res, ">=", 1e8) if n == sizes[-1] else res)
    # The largest batch again, with fresh output arrays and with a white-noise torque.
    fresh = median_time(lambda: simulate_siso(tau, dt, J, 0.2, T), 3)
    noise = rng.normal(0.0, 12.0, (steps, 3))
    worst = median_time(lambda: simulate_siso(noise, dt, J, 0.2, T, out=out), 3)
    for label, secs in (("fresh_output", fresh), ("white_noise_torque", worst)):
        rate = n * steps * 3 / secs
        results.append(Result(f"batch_axis_steps_per_s[{n},{label}]", rate, "axis-steps/s",
                              "python_rk4_axis_steps_per_s", rate / py_rate))
    return results


_FIRST_CALL = """
import time, numpy as np
t0 = time.perf_counter()
from workbench.models.plant import simulate_siso
tau = 11.0 * np.sin(0.4 * np.pi * np.arange(20000) * 1e-3)[:, None].repeat(3, 1)
simulate_siso(tau, 1e-3, [3.0, 2.0, 1.0], 0.2, 10.0, friction="sign")
print(time.perf_counter() - t0)
"""

_IMPORT_ONLY = """
import time
t0 = time.perf_counter()
import numpy, numba
print(time.perf_counter() - t0)
"""


def _subprocess_seconds(code: str, cache_dir: str) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    return float(out.stdout.strip().splitlines()[-1])


@entry("first_call", "first call of simulate_siso in a fresh process: compiling vs cached")
def _bench_first_call(ctx: Context) -> list[Result]:
    with tempfile.TemporaryDirectory(prefix="wb-numba-") as cache:
        imports = _subprocess_seconds(_IMPORT_ONLY, cache)
        cold = _subprocess_seconds(_FIRST_CALL, cache)  # empty cache: compiles and stores
        cached = min(_subprocess_seconds(_FIRST_CALL, cache) for _ in range(2))
    return [
        Result("import_numpy_numba_s", imports, "s"),
        _with_target(Result("first_call_compile_s", cold, "s", "first_call_cached_s",
                            cold / cached), "<=", 10.0),
        _with_target(Result("first_call_cached_s", cached, "s", "import_numpy_numba_s",
                            imports / cached), "<=", 1.0),
    ]


@entry("logging_realtime_factor", "60 s of ship_tracking at 1 kHz: default MCAP logging vs none")
def _bench_logging(ctx: Context) -> list[Result]:
    """Real-time factor of a logged run, with the same run unlogged as the baseline.

    The target's workload is the ship scenario's plant, vehicle and kinematics open loop (the
    standard topics: joints, vehicle, pointing, frames); the full closed loop, which adds a topic
    per sensor, estimator, tracker and controller, is reported beside it.
    """
    import tomllib
    from pathlib import Path

    from workbench.scenario import scenario_from_dict
    from workbench.sim import simulate

    from workbench.scenario import shipped

    data = tomllib.loads(shipped("ship_tracking").read_text())
    data["duration_s"] = 60.0
    open_loop = {k: v for k, v in data.items()
                 if k not in ("sensors", "estimator", "tracking", "controller")}
    open_loop["antenna"] = dict(data["antenna"], start_on_target=True)
    reps = 2 if ctx.quick else 5
    results = []
    for label, d in (("", open_loop), ("closed_loop_", data)):
        scenario = scenario_from_dict(d, "ship_tracking")
        with tempfile.TemporaryDirectory(prefix="wb-bench-") as tmp:
            log = Path(tmp) / "run.mcap"
            logged = median_time(lambda: simulate(scenario, log, keep=False, overwrite=True),
                                 reps)
            size = log.stat().st_size
        bare = median_time(lambda: simulate(scenario, None, keep=False), reps)
        base = Result(f"{label}run_no_log_realtime_factor", 60.0 / bare, "x")
        res = Result(f"{label}logging_realtime_factor", 60.0 / logged, "x", base.name,
                     bare / logged)
        results += [base, _with_target(res, ">=", 100.0) if not label else res,
                    Result(f"{label}log_size_mb_per_min", size / 1e6, "MB/min")]
    return results


@entry("estimators", "estimator throughput, with filterpy's pure-Python KalmanFilter as baseline")
def _bench_estimators(ctx: Context) -> list[Result]:
    """Samples/s of each estimator; per-axis filters count one sample per axis update."""
    from estimators.attitude import bench_attitude
    from estimators.axis import (complementary_gain, complementary_run, design_kalman,
                                 kalman_run, reference_filter)

    rng = np.random.default_rng(0)
    dt = 1e-3
    d = design_kalman(dt, 5e-5, 1e-3, 1.0, 3e-5)
    n = 50_000 if ctx.quick else 200_000
    angle = np.cumsum(rng.normal(0, 1e-4, (n, 3)), axis=0)
    rate = rng.normal(0, 1e-3, (n, 3))

    kf = reference_filter(d)
    m = 2_000 if ctx.quick else 10_000
    z = np.stack([angle[:m, 0], rate[:m, 0]], axis=1)[:, :, None]

    def filterpy_loop():
        for k in range(m):
            kf.predict()
            kf.update(z[k])

    base = m / median_time(filterpy_loop, 1 if ctx.quick else 3, warmup=0)
    results = [Result("filterpy_kalman_samples_per_s", base, "samples/s", interpreted=True)]
    xs, vs = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    out = np.empty((n, 3, 3))
    a = complementary_gain(2.0, dt)
    runs = {
        "kalman": lambda: kalman_run(d.F, d.Q, d.H, d.R, d.P0, angle, rate, xs, vs),
        "complementary": lambda: complementary_run(angle, rate, a, dt, 0.2, out),
    }
    for name, fn in runs.items():
        rate_s = 3 * n / median_time(fn, max(3, ctx.repeats // 3))
        results.append(_with_target(Result(f"estimator_{name}_samples_per_s", rate_s, "samples/s",
                                           "filterpy_kalman_samples_per_s", rate_s / base),
                                    ">=", 1e6))
    for name, target in (("attitude-ekf", 2e5), ("mahony", None)):
        rate_s = bench_attitude(name, n=n)
        res = Result(f"estimator_{name}_samples_per_s", rate_s, "samples/s",
                     "filterpy_kalman_samples_per_s", rate_s / base)
        results.append(_with_target(res, ">=", target) if target else res)
    return results


@entry("closed_loop_realtime_factor", "60 s closed-loop ship_tracking, no log, vs a plain "
       "Python loop over python-control / filterpy objects")
def _bench_closed_loop(ctx: Context) -> list[Result]:
    """Real-time factor of the compiled closed loop (sensors, kalman, tracker + IK, cascade,
    kinematics, KPIs) and of the same signal flow as a plain Python loop (:mod:`workbench.baseline`,
    timed over a few seconds and scaled)."""
    from pathlib import Path

    from workbench.bench import baseline
    from workbench.scenario import load_scenario
    from workbench.sim import simulate

    from workbench.scenario import shipped

    scenario = load_scenario(shipped("ship_tracking"), ["duration_s=60"])
    compiled = median_time(lambda: simulate(scenario, None, keep=False), 2 if ctx.quick else 5)
    short = 1.0 if ctx.quick else 3.0
    python_s = median_time(lambda: baseline.run(scenario, short), 1, warmup=0) * 60.0 / short
    return [
        Result("closed_loop_python_realtime_factor", 60.0 / python_s, "x", interpreted=True),
        _with_target(Result("closed_loop_realtime_factor", 60.0 / compiled, "x",
                            "closed_loop_python_realtime_factor", python_s / compiled),
                     ">=", 1000.0),
    ]


# --------------------------------------------------------------------------------------------

def machine_info() -> dict:
    """What the figures were measured on."""
    import numba

    info = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "numpy": np.__version__,
        "numba": numba.__version__,
    }
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    info["cpu_model"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        import mujoco

        info["mujoco"] = mujoco.__version__
    except ImportError:  # pragma: no cover
        pass
    try:
        load = os.getloadavg()
        info["load_average_1min"] = load[0]
    except OSError:  # pragma: no cover
        pass
    return info


_PEAK_RSS = """
import sys
from workbench.commands.main import main
status = main(sys.argv[1:])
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
    from pathlib import Path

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
        _with_target(Result(f"memory_{label}_logged_peak_rss", long_mb, "MiB"), "<=", 2048.0),
        Result(f"memory_{label}_logged_log_size", size, "MB"),
        Result(f"memory_{label}_logged_wall", wall, "s"),
    ]


@entry("sweep", "10 000 closed-loop 20 s runs on local workers; Dask 2 vs 1 workers; task "
       "overhead")
def _bench_sweep(ctx: Context) -> list[Result]:
    """:mod:`workbench.sweep_bench`: the whole sweep as a user runs it (pool start-up and
    validation included; quick: 200 runs), a Dask ``LocalCluster`` on 127.0.0.1 of 1 and of 2
    workers (warmed up), and what a task costs besides its runs, local processes vs Dask."""
    from workbench.bench import sweep as sb

    thr = sb.sweep_throughput(n=200 if ctx.quick else 10_000)
    dsk = sb.dask_scaling(n=80 if ctx.quick else 800)
    ovh = sb.task_overhead(quick=ctx.quick)
    n = thr["runs"]
    res = [Result(f"sweep_{n}_runs_of_20s_wall", thr["seconds"], "s"),
           Result("sweep_runs_per_s", thr["runs_per_s"], "runs/s"),
           Result("dask_1_worker_runs_per_s", dsk["workers_1"]["runs_per_s"], "runs/s"),
           Result("dask_2_workers_runs_per_s", dsk["workers_2"]["runs_per_s"], "runs/s",
                  "dask_1_worker_runs_per_s", dsk["ratio"]),
           _with_target(Result("dask_2_vs_1_worker_speedup", dsk["ratio"], "x",
                               "dask_1_worker_runs_per_s", dsk["ratio"]), ">=", 1.7),
           Result("task_overhead_local_empty_task", ovh["local"]["empty_task_ms"] / 1e3, "s"),
           Result("task_overhead_dask_empty_task", ovh["dask"]["empty_task_ms"] / 1e3, "s",
                  "task_overhead_local_empty_task", ovh["dask_over_local_empty_task"]),
           Result(f"task_overhead_local_per_point_batch_{sb.BATCHED}",
                  ovh["local"][f"empty_point_ms_batch_{sb.BATCHED}"] / 1e3, "s"),
           Result(f"task_overhead_dask_per_point_batch_{sb.BATCHED}",
                  ovh["dask"][f"empty_point_ms_batch_{sb.BATCHED}"] / 1e3, "s")]
    if n >= 10_000:
        _with_target(res[0], "<=", 120.0)
    return res


# --------------------------------------------------------------------------------------------
# Machine normalisation: a fixed workload timed in the same run.

LOWER_IS_BETTER = {"s"}
"""Units of figures where smaller is faster; every other speed unit is a rate or a speed-up."""
NOT_SPEED = {"MB/min", "MB", "MiB"}
"""Units that are not speeds (sizes): reported, never normalised or compared."""


@numba.njit(cache=True)
def _calibration_kernel(n):
    """Scalar floating point, transcendental calls and data-dependent branches: the mix of the
    compiled loops benchmarked here (RK4 steps, kinematics, filters), without memory traffic."""
    q, v, acc = 0.0, 0.0, 0.0
    for k in range(n):
        u = 11.0 * math.sin(1e-3 * k)
        s = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
        a = (u - 0.2 * v - 10.0 * s) / 3.0
        v += 1e-3 * a
        q += 1e-3 * v
        acc += math.cos(q) * 1e-6
    return q + acc


def _python_calibration(n):
    q = v = 0.0
    for k in range(n):
        u = 11.0 * ((k % 628) / 100.0 - 3.14)
        s = (v > 0) - (v < 0)
        v += 1e-3 * (u - 0.2 * v - 10.0 * s) / 3.0
        q += 1e-3 * v
    return q


def calibrate(repeats: int = 7) -> dict:
    """Seconds of the fixed calibration workloads on this machine, now (best of ``repeats``).

    ``compiled``: 2·10⁶ iterations of a numba loop; ``python``: 2·10⁵ iterations of the same kind
    of loop in the interpreter. The best of several repeats is the machine's speed with the least
    interference from other processes.
    """
    _calibration_kernel(10)
    compiled = min(_timed(lambda: _calibration_kernel(2_000_000)) for _ in range(repeats))
    python = min(_timed(lambda: _python_calibration(200_000)) for _ in range(max(3, repeats // 2)))
    return {"compiled_s": compiled, "python_s": python}


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def normalise(result: Result, calibration: dict) -> None:
    """Fill ``result.normalised`` (see :class:`Result`); interpreted workloads (the plain-Python
    baselines) use the Python calibration, everything else the compiled one."""
    if result.unit in NOT_SPEED:
        return
    c = calibration["python_s" if result.interpreted else "compiled_s"]
    result.normalised = result.value / c if result.unit in LOWER_IS_BETTER else result.value * c


def run(only=None, quick=False) -> dict:
    """Run the selected entries (all by default) and return the JSON-ready report."""
    names = list(_ENTRIES) if not only else list(only)
    unknown = [n for n in names if n not in _ENTRIES]
    if unknown:
        raise WorkbenchError(f"--only: unknown benchmark {unknown[0]!r} "
                             f"(known: {', '.join(_ENTRIES)})")
    ctx = Context(repeats=5 if quick else 15, quick=quick)
    before = calibrate()
    results = []
    for name in names:
        results.extend(_ENTRIES[name].fn(ctx))
    after = calibrate()
    # The faster of the two measurements of each workload: the least disturbed one.
    calibration = {k: min(before[k], after[k]) for k in before}
    calibration["spread"] = {k: max(before[k], after[k]) / min(before[k], after[k]) - 1.0
                             for k in before}
    for r in results:
        normalise(r, calibration)
    return {"machine": machine_info(), "calibration": calibration,
            "results": [asdict(r) for r in results]}


def compare(report: dict, old: dict, max_regression_pct: float) -> tuple[list[dict], bool]:
    """Normalised figures of ``report`` against ``old``: rows and whether any regressed.

    A figure regresses when its normalised speed is worse than the old one by more than
    ``max_regression_pct`` percent; figures missing from either report are listed, not judged.
    """
    before = {r["name"]: r for r in old.get("results", [])}
    rows, failed = [], False
    for r in report["results"]:
        o = before.get(r["name"])
        if r.get("normalised") is None or o is None or o.get("normalised") in (None, 0):
            continue
        lower = r["unit"] in LOWER_IS_BETTER
        speed = o["normalised"] / r["normalised"] if lower else r["normalised"] / o["normalised"]
        change = (speed - 1.0) * 100.0  # + faster, − slower
        bad = change < -max_regression_pct
        failed |= bad
        rows.append({"name": r["name"], "old": o["value"], "new": r["value"], "unit": r["unit"],
                     "change_pct": change, "regressed": bad})
    return rows, failed


def format_compare(rows: list[dict], max_regression_pct: float) -> str:
    """The table printed by ``workbench bench --compare``."""
    lines = [f"{'benchmark':<48}{'old':>22}{'new':>22}{'normalised':>12}  verdict"]
    for r in rows:
        verdict = f"REGRESSED (> {max_regression_pct:g} % slower)" if r["regressed"] else "ok"
        lines.append(f"{r['name']:<48}{_fmt(r['old'], r['unit']):>22}"
                     f"{_fmt(r['new'], r['unit']):>22}{r['change_pct']:>+11.1f}%  {verdict}")
    n_bad = sum(r["regressed"] for r in rows)
    lines.append(f"compare: {len(rows) - n_bad} ok, {n_bad} regressed "
                 f"(machine-normalised figures; + is faster)")
    return "\n".join(lines)


def _fmt(value: float, unit: str) -> str:
    if unit == "s":
        return f"{value * 1e3:.3f} ms" if value < 1 else f"{value:.3f} s"
    if unit == "x":
        return f"{value:.1f}x"
    if unit == "samples/s":
        return f"{value:.3e} samples/s"
    if unit in ("MB/min", "MB", "MiB"):
        return f"{value:.1f} {unit}"
    return f"{value:.3e} {unit}"


def format_table(report: dict) -> str:
    """The readable table printed by ``workbench bench``."""
    rows = [f"{'benchmark':<52}{'value':>22}  {'vs baseline':<50}{'target':>12}"]
    for r in report["results"]:
        base = f"{r['ratio']:.1f}x over {r['baseline']}" if r["baseline"] else ""
        target = ""
        if r["target"]:
            target = f"{r['target']} {'ok' if r['met'] else 'MISSED'}"
        rows.append(f"{r['name']:<52}{_fmt(r['value'], r['unit']):>22}  {base:<50}{target:>12}")
    m = report["machine"]
    rows.append(f"\nmachine: {m.get('cpu_model', m['processor'])}, {m['cpu_count']} cores, "
                f"load {m.get('load_average_1min', float('nan')):.2f}, python {m['python']}")
    c = report.get("calibration")
    if c:
        rows.append(f"calibration: compiled {c['compiled_s'] * 1e3:.2f} ms, python "
                    f"{c['python_s'] * 1e3:.2f} ms (start/end spread "
                    f"{100 * c['spread']['compiled_s']:.0f} % / {100 * c['spread']['python_s']:.0f} %)")
    return "\n".join(rows)


def read_report(path) -> dict:
    """A ``workbench bench --json`` file (one-line error if it is not one)."""
    try:
        with open(path) as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise WorkbenchError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:
        raise WorkbenchError(f"{path}: not a bench JSON report ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("results"), list):
        raise WorkbenchError(f"{path}: not a bench JSON report (no 'results' list)")
    if not any(isinstance(r, dict) and r.get("normalised") is not None for r in data["results"]):
        raise WorkbenchError(f"{path}: has no machine-normalised figures (written by an older "
                             f"workbench bench; run it again)")
    return data


def main(only=None, json_path=None, quick=False, compare_path=None,
         max_regression_pct: float = 25.0) -> int:
    """CLI body of ``workbench bench``; exit 1 when ``--compare`` finds a regression."""
    old = read_report(compare_path) if compare_path else None  # fail before the long run
    report = run(only=only, quick=quick)
    print(format_table(report))
    if json_path:
        with open(json_path, "w") as fh:
            json.dump(report, fh, indent=2)
        print(f"wrote {json_path}")
    if old is not None:
        rows, failed = compare(report, old, max_regression_pct)
        print()
        print(format_compare(rows, max_regression_pct))
        return 1 if failed else 0
    return 0
