"""Per-axis estimators: a linear Kalman filter and a complementary filter on gyro + encoder.

Both estimate, for each of the three axes independently, the axis angle θ from an angle
measurement (encoder) and a rate measurement (gyro, with an unknown slowly drifting bias).

``kalman``
    state ``x = [θ, ω, b]`` (angle, rate, gyro bias); the rate is a random walk driven by white
    angular acceleration of PSD ``accel_psd`` and the bias a random walk; measurements
    ``z = [θ + v_θ, ω + b + v_ω]``. Designed with filterpy (``Q_discrete_white_noise`` for the
    angle/rate block, :func:`reference_filter` gives the filterpy ``KalmanFilter``); the run-time
    path :func:`kalman_run` is a compiled transcription of filterpy's ``predict``/``update``
    (Joseph-form covariance update), equal to it step by step (tested to 1e-9).
``complementary``
    ``θ̂ ← a·(θ̂ + (ω_m − b̂)·dt) + (1 − a)·θ_enc`` with ``a = τ/(τ + dt)``, ``τ = 1/(2π f_c)``:
    the gyro above the crossover frequency ``f_c``, the encoder below; the bias is tracked by a
    slow integrator of the angle residual (``bias_gain``, 0 disables it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)


@dataclass(frozen=True)
class KalmanDesign:
    """Discrete per-axis Kalman filter matrices (the same for the three axes, or per axis)."""

    F: np.ndarray  # (3, 3)
    Q: np.ndarray  # (3, 3)
    H: np.ndarray  # (2, 3)
    R: np.ndarray  # (2, 2)
    P0: np.ndarray  # (3, 3)


def design_kalman(dt: float, angle_noise: float, rate_noise: float, accel_psd: float,
                  bias_walk: float, initial_bias_std: float = 0.01,
                  initial_angle_std: float = 0.01) -> KalmanDesign:
    """Discretise the axis model at the filter step ``dt``.

    Parameters
    ----------
    angle_noise : float
        Angle measurement noise, standard deviation [rad] (encoder quantisation ≈ LSB/√12).
    rate_noise : float
        Rate measurement noise per sample, standard deviation [rad/s].
    accel_psd : float
        PSD of the white angular acceleration driving the rate [rad²/s³].
    bias_walk : float
        Gyro bias random walk [rad/s/√s].
    """
    F = np.array([[1.0, dt, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    Q = np.zeros((3, 3))
    # The discrete white-noise acceleration model (Bar-Shalom, piecewise-constant acceleration
    # over each step) of a white acceleration of PSD q: per-step variance σ² = q/T, so
    # Q = σ²·[[T⁴/4, T³/2], [T³/2, T²]] = q·[[T³/4, T²/2], [T²/2, T]] — filterpy's
    # Q_discrete_white_noise(var=q/T) (the tests compare; importing filterpy here would cost
    # half a second of scipy.stats at every start-up). Earlier the PSD itself was passed as σ²,
    # which made `accel_psd_deg2_s3` a PSD only at 1 kHz.
    var = accel_psd / dt
    Q[:2, :2] = np.array([[.25 * dt**4, .5 * dt**3], [.5 * dt**3, dt**2]]) * var
    Q[2, 2] = bias_walk**2 * dt
    H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    R = np.diag([angle_noise**2, rate_noise**2])
    P0 = np.diag([initial_angle_std**2, 1.0, initial_bias_std**2])
    return KalmanDesign(F, Q, H, R, P0)


def reference_filter(design: KalmanDesign, x0=None):
    """The readable reference path: filterpy's ``KalmanFilter`` with the same matrices."""
    from filterpy.kalman import KalmanFilter

    kf = KalmanFilter(dim_x=3, dim_z=2)
    kf.F, kf.Q, kf.H, kf.R = (m.copy() for m in (design.F, design.Q, design.H, design.R))
    kf.P = design.P0.copy()
    kf.x = np.zeros((3, 1)) if x0 is None else np.asarray(x0, dtype=float).reshape(3, 1)
    return kf


STEADY_TOL = 1e-14
"""Relative change of the covariance below which a step counts as converged (round-off level)."""
STEADY_STEPS = 50
"""Converged steps in a row after which the gain is frozen: the steady-state Kalman filter."""


