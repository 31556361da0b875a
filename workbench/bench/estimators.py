"""Benchmark entry of the estimators: samples per second, against filterpy's pure-Python filter.

The per-axis filters (Kalman, complementary) are timed over a random-walk angle with rate
measurements, the attitude filters through :func:`estimators.attitude.bench_attitude` (and the
third-party reference VQF, its compiled core, on the same record, for scale); the baseline is
filterpy's ``KalmanFilter`` on the same per-axis model, one axis (interpreted).
"""

from __future__ import annotations

import numpy as np

from workbench.bench.harness import Context, Result, entry, median_time, with_target


@entry("estimators", "estimator throughput, with filterpy's pure-Python KalmanFilter as baseline")
def _bench_estimators(ctx: Context) -> list[Result]:
    """Samples/s of each estimator; per-axis filters count one sample per axis update."""
    from estimators.attitude import bench_attitude
    from estimators.axis import (
        complementary_gain,
        complementary_run,
        design_kalman,
        kalman_run,
        reference_filter,
    )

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
        results.append(with_target(Result(f"estimator_{name}_samples_per_s", rate_s, "samples/s",
                                          "filterpy_kalman_samples_per_s", rate_s / base),
                                   ">=", 1e6))
    for name, target in (("attitude-ekf", 2e6), ("mahony", None)):
        rate_s = bench_attitude(name, n=n)
        res = Result(f"estimator_{name}_samples_per_s", rate_s, "samples/s",
                     "filterpy_kalman_samples_per_s", rate_s / base)
        results.append(with_target(res, ">=", target) if target else res)
    # the third-party reference VQF (its C++ core) on the same synthetic record, for scale
    from estimators.attitude.api import synthetic_record
    from estimators.attitude.reference import vqf_attitude

    t, gyro, accel = synthetic_record(n)
    rate_s = n / median_time(lambda: vqf_attitude(t, gyro, accel), max(1, ctx.repeats // 3))
    results.append(Result("reference_vqf_samples_per_s", rate_s, "samples/s",
                          "filterpy_kalman_samples_per_s", rate_s / base))
    return results
