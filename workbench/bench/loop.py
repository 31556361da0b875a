"""Benchmark entry of the closed loop: its real-time factor, against the same loop in plain Python.

The baseline (:mod:`workbench.bench.baseline`) runs the same signal flow over python-control and
filterpy objects; it is timed over a few seconds and scaled, since it is slow.
"""

from __future__ import annotations

import math
import time

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: the one cache mechanism)
from workbench.bench.harness import Context, Result, entry, median_time, with_target
from workbench.sim.dispatch import floats, ints, step_at

COMPLIANT = ("antenna.transmission={stiffness_nm_rad=[8000.0,7100.0,6200.0], "
             "damping_nms_rad=[1.8,1.5,1.1], backlash_deg=[0.01,0.01,0.01], "
             "motor_side_inertia_kg_m2=[0.043,0.030,0.019]}")
"""The compliant drive train of the bench: docs/transmission.md's belts, with backlash."""


@entry("closed_loop_realtime_factor", "60 s closed-loop ship_tracking, no log, vs a plain "
       "Python loop over python-control / filterpy objects; ship_rf_tracking (RF on) and "
       "ship_tracking on compliant belts with backlash vs it")
def _bench_closed_loop(ctx: Context) -> list[Result]:
    """Real-time factor of the compiled closed loop (sensors, kalman, tracker + IK, cascade,
    kinematics, KPIs) and of the same signal flow as a plain Python loop
    (:mod:`workbench.bench.baseline`, timed over a few seconds and scaled)."""
    from workbench.bench import baseline
    from workbench.scenario import load_scenario, shipped
    from workbench.sim import simulate

    scenario = load_scenario(shipped("ship_tracking"), ["duration_s=60"])
    rf = load_scenario(shipped("ship_rf_tracking"), ["duration_s=60"])
    repeats = 2 if ctx.quick else 5
    compiled = median_time(lambda: simulate(scenario, None, keep=False), repeats)
    # RF tracking on (issue #13): the MEMS chain, the beacon and rf-track, against the ship loop
    # measured just before it
    compiled_rf = median_time(lambda: simulate(rf, None, keep=False), repeats)
    # A compliant drive train (issue #14): belts with 0.01° of backlash on every axis, the example
    # of docs/transmission.md, against the rigid loop
    belt = load_scenario(shipped("ship_tracking"), ["duration_s=60", COMPLIANT])
    compiled_belt = median_time(lambda: simulate(belt, None, keep=False), repeats)
    short = 1.0 if ctx.quick else 3.0
    python_s = median_time(lambda: baseline.run(scenario, short), 1, warmup=0) * 60.0 / short
    return [
        Result("closed_loop_python_realtime_factor", 60.0 / python_s, "x", interpreted=True),
        with_target(Result("closed_loop_realtime_factor", 60.0 / compiled, "x",
                           "closed_loop_python_realtime_factor", python_s / compiled),
                    ">=", 1000.0),
        with_target(Result("closed_loop_rf_realtime_factor", 60.0 / compiled_rf, "x",
                           "closed_loop_realtime_factor", compiled / compiled_rf),
                    ">=", 1000.0),
        with_target(Result("closed_loop_compliant_realtime_factor", 60.0 / compiled_belt, "x",
                           "closed_loop_realtime_factor", compiled / compiled_belt),
                    ">=", 1000.0),
    ]


# ------------------------------------------------------------------------------- cost breakdown
COST_SECONDS = 10.0
"""Simulated seconds of the recorded chunk each stage is replayed on."""
COST_CALLS = 4
"""Steps of a stage on each recorded row it is due at (see :func:`stage_costs`)."""


@nb.njit(cache=True)
def _replay(steps, views, j, every, k0, rows, bus, calls):
    """Stage ``j`` on the recorded bus rows (row ``r``: plant step ``k0 + r``) at its own rate:
    each due row is copied into ``bus`` (one bus, hot in the cache as in the loop), then the stage
    steps ``calls`` times on it (0: the copying alone, the overhead subtracted)."""
    for r in range(rows.shape[0]):
        k = k0 + r
        if k % every == 0:
            for c in range(bus.shape[0]):
                bus[c] = rows[r, c]
            for _ in range(calls):
                step = step_at(steps, j)
                step(floats(views, j, 0), ints(views, j), floats(views, j, 2), bus, k)