@nb.njit(cache=True)
def kalman_covariance_flat(P, F, Q, H, R, K):
    """The data-independent half of :func:`kalman_step_flat`: ``P`` through predict + update in
    place, the gain ``K`` (3×2 row-major, 6) of this step into ``K``.

    Returns the largest change of an entry of ``P`` relative to the largest entry: once the
    Riccati recursion has converged (a change at round-off level), the gain is the steady-state
    gain and only :func:`kalman_state_flat` needs to run.
    """
    # predict
    a00 = F[0] * P[0] + F[1] * P[3] + F[2] * P[6]
    a01 = F[0] * P[1] + F[1] * P[4] + F[2] * P[7]
    a02 = F[0] * P[2] + F[1] * P[5] + F[2] * P[8]
    a10 = F[3] * P[0] + F[4] * P[3] + F[5] * P[6]
    a11 = F[3] * P[1] + F[4] * P[4] + F[5] * P[7]
    a12 = F[3] * P[2] + F[4] * P[5] + F[5] * P[8]
    a20 = F[6] * P[0] + F[7] * P[3] + F[8] * P[6]
    a21 = F[6] * P[1] + F[7] * P[4] + F[8] * P[7]
    a22 = F[6] * P[2] + F[7] * P[5] + F[8] * P[8]
    p00 = a00 * F[0] + a01 * F[1] + a02 * F[2] + Q[0]
    p01 = a00 * F[3] + a01 * F[4] + a02 * F[5] + Q[1]
    p02 = a00 * F[6] + a01 * F[7] + a02 * F[8] + Q[2]
    p10 = a10 * F[0] + a11 * F[1] + a12 * F[2] + Q[3]
    p11 = a10 * F[3] + a11 * F[4] + a12 * F[5] + Q[4]
    p12 = a10 * F[6] + a11 * F[7] + a12 * F[8] + Q[5]
    p20 = a20 * F[0] + a21 * F[1] + a22 * F[2] + Q[6]
    p21 = a20 * F[3] + a21 * F[4] + a22 * F[5] + Q[7]
    p22 = a20 * F[6] + a21 * F[7] + a22 * F[8] + Q[8]
    # update: PHT = P Hᵀ (3×2), S = H PHT + R (2×2)
    h00, h01, h02, h10, h11, h12 = H[0], H[1], H[2], H[3], H[4], H[5]
    c00 = p00 * h00 + p01 * h01 + p02 * h02
    c01 = p00 * h10 + p01 * h11 + p02 * h12
    c10 = p10 * h00 + p11 * h01 + p12 * h02
    c11 = p10 * h10 + p11 * h11 + p12 * h12
    c20 = p20 * h00 + p21 * h01 + p22 * h02
    c21 = p20 * h10 + p21 * h11 + p22 * h12
    s00 = h00 * c00 + h01 * c10 + h02 * c20 + R[0]
    s01 = h00 * c01 + h01 * c11 + h02 * c21 + R[1]
    s10 = h10 * c00 + h11 * c10 + h12 * c20 + R[2]
    s11 = h10 * c01 + h11 * c11 + h12 * c21 + R[3]
    det = s00 * s11 - s01 * s10
    i00, i01, i10, i11 = s11 / det, -s01 / det, -s10 / det, s00 / det
    k00, k01 = c00 * i00 + c01 * i10, c00 * i01 + c01 * i11
    k10, k11 = c10 * i00 + c11 * i10, c10 * i01 + c11 * i11
    k20, k21 = c20 * i00 + c21 * i10, c20 * i01 + c21 * i11
    K[0], K[1], K[2], K[3], K[4], K[5] = k00, k01, k10, k11, k20, k21
    # Joseph form with A = I − K H
    m00, m01, m02 = 1.0 - (k00 * h00 + k01 * h10), -(k00 * h01 + k01 * h11), -(k00 * h02 + k01 * h12)
    m10, m11, m12 = -(k10 * h00 + k11 * h10), 1.0 - (k10 * h01 + k11 * h11), -(k10 * h02 + k11 * h12)
    m20, m21, m22 = -(k20 * h00 + k21 * h10), -(k20 * h01 + k21 * h11), 1.0 - (k20 * h02 + k21 * h12)
    # B = A · Pp
    b00 = m00 * p00 + m01 * p10 + m02 * p20
    b01 = m00 * p01 + m01 * p11 + m02 * p21
    b02 = m00 * p02 + m01 * p12 + m02 * p22
    b10 = m10 * p00 + m11 * p10 + m12 * p20
    b11 = m10 * p01 + m11 * p11 + m12 * p21
    b12 = m10 * p02 + m11 * p12 + m12 * p22
    b20 = m20 * p00 + m21 * p10 + m22 * p20
    b21 = m20 * p01 + m21 * p11 + m22 * p21
    b22 = m20 * p02 + m21 * p12 + m22 * p22
    # K R
    r00, r01, r10, r11 = R[0], R[1], R[2], R[3]
    e00, e01 = k00 * r00 + k01 * r10, k00 * r01 + k01 * r11
    e10, e11 = k10 * r00 + k11 * r10, k10 * r01 + k11 * r11
    e20, e21 = k20 * r00 + k21 * r10, k20 * r01 + k21 * r11
    # P = B Aᵀ + (K R) Kᵀ
    n0 = b00 * m00 + b01 * m01 + b02 * m02 + e00 * k00 + e01 * k01
    n1 = b00 * m10 + b01 * m11 + b02 * m12 + e00 * k10 + e01 * k11
    n2 = b00 * m20 + b01 * m21 + b02 * m22 + e00 * k20 + e01 * k21
    n3 = b10 * m00 + b11 * m01 + b12 * m02 + e10 * k00 + e11 * k01
    n4 = b10 * m10 + b11 * m11 + b12 * m12 + e10 * k10 + e11 * k11
    n5 = b10 * m20 + b11 * m21 + b12 * m22 + e10 * k20 + e11 * k21
    n6 = b20 * m00 + b21 * m01 + b22 * m02 + e20 * k00 + e21 * k01
    n7 = b20 * m10 + b21 * m11 + b22 * m12 + e20 * k10 + e21 * k11
    n8 = b20 * m20 + b21 * m21 + b22 * m22 + e20 * k20 + e21 * k21
    scale = max(abs(n0), abs(n4), abs(n8))
    change = max(abs(n0 - P[0]), abs(n1 - P[1]), abs(n2 - P[2]), abs(n3 - P[3]), abs(n4 - P[4]),
                 abs(n5 - P[5]), abs(n6 - P[6]), abs(n7 - P[7]), abs(n8 - P[8]))
    P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8] = n0, n1, n2, n3, n4, n5, n6, n7, n8
    return change / scale


