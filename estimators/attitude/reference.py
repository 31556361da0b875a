"""Third-party reference attitude estimators: VQF and Madgwick, run as their authors ship them.

They are not ours and not in the compiled loop: each one runs once over a whole recording, in its
own package, outside the workbench's numba kernels and closed loop. They are here so every
comparison (``workbench replay``, ``workbench compare-estimators``) shows the state of the art
beside our estimators on identical samples.

``vqf`` (reference)
    VQF 2.1 (D. Laidig, T. Seel, "VQF: Highly Accurate IMU Orientation Estimation with Bias
    Estimation and Magnetic Disturbance Rejection", Information Fusion 91, 2023), the ``vqf``
    package (MIT licence), its causal real-time filter ``VQF(Ts).updateBatch`` at its default
    parameters, gyroscope + accelerometer: the 6D output ``quat6D``. Causal like ours (the
    package's ``offlineVQF`` looks at future samples; not used).
``madgwick`` (reference)
    Madgwick's gradient-descent filter (S. Madgwick, 2010/2011), ``ahrs.filters.Madgwick`` of the
    ``ahrs`` package (MIT licence), IMU mode (gyro + accel), gain β = 0.033 — the figure BROAD's
    tables use.

Both need a constant sample rate: they are given the median sample period of the record.
Quaternions come back like ours: sensor-to-world (z up), scalar first, ``w ≥ 0``.
"""

from __future__ import annotations

import numpy as np

from workbench.errors import WorkbenchError

MADGWICK_GAIN = 0.033
"""Madgwick's β for the reference (BROAD's figures)."""

REFERENCES = {
    "vqf": "VQF 2.1 (the vqf package, real-time filter, default parameters, 6D)",
    "madgwick": f"Madgwick (the ahrs package, IMU mode, gain {MADGWICK_GAIN})",
}
"""The third-party reference estimators by name, with what each one is."""


def is_reference(name: str) -> bool:
    """Whether ``name`` is a third-party reference estimator (not one of ours)."""
    return name in REFERENCES


def _period(t) -> float:
    t = np.asarray(t, float)
    if t.size < 2:
        return 0.01
    return float(np.median(np.diff(t)))


def _canonical(q) -> np.ndarray:
    q = np.ascontiguousarray(q, dtype=np.float64)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(q[:, :1] < 0.0, -q, q)


def vqf_attitude(t, gyro, accel) -> np.ndarray:
    """VQF's 6D attitude over a record, (n, 4) sensor-to-world, scalar first."""
    from vqf import VQF  # type: ignore[import-untyped]

    gyro = np.ascontiguousarray(gyro, dtype=np.float64)
    accel = np.ascontiguousarray(accel, dtype=np.float64)
    out = VQF(_period(t)).updateBatch(gyro, accel)
    return _canonical(out["quat6D"])


def madgwick_attitude(t, gyro, accel, gain: float = MADGWICK_GAIN) -> np.ndarray:
    """Madgwick's attitude (IMU mode) over a record, (n, 4) sensor-to-world, scalar first."""
    from ahrs.filters import Madgwick  # type: ignore[import-untyped]

    gyro = np.ascontiguousarray(gyro, dtype=np.float64)
    accel = np.ascontiguousarray(accel, dtype=np.float64)
    f = Madgwick(gyr=gyro, acc=accel, frequency=1.0 / _period(t), gain=gain)
    return _canonical(f.Q)


_RUNS = {"vqf": vqf_attitude, "madgwick": madgwick_attitude}


def run_reference(name: str, t, gyro, accel) -> np.ndarray:
    """The attitudes (n, 4) of reference estimator ``name`` over a record."""
    try:
        run = _RUNS[name]
    except KeyError:
        raise WorkbenchError(f"unknown reference estimator {name!r} "
                             f"(known: {', '.join(REFERENCES)})") from None
    return run(t, gyro, accel)


def run_named(name: str, t, gyro, accel, params=None) -> tuple[np.ndarray, float]:
    """Attitudes (n, 4) of estimator ``name`` — ours (:func:`~.api.run_attitude`, ``params``
    its overrides, warmed up first: its compiled kernel loaded from the cache) or a reference
    (at its defaults, ``params`` not applied) — and the seconds the run over the record took."""
    import time

    from estimators.attitude.api import run_attitude

    if is_reference(name):
        t0 = time.perf_counter()
        q = run_reference(name, t, gyro, accel)
        return q, time.perf_counter() - t0
    run_attitude(name, t[:200], gyro[:200], accel[:200], params)
    t0 = time.perf_counter()
    q, _ = run_attitude(name, t, gyro, accel, params)
    return q, time.perf_counter() - t0
