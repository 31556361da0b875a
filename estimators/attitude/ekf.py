"""The ``attitude-ekf`` kernel: a multiplicative (error-state) EKF over a whole record.

Nominal state: attitude ``q`` and gyro bias ``b`` (sensor frame). Error state (6): the attitude
error ``δθ`` in the world frame (``q_true = Exp(δθ) ⊗ q``) and ``δb``; ``P`` its covariance.
Each sample is, in order: predict with the gyro, detect rest, read the bias at rest, correct the
tilt with the accelerometer (realigned at rest, gated in motion), correct the heading with an
aid. Each of those is a compiled step of :mod:`.ekf_steps`, inlined into the kernel.
"""

from __future__ import annotations

import numpy as np
from numba import njit

import workbench._numba_cache  # noqa: F401  (the one cache mechanism, before any @njit)
from estimators.attitude.ekf_steps import (
    FL_SIZE,
    _accel_noise,
    _bias_at_rest,
    _bias_in_motion,
    _constants,
    _gate,
    _heading_update,
    _predict,
    _prime_bias,
    _realign_at_rest,
    _rest_time,
    _start,
    _tilt_innovation,
    _tilt_update,
)
from estimators.attitude.quaternion import _rotmat


@njit(cache=True, inline="always")
def _ekf_sample(q, b, P, R, M, MC, T1, PH, K, S, dx, glp, alp, fl, g0, g1, g2, a0, a1, a2, dt,
                elapsed, heading, g, rest_time, peak, gated_time, heading_aligned, c):
    """One sample of the filter, in place on its arrays: predict with the gyro ``(g0, g1, g2)``
    over ``dt``, detect rest, read the bias at rest, correct the tilt with the accelerometer
    ``(a0, a1, a2)``, correct the heading with ``heading`` (``nan``: none). ``elapsed``: time
    since the first sample. Returns the scalars it carries from sample to sample: the gravity,
    the rest time, the disturbance peak, the time gated and whether the heading is aligned.

    The one body of a sample, for the whole-record kernel (:func:`_ekf_kernel`) and the loop
    component (:mod:`estimators.attitude.loop`). The sample comes as scalars: inlined, a
    function with the record's arrays among its arguments made the kernel 10 % slower."""
    wx = g0 - b[0]
    wy = g1 - b[1]
    wz = g2 - b[2]
    if dt > 0.0:
        _predict(q, P, R, M, MC, T1, wx, wy, wz, dt, c)
    else:
        _rotmat(q, R)

    rest = False
    gain = 0.0  # of the rest detector's low-passes
    if c.use_rest and dt > 0.0:
        gain = 1.0 - np.exp(-dt / c.rest_tau)
        rest_time = _rest_time(g0, g1, g2, a0, a1, a2, b, P, glp, alp, dt, gain, g, rest_time, c)
        rest = rest_time >= c.rest_min
    if rest:
        g = _bias_at_rest(q, b, P, R, S, PH, K, dx, fl, alp, wx, wy, wz, dt, gain, g, c)

    an = np.sqrt(a0 ** 2 + a1 ** 2 + a2 ** 2)
    if dt > 0.0 and an > 0.2 * g and np.isfinite(an):
        lowpass = c.reject and c.lp_tau > 0.0 and not rest
        y0, y1, c_lp = _tilt_innovation(a0, a1, a2, elapsed, R, fl, dt, lowpass, c)
        rc, peak = _accel_noise(an, fl, g, dt, c_lp, rest, peak, c)
        r = rc / (dt * g * g)
        realign = False
        if c.reject and rest:
            realign = _realign_at_rest(q, b, P, R, dx, fl, alp, r, dt, c)
        elif c.reject:
            r, gated_time, peak = _gate(P, y0, y1, r, rc, c_lp, dt, g, gated_time, peak, c)
        if not realign:
            _tilt_update(q, b, P, PH, K, dx, fl, y0, y1, r, c.bias_max, c_lp < 1.0)
            if lowpass and elapsed >= c.lp_tau and c.bias_motion_tau > 0.0:
                _bias_in_motion(b, P, R, dx, fl, dt, c)
            else:
                _prime_bias(fl, R, b, dt, c)

    if np.isfinite(heading):
        heading_aligned = _heading_update(q, b, P, R, PH, K, dx, fl, heading, heading_aligned, c)
    return g, rest_time, peak, gated_time, heading_aligned


@njit(cache=True)
def _ekf_kernel(t, gyro, accel, heading, p, stride, q_out, P_out, b_out, cov_out):
    n = t.shape[0]
    c = _constants(p)
    have_heading = heading.shape[0] == n

    q = np.empty(4)
    b = np.zeros(3)
    P = np.zeros((6, 6))
    R = np.empty((3, 3))  # rotation matrix of q
    M = np.empty((3, 3))  # scratch of the prediction
    MC = np.empty((3, 3))
    T1 = np.empty((3, 3))
    PH = np.empty((6, 3))  # scratch of the updates: P Hᵀ, the gain, the innovation covariance
    K = np.empty((6, 3))
    S = np.empty((3, 3))
    dx = np.empty(6)  # the error-state correction
    glp = np.empty(3)  # rest detector low-passes (sensor frame)
    alp = np.empty(3)
    fl = np.zeros(FL_SIZE)  # world-frame low-passes: the specific force, the bias channels
    g = _start(t, gyro, accel, p, q, P, R, glp, alp, fl)
    rest_time = 0.0
    peak = 0.0
    gated_time = 0.0
    heading_aligned = False

    for k in range(n):
        dt = t[k] - t[k - 1] if k > 0 else 0.0
        h = heading[k] if have_heading else np.nan
        g, rest_time, peak, gated_time, heading_aligned = _ekf_sample(
            q, b, P, R, M, MC, T1, PH, K, S, dx, glp, alp, fl, gyro[k, 0], gyro[k, 1], gyro[k, 2],
            accel[k, 0], accel[k, 1], accel[k, 2], dt, t[k] - t[0], h, g, rest_time, peak,
            gated_time, heading_aligned, c)
        for i in range(4):
            q_out[k, i] = q[i]
        for i in range(6):
            P_out[k, i] = P[i, i]
        for i in range(3):
            b_out[k, i] = b[i]
        if stride > 0 and k % stride == 0:
            cov_out[k // stride] = P
