"""Compiled quaternion helpers (scalar-first Hamilton, sensor-to-world) and the initial tilt.

:func:`tilt_quaternion` is the attitude both estimators start from: the gravity direction of the
first accelerometer samples, heading (ZYX yaw) 0.
"""

from __future__ import annotations

import numpy as np
from numba import njit

import workbench._numba_cache  # noqa: F401  (the one cache mechanism, before any @njit)
from workbench.models.angles import atan2_fast

SERIES_ANGLE = 1e-2
"""Below this rotation angle [rad] :func:`_qexp` uses its series."""


@njit(cache=True, inline="always")
def _qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True, inline="always")
def _qexp(x, y, z):
    """Unit quaternion of the rotation vector (x, y, z).

    Below :data:`SERIES_ANGLE` (a gyro step's rotation is ~10⁻⁴ rad) by the Taylor series of
    ``cos(θ/2)`` and ``sin(θ/2)/θ`` to ``θ⁶``: the first term left out is below 10⁻²³, so the
    result is the sine's and cosine's to rounding, for a few multiplications instead of a square
    root, a sine and a cosine."""
    a2 = x * x + y * y + z * z
    if a2 < SERIES_ANGLE * SERIES_ANGLE:
        h2 = 0.25 * a2
        c = 1.0 - h2 * (0.5 - h2 * (1.0 / 24.0 - h2 * (1.0 / 720.0)))
        s = 0.5 * (1.0 - h2 * (1.0 / 6.0 - h2 * (1.0 / 120.0 - h2 * (1.0 / 5040.0))))
        return c, s * x, s * y, s * z
    a = np.sqrt(a2)
    s = np.sin(0.5 * a) / a
    return np.cos(0.5 * a), s * x, s * y, s * z


@njit(cache=True)
def _rotmat(q, R):
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def _normalise(q):
    n = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    sign = 1.0 if q[0] >= 0 else -1.0
    for i in range(4):
        q[i] *= sign / n


@njit(cache=True, inline="always")
def _tilt_angles(t, accel, init_time):
    """(roll, pitch) of the mean of the first ``init_time`` seconds of specific force (the same
    window :func:`_tilt_init` starts from)."""
    ax = ay = az = 0.0
    for k in range(accel.shape[0]):
        if k > 0 and t[k] - t[0] > init_time:
            break
        ax += accel[k, 0]
        ay += accel[k, 1]
        az += accel[k, 2]
    return np.arctan2(ay, az), np.arctan2(-ax, np.sqrt(ay * ay + az * az))


@njit(cache=True)
def _tilt_init(t, accel, init_time, q):
    """Tilt of the mean of the first ``init_time`` seconds of specific force, ZYX yaw 0."""
    roll, pitch = _tilt_angles(t, accel, init_time)
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    q[0], q[1], q[2], q[3] = cp * cr, cp * sr, sp * cr, -sp * sr  # Ry(pitch) ⊗ Rx(roll)
    _normalise(q)


def tilt_quaternion(accel) -> np.ndarray:
    """Attitudes (n, 4) with the gravity direction of specific force ``accel`` (n, 3), yaw 0."""
    accel = np.atleast_2d(np.asarray(accel, float))
    out = np.empty((len(accel), 4))
    q = np.empty(4)
    for i, a in enumerate(accel):
        _tilt_init(np.zeros(1), np.ascontiguousarray(a[None, :]), 0.0, q)
        out[i] = q
    return out


@njit(cache=True, inline="always")
def _euler(w, x, y, z):
    """ZYX (roll, pitch, yaw) of the unit quaternion ``(w, x, y, z)``: ``R = Rz(yaw)·Ry(pitch)·
    Rx(roll)``, yaw in (−π, π]."""
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    r10 = 2.0 * (x * y + w * z)
    r00 = 1.0 - 2.0 * (y * y + z * z)
    pitch = np.arcsin(min(1.0, max(-1.0, -r20)))
    yaw = atan2_fast(r10, r00)
    if yaw == -np.pi:
        yaw = np.pi
    return atan2_fast(r21, r22), pitch, yaw


@njit(cache=True, inline="always")
def _quat_of_euler(roll, pitch, yaw):
    """The unit quaternion (w ≥ 0) of ``Rz(yaw)·Ry(pitch)·Rx(roll)``."""
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    w = cy * cp * cr + sy * sp * sr
    x = cy * cp * sr - sy * sp * cr
    y = cy * sp * cr + sy * cp * sr
    z = sy * cp * cr - cy * sp * sr
    if w < 0.0:
        return -w, -x, -y, -z
    return w, x, y, z