@nb.njit(cache=True, inline="always")
def kalman_state(x0, x1, x2, K, k, F, fo, H, ho, z0, z1):
    """The state half of the filter on scalars: ``x ← F x``, then ``x += K (z − H x)``.

    ``K``, ``F``, ``H`` are read at offsets ``k``, ``fo``, ``ho`` of their (parameter or state)
    vectors; returns the new ``x``. No views, no stores: the per-step caller keeps ``x`` where it
    wants it.
    """
    p0 = F[fo] * x0 + F[fo + 1] * x1 + F[fo + 2] * x2
    p1 = F[fo + 3] * x0 + F[fo + 4] * x1 + F[fo + 5] * x2
    p2 = F[fo + 6] * x0 + F[fo + 7] * x1 + F[fo + 8] * x2
    y0 = z0 - (H[ho] * p0 + H[ho + 1] * p1 + H[ho + 2] * p2)
    y1 = z1 - (H[ho + 3] * p0 + H[ho + 4] * p1 + H[ho + 5] * p2)
    return (p0 + K[k] * y0 + K[k + 1] * y1, p1 + K[k + 2] * y0 + K[k + 3] * y1,
            p2 + K[k + 4] * y0 + K[k + 5] * y1)


@nb.njit(cache=True)
def kalman_state_flat(x, K, F, H, z0, z1):
    """The state half of :func:`kalman_step_flat` in place: ``x ← F x``, ``x += K (z − H x)``."""
    x[0], x[1], x[2] = kalman_state(x[0], x[1], x[2], K, 0, F, 0, H, 0, z0, z1)


