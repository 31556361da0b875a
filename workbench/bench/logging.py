"""Logging throughput, for the ``workbench bench`` harness (never a timed test: machines here are noisy).

Default logging of a 1 kHz run is, per tick, one ``/tf`` FrameTransforms (5 frames, line of sight
included) and one message on each of ``/joints``, ``/vehicle`` and ``/pointing``, written in batches
as the runner feeds them, plus the static scene once.

:func:`bench_logging` times the recorder alone on synthetic data; the ``logging_realtime_factor``
entry times whole runs of the ship scenario, logged and unlogged.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from workbench import AXES
from workbench.bench.harness import Context, Result, entry, median_time, with_target
from workbench.models.kinematics import line_of_sight_world


def synthetic_run(ticks: int, rate_hz: float = 1000.0) -> dict[str, np.ndarray]:
    """Made-up but plausible arrays of a run: ship-like vehicle motion and a tracking antenna."""
    time_ns = np.round(np.arange(ticks) * (1e9 / rate_hz)).astype(np.int64)
    t = time_ns * 1e-9
    rpy = np.stack([np.radians(25) * np.sin(2 * np.pi * t / 8), np.radians(15) * np.sin(2 * np.pi * t / 6 + 1),
                    np.radians(8) * np.sin(2 * np.pi * t / 15 + 2)], axis=1)
    q = np.stack([0.8 + 0.3 * np.sin(0.5 * t), 0.1 * np.sin(1.3 * t), 0.6 + 0.2 * np.cos(0.7 * t)], axis=1)
    los = np.broadcast_to(line_of_sight_world(np.radians(48.1), np.radians(11.6), 520.0, np.radians(19.2)),
                          (ticks, 3)).copy()
    return {"time_ns": time_ns, "q": q, "qd": np.gradient(q, axis=0) * rate_hz, "tau": 0.1 * np.sin(q),
            "rpy": rpy, "rate": np.gradient(rpy, axis=0) * rate_hz,
            "error": np.abs(np.sin(0.1 * t)) * 1e-3, "los": los}


def write_default(rec, run: dict[str, np.ndarray], batch: int = 5000) -> None:
    """Log ``run`` (from :func:`synthetic_run`) the way the runner's default logging does."""
    axes = {"q": list(AXES), "qd": list(AXES), "tau": list(AXES)}
    rec.write_static_geometry()
    n = run["time_ns"].shape[0]
    for a in range(0, n, batch):
        s = slice(a, a + batch)
        t = run["time_ns"][s]
        rec.write_frames(t, run["q"][s], run["rpy"][s], line_of_sight=run["los"][s])
        rec.write_signals("/joints", t, {"q": run["q"][s], "qd": run["qd"][s], "tau": run["tau"][s]}, axes)
        rec.write_signals("/vehicle", t, {"rpy": run["rpy"][s], "rate": run["rate"][s]},
                          {"rpy": ["roll", "pitch", "yaw"], "rate": ["roll", "pitch", "yaw"]})
        rec.write_signals("/pointing", t, {"error": run["error"][s], "error_deg": np.degrees(run["error"][s]),
                                           "los": run["los"][s]}, {"los": ["x", "y", "z"]})


def bench_logging(ticks: int = 60_000, rate_hz: float = 1000.0, batch: int = 5000) -> float:
    """Wall-clock seconds to log ``ticks`` ticks with default logging, file closed (excludes
    making the data; a short warm-up run first loads the compiled kernels and the writer).

    Parameters
    ----------
    ticks : int
        Number of plant ticks (60 000 = a 60 s run at 1 kHz).
    rate_hz : float
        Tick rate.
    batch : int
        Ticks per call, as the runner feeds the recorder.

    Returns
    -------
    float
    """
    from workbench.io.log.recorder import Recorder

    run = synthetic_run(ticks, rate_hz)
    with tempfile.TemporaryDirectory(prefix="wb-bench-log-") as d:
        with Recorder(Path(d) / "warm.mcap") as rec:
            write_default(rec, synthetic_run(10, rate_hz), batch)
        start = time.perf_counter()
        with Recorder(Path(d) / "bench.mcap") as rec:
            write_default(rec, run, batch)
        return time.perf_counter() - start


@entry("logging_realtime_factor", "60 s of ship_tracking at 1 kHz: default MCAP logging vs none")
def _bench_logging(ctx: Context) -> list[Result]:
    """Real-time factor of a logged run, with the same run unlogged as the baseline.

    The target's workload is the ship scenario's plant, vehicle and kinematics open loop (the
    standard topics: joints, vehicle, pointing, frames); the full closed loop, which adds a topic
    per sensor, estimator, tracker and controller, is reported beside it.
    """
    import tomllib

    from workbench.scenario import scenario_from_dict, shipped
    from workbench.sim import simulate

    data = tomllib.loads(shipped("ship_tracking").read_text())
    data["duration_s"] = 60.0
    open_loop = {k: v for k, v in data.items()
                 if k not in ("sensors", "estimator", "estimators", "tracking", "controller")}
    open_loop["antenna"] = dict(data["antenna"], start_on_target=True)
    reps = 2 if ctx.quick else 5
    results = []
    for label, d in (("", open_loop), ("closed_loop_", data)):
        scenario = scenario_from_dict(d, "ship_tracking")
        with tempfile.TemporaryDirectory(prefix="wb-bench-") as tmp:
            log = Path(tmp) / "run.mcap"
            logged = median_time(lambda: simulate(scenario, log, keep=False, overwrite=True),  # noqa: B023 - timed here
                                 reps)
            size = log.stat().st_size
        bare = median_time(lambda: simulate(scenario, None, keep=False), reps)  # noqa: B023 - timed here
        base = Result(f"{label}run_no_log_realtime_factor", 60.0 / bare, "x")
        res = Result(f"{label}logging_realtime_factor", 60.0 / logged, "x", base.name,
                     bare / logged)
        results += [base, with_target(res, ">=", 100.0) if not label else res,
                    Result(f"{label}log_size_mb_per_min", size / 1e6, "MB/min")]
    return results
