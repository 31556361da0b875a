"""Benchmark entries of the plant (the paper's claim): SISO vs multibody, batch throughput, compile cost.

- ``siso_vs_multibody`` — the validation case of :mod:`workbench.bench.validation` (the
  Tab. 1 harmonic test, 20 s at 1 ms) on the 3×SISO model, on MuJoCo running natively and on the
  same model as a plain Python loop (:func:`python_rk4_reference`, the interpreted baseline);
- ``batch_axis_steps_per_s`` — a parameter sweep of that case run as one batch;
- ``first_call`` — what the first call costs in a fresh process, compiling and from the cache.
- ``startup`` — a fresh-process `workbench run` of a 20 s scenario, against the interpreter start.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from workbench.bench.harness import Context, Result, entry, median_time, with_target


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
            return (u_ - bi * v_ - Ti * s) / Ji  # noqa: B023 - called within this axis' loop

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
    from workbench.bench.validation import DT, harmonic_torque
    from workbench.models.plant import multibody, simulate_siso
    from workbench.models.plant.mechanism import paper_tab1, siso_inertias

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
        with_target(Result("siso_validation_run", siso_s, "s", "multibody_validation_run",
                           ratio), "<=", 2e-3),
        with_target(Result("siso_vs_multibody", ratio, "x", "multibody_validation_run", ratio),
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
        secs = median_time(lambda: simulate_siso(tau, dt, J, 0.2, T, out=out),  # noqa: B023 - timed here
                           max(3, ctx.repeats // 3))
        rate = n * steps * 3 / secs
        name = "batch_axis_steps_per_s" if n == sizes[-1] else f"batch_axis_steps_per_s[{n}]"
        res = Result(name, rate, "axis-steps/s", "python_rk4_axis_steps_per_s", rate / py_rate)
        results.append(with_target(res, ">=", 3e8) if n == sizes[-1] else res)  # issue #16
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
        with_target(Result("first_call_compile_s", cold, "s", "first_call_cached_s",
                           cold / cached), "<=", 10.0),
        with_target(Result("first_call_cached_s", cached, "s", "import_numpy_numba_s",
                           imports / cached), "<=", 1.0),
    ]


def _wall(argv: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, env=env, capture_output=True, check=True, cwd=_ROOT)
    return time.perf_counter() - t0


_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@entry("startup", "a fresh-process `workbench run` of 20 s of ship_tracking (numba and design "
       "caches warm) vs a bare interpreter start and numpy + numba's import")
def _bench_startup(ctx: Context) -> list[Result]:
    """The wall time a user waits for a short run, whole command included: interpreter start,
    imports, scenario, build (designs from the cache), 20 s simulated, KPIs, printing. The
    baselines, in the same run: ``python -c pass`` and the import of numpy and numba (what any
    compiled-Python tool pays)."""
    exe = os.path.join(os.path.dirname(sys.executable), "workbench")
    run = [exe, "run", "scenarios/ship_tracking.toml", "--duration", "20", "--no-log"]
    env = dict(os.environ)
    repeats = 3 if ctx.quick else 5
    _wall(run, env)  # warm: the numba cache and the design cache hold this scenario
    bare = float(np.median([_wall([sys.executable, "-c", "pass"], env) for _ in range(repeats)]))
    base = float(np.median([_wall([sys.executable, "-c", "import numpy, numba"], env)
                            for _ in range(repeats)]))
    secs = float(np.median([_wall(run, env) for _ in range(repeats)]))
    return [Result("startup_python_s", bare, "s"),
            Result("startup_import_numpy_numba_s", base, "s", "startup_python_s", bare / base),
            with_target(Result("startup_run_20s_wall_s", secs, "s", "startup_import_numpy_numba_s",
                               base / secs), "<=", 1.0)]