def stage_costs(scenario, repeats: int = 5) -> dict[str, float]:
    """Each stage's cost per plant step [ns] (its step's time amortised over the steps it skips),
    measured by replaying it alone on the bus rows of a recorded chunk of the run itself (its
    inputs are those of the real run), best of ``repeats``, less the cost of copying the rows.
    Each due row is stepped on :data:`COST_CALLS` times, so that a cheap stage's time stands out
    of the copying's (its state then runs ahead of the recorded inputs; the work per call is the
    same)."""
    from workbench.sim import exo as exogenous
    from workbench.sim.dispatch import step_table, view_table
    from workbench.sim.run import _Run, _run_context

    motion, geometry, torque, dt = _run_context(scenario)
    n = int(round(COST_SECONDS / dt))
    exo = exogenous.fill(motion, geometry, 0, n, dt, torque)
    recorded = _Run(scenario, motion, geometry, None, keep=True, overwrite=False,
                    chunk_seconds=COST_SECONDS)
    recorded.prepare(0, n)
    recorded.advance(0, n, dt, exo)
    rows = np.ascontiguousarray(recorded.rec[:n])
    out: dict[str, float] = {}
    for j, name in enumerate(st.name for st in recorded.stages):
        best = {COST_CALLS: math.inf, 0: math.inf}
        for _ in range(repeats):
            fresh = _Run(scenario, motion, geometry, None, keep=False, overwrite=False,
                         chunk_seconds=COST_SECONDS)
            fresh.prepare(0, n)
            steps = step_table([st.step for st in fresh.stages])
            views = view_table([(st.f, st.i, st.s) for st in fresh.stages])
            bus = np.zeros(rows.shape[1])
            for calls in best:
                t0 = time.perf_counter()
                _replay(steps, views, j, int(fresh.stages[j].every), 0, rows, bus, calls)
                best[calls] = min(best[calls], time.perf_counter() - t0)
        out[name] = max(0.0, best[COST_CALLS] - best[0]) / (COST_CALLS * n) * 1e9
    return out


@entry("closed_loop_cost", "where a 60 s ship_tracking run spends its time: each stage's ns per "
       "plant step (replayed alone on a recorded chunk), the loop body, the Python phases")
def _bench_cost(ctx: Context) -> list[Result]:
    """The cost breakdown of the closed loop (issue #16): per stage [ns per plant step], the loop
    body (the compiled chunks less the stages) and the phases around the chunks [ms per 60 s run],
    each the best of the repetitions. Not speeds to compare with a baseline: a map of
    where the next speed-up is."""
    from workbench.scenario import load_scenario, shipped
    from workbench.sim.run import _run_batch

    scenario = load_scenario(shipped("ship_tracking"), ["duration_s=60"])
    repeats = 2 if ctx.quick else 5
    _run_batch([scenario], [None], keep=False)  # warm
    phases: dict[str, list[float]] = {}  # each phase's best of the repetitions, like the stages
    for _ in range(repeats):
        timings: dict[str, float] = {}
        _run_batch([scenario], [None], keep=False, timings=timings)
        for k, v in timings.items():
            phases.setdefault(k, []).append(v)
    costs = stage_costs(scenario, repeats)
    steps = 60.0 * scenario.config.rates.plant_hz
    loop_ns = min(phases["loop"]) / steps * 1e9
    out = [Result(f"cost_stage_{name}", ns, "ns/step") for name, ns in costs.items()]
    out.append(Result("cost_loop_body", max(0.0, loop_ns - sum(costs.values())), "ns/step"))
    out.append(Result("cost_loop_total", loop_ns, "ns/step"))
    out += [Result(f"cost_phase_{k}", min(v) * 1e3, "ms")
            for k, v in phases.items() if k != "loop"]
    return out
