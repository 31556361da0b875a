"""The ``mahony`` kernel: Mahony, Hamel & Pflimlin (2008) explicit complementary filter.

A proportional gain ``kp`` on the accelerometer direction error and its integral (gain ``ki``)
as the gyro-bias estimate (:class:`~.params.MahonyParams`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

import workbench._numba_cache  # noqa: F401  (the one cache mechanism, before any @njit)
from estimators.attitude.quaternion import _normalise, _qexp, _qmul, _rotmat, _tilt_init


@njit(cache=True)
def _mahony_kernel(t, gyro, accel, p, q_out, b_out):
    n = t.shape[0]
    kp, ki = p[0], p[1]
    q = np.empty(4)
    _tilt_init(t, accel, p[2], q)
    R = np.empty((3, 3))
    bi0 = bi1 = bi2 = 0.0  # ki ∫ e dt; the bias estimate is its negative
    for k in range(n):
        dt = t[k] - t[k - 1] if k > 0 else 0.0
        if dt > 0.0:
            e0 = e1 = e2 = 0.0
            an = np.sqrt(accel[k, 0] ** 2 + accel[k, 1] ** 2 + accel[k, 2] ** 2)
            if an > 0.0 and np.isfinite(an):
                _rotmat(q, R)
                ax, ay, az = accel[k, 0] / an, accel[k, 1] / an, accel[k, 2] / an
                vx, vy, vz = R[2, 0], R[2, 1], R[2, 2]  # estimated "up" in the sensor frame
                e0 = ay * vz - az * vy  # e = â × v̂
                e1 = az * vx - ax * vz
                e2 = ax * vy - ay * vx
            bi0 += ki * e0 * dt
            bi1 += ki * e1 * dt
            bi2 += ki * e2 * dt
            d0, d1, d2, d3 = _qexp((gyro[k, 0] + bi0 + kp * e0) * dt,
                                   (gyro[k, 1] + bi1 + kp * e1) * dt,
                                   (gyro[k, 2] + bi2 + kp * e2) * dt)
            q[0], q[1], q[2], q[3] = _qmul(q[0], q[1], q[2], q[3], d0, d1, d2, d3)
            _normalise(q)
        for i in range(4):
            q_out[k, i] = q[i]
        b_out[k, 0], b_out[k, 1], b_out[k, 2] = -bi0, -bi1, -bi2