@nb.njit(cache=True)
def kalman_step_flat(x, P, F, Q, H, R, z0, z1):
    """:func:`kalman_step` on row-major flat matrices (``P``, ``F``, ``Q`` 9, ``H`` 6, ``R`` 4).

    For compiled callers that keep the matrices in a parameter vector: slices of it are views,
    where reshaping a slice to 2-D would copy it on every call.

    The same recursion as filterpy (``P = F P Fᵀ + Q``; ``K = P Hᵀ S⁻¹``; Joseph form
    ``P = (I − K H) P (I − K H)ᵀ + K R Kᵀ``) written out on scalars: no temporaries are allocated
    (allocation would cost more than the arithmetic), and the 2×2 ``S`` is inverted in closed form.
    """
    K = np.empty(6)
    kalman_covariance_flat(P, F, Q, H, R, K)
    kalman_state_flat(x, K, F, H, z0, z1)


@nb.njit(cache=True)
def kalman_step(x, P, F, Q, H, R, z0, z1):
    """One filterpy ``predict()`` + ``update(z)`` on ``x`` (3,) and ``P`` (3, 3), in place.

    The same recursion as filterpy (``P = F P Fᵀ + Q``; ``K = P Hᵀ S⁻¹``; Joseph form
    ``P = (I − K H) P (I − K H)ᵀ + K R Kᵀ``) written out on scalars (:func:`kalman_step_flat`):
    no temporaries are allocated, and the 2×2 ``S`` is inverted in closed form.
    """
    kalman_step_flat(x, P.reshape(9), F.reshape(9), Q.reshape(9), H.reshape(6), R.reshape(4),
                     z0, z1)


@nb.njit(cache=True)
def kalman_run(F, Q, H, R, P0, angle, rate, x_out, var_out):
    """Filter whole records: ``angle``/``rate`` (n, 3) → states (n, 3 axes, 3) and variances.

    The three axes share ``F, Q, H, R, P0``, so their covariance (and gain) sequence is one and the
    same: it is propagated once per step, and frozen once converged (:func:`kalman_covariance_flat`).
    """
    n = angle.shape[0]
    x = np.zeros((3, 3))
    for a in range(3):
        x[a, 0] = angle[0, a]
    P = P0.copy().reshape(9)
    K = np.empty(6)
    Ff, Qf, Hf, Rf = F.reshape(9), Q.reshape(9), H.reshape(6), R.reshape(4)
    steady = 0
    for k in range(n):
        if steady < STEADY_STEPS:
            steady = steady + 1 if kalman_covariance_flat(P, Ff, Qf, Hf, Rf, K) <= STEADY_TOL else 0
        for a in range(3):
            kalman_state_flat(x[a], K, Ff, Hf, angle[k, a], rate[k, a])
            for j in range(3):
                x_out[k, a, j] = x[a, j]
                var_out[k, a, j] = P[4 * j]


@nb.njit(cache=True, inline="always")
def complementary_step(theta, bias, z_angle, z_rate, a, dt, bias_gain):
    """One complementary-filter step; returns the new ``(theta, bias)``."""
    pred = theta + (z_rate - bias) * dt
    theta_new = a * pred + (1.0 - a) * z_angle
    bias_new = bias - bias_gain * (z_angle - pred) * dt
    return theta_new, bias_new


@nb.njit(cache=True)
def complementary_run(angle, rate, a, dt, bias_gain, out):
    """Complementary filter over whole records: ``out[k, axis] = (θ, rate − bias, bias)``."""
    for ax in range(3):
        theta, bias = angle[0, ax], 0.0
        for k in range(angle.shape[0]):
            theta, bias = complementary_step(theta, bias, angle[k, ax], rate[k, ax], a, dt,
                                             bias_gain)
            out[k, ax, 0] = theta
            out[k, ax, 1] = rate[k, ax] - bias
            out[k, ax, 2] = bias


def complementary_gain(crossover_hz: float, dt: float) -> float:
    """Blend factor ``a = τ/(τ + dt)`` for the crossover frequency ``f_c`` (τ = 1/(2π f_c))."""
    tau = 1.0 / (2.0 * np.pi * crossover_hz)
    return tau / (tau + dt)
