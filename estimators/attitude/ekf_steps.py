"""The steps of one ``attitude-ekf`` sample, compiled and inlined into the kernel (:mod:`.ekf`).

A step works in place on the filter's arrays — attitude ``q``, bias ``b``, covariance ``P`` (6×6:
world-frame attitude error, bias error), ``R`` the rotation matrix of ``q``, the low-passes and
scratch matrices — and returns the scalars it changes. What the steps read of the parameters
is :class:`Constants`, derived once per record from :meth:`~.params.EkfParams.array`
(:func:`_constants`; a tuple of values, not an array the loop would have to read again and again).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

import workbench._numba_cache  # noqa: F401  (the one cache mechanism, before any @njit)
from estimators.attitude.params import (
    _ACCEL_DIST_HOLD,
    _ACCEL_DIST_TAU,
    _ACCEL_LP_TAU,
    _ACCEL_MOTION,
    _ACCEL_NOISE,
    _ACCEL_RAW_WEIGHT,
    _BIAS_MOTION_TAU,
    _GATE_CHI2,
    _GRAVITY,
    _GYRO_BIAS_INIT,
    _GYRO_BIAS_MAX,
    _GYRO_BIAS_RW,
    _GYRO_NOISE,
    _GYRO_SCALE_ERROR,
    _GYRO_SCALE_TAU,
    _HEADING_NOISE,
    _HEADING_TILT,
    _INIT_HEADING_STD,
    _INIT_TILT_STD,
    _INIT_TIME,
    _RECOVER_TIME,
    _REJECT,
    _REST,
    _REST_ACCEL_TH,
    _REST_GYRO_TH,
    _REST_LP_TAU,
    _REST_MIN_TIME,
    _REST_NORM_TH,
    _REST_RATE_FLOOR,
)
from estimators.attitude.quaternion import _normalise, _qexp, _qmul, _rotmat, _tilt_init
from workbench.models.angles import wrap

Constants = namedtuple("Constants", [
    "sg2",  # gyro white noise density² [rad²/s]
    "sb2",  # gyro bias random walk² [rad²/s³]
    "eps2_tau",  # scale-factor error² × its correlation time [s]
    "bias_max",  # the bias estimate's clip [rad/s]
    "sa2",  # accelerometer white noise density² [m²/s³]
    "lp_tau",  # low-pass of the world-frame specific force in motion [s] (0: none)
    "motion2",  # non-gravity acceleration always allowed for in motion, variance [m²/s⁴]
    "dist_tau",  # correlation time of non-gravity accelerations [s]
    "hold",  # decay time of the disturbance peak [s]
    "raw_weight",  # share of the raw | |a| − g | counted when low-passing
    "gate",  # χ² gate of the tilt innovation
    "recover_time",  # gated this long: the filter is off, not disturbed [s]
    "th_g2",  # rest: gyro deviation² below [rad²/s²]
    "th_a2",  # rest: accelerometer deviation² below [m²/s⁴]
    "th_norm",  # rest: | |a| − g | of the low-passed accelerometer below [m/s²]
    "rest_min",  # rest: for this long [s]
    "rest_tau",  # the rest detector's low-passes [s]
    "rate_floor2",  # rest: floor² of the bias-corrected rate threshold [rad²/s²]
    "head_r",  # aiding heading noise² [rad²]
    "g_nom",  # nominal gravity [m/s²]
    "reject",  # disturbance handling on
    "use_rest",  # rest detection on
    "heading_tilt",  # an aiding heading corrects the tilt too
    "bias_motion_tau",  # integral time constant of the bias in motion [s] (0: off)
])
"""What the steps read of the parameters, derived once per record (:func:`_constants`)."""


@njit(cache=True, inline="always")
def _constants(p):
    return Constants(p[_GYRO_NOISE] ** 2, p[_GYRO_BIAS_RW] ** 2,
                     p[_GYRO_SCALE_ERROR] ** 2 * p[_GYRO_SCALE_TAU], p[_GYRO_BIAS_MAX],
                     p[_ACCEL_NOISE] ** 2, p[_ACCEL_LP_TAU], p[_ACCEL_MOTION] ** 2,
                     p[_ACCEL_DIST_TAU], p[_ACCEL_DIST_HOLD], p[_ACCEL_RAW_WEIGHT], p[_GATE_CHI2],
                     p[_RECOVER_TIME], p[_REST_GYRO_TH] ** 2, p[_REST_ACCEL_TH] ** 2,
                     p[_REST_NORM_TH], p[_REST_MIN_TIME], p[_REST_LP_TAU], p[_REST_RATE_FLOOR] ** 2,
                     p[_HEADING_NOISE] ** 2, p[_GRAVITY], p[_REJECT] != 0.0, p[_REST] != 0.0,
                     p[_HEADING_TILT] != 0.0, p[_BIAS_MOTION_TAU])


@njit(cache=True, inline="always")
def _start(t, gyro, accel, p, q, P, R, glp, alp, fl):
    """The first state: the tilt of the first ``init_time`` of specific force, heading 0, the
    bias 0 with its prior; the low-passes primed with sample 0. Returns the gravity as this
    accelerometer sees it (scale error): from the first samples, kept within ±2 % of nominal
    (refined at rest, :func:`_bias_at_rest`)."""
    _tilt_init(t, accel, p[_INIT_TIME], q)
    P[0, 0] = P[1, 1] = p[_INIT_TILT_STD] ** 2
    P[2, 2] = p[_INIT_HEADING_STD] ** 2
    for i in range(3, 6):
        P[i, i] = p[_GYRO_BIAS_INIT] ** 2
    _rotmat(q, R)
    for i in range(3):
        glp[i] = gyro[0, i]
        alp[i] = accel[0, i]
        fl[i] = R[i, 0] * accel[0, 0] + R[i, 1] * accel[0, 1] + R[i, 2] * accel[0, 2]
    g_nom = p[_GRAVITY]
    g = 0.0
    count = 0
    for k in range(t.shape[0]):
        if k > 0 and t[k] - t[0] > p[_INIT_TIME]:
            break
        g += np.sqrt(accel[k, 0] ** 2 + accel[k, 1] ** 2 + accel[k, 2] ** 2)
        count += 1
    return min(max(g / count, 0.98 * g_nom), 1.02 * g_nom)


@njit(cache=True, inline="always")
def _predict(q, P, R, M, MC, T1, wx, wy, wz, dt, c):
    """q ← q ⊗ Exp(ω dt); P ← F P Fᵀ + Q, F = [[I, −R dt], [0, I]] (``R`` updated to the new q)."""
    sg2, sb2 = c.sg2, c.sb2
    d0, d1, d2, d3 = _qexp(wx * dt, wy * dt, wz * dt)
    q[0], q[1], q[2], q[3] = _qmul(q[0], q[1], q[2], q[3], d0, d1, d2, d3)
    _normalise(q)
    _rotmat(q, R)
    for i in range(3):
        for j in range(3):
            M[i, j] = R[i, j] * dt
    for i in range(3):
        for j in range(3):
            s1 = 0.0
            s2 = 0.0
            for m in range(3):
                s1 += M[i, m] * P[j, 3 + m]
                s2 += M[i, m] * P[3 + m, 3 + j]
            T1[i, j] = s1  # M Bᵀ
            MC[i, j] = s2  # M C
    w2 = wx * wx + wy * wy + wz * wz
    # white noise + scale-factor allowance; the bias walk's integral and cross term
    q_th = (sg2 + c.eps2_tau * w2) * dt + sb2 * dt * dt * dt / 3.0
    for i in range(3):
        for j in range(i, 3):
            s = 0.0
            for m in range(3):
                s += MC[i, m] * M[j, m]
            a_ij = P[i, j] - T1[i, j] - T1[j, i] + s
            if i == j:
                a_ij += q_th
            P[i, j] = a_ij
            P[j, i] = a_ij
    for i in range(3):
        for j in range(3):
            P[i, 3 + j] -= MC[i, j] + R[i, j] * sb2 * dt * dt * 0.5
            P[3 + j, i] = P[i, 3 + j]
        P[3 + i, 3 + i] += sb2 * dt
    if P[2, 2] > np.pi * np.pi:
        # heading unknown anyway: cap its variance (a congruence, P stays positive)
        sc = np.pi / np.sqrt(P[2, 2])
        for i in range(6):
            P[2, i] *= sc
            P[i, 2] *= sc


@njit(cache=True, inline="always")
def _rest_time(g0, g1, g2, a0, a1, a2, b, P, glp, alp, dt, gain, g, rest_time, c):
    """How long the sensor has been at rest after the sample ``(g0, g1, g2)``, ``(a0, a1, a2)``
    (0: it moves). Rest: gyro and accelerometer close to their low-passes (updated here with
    ``gain``), the low-passed accelerometer norm ≈ g and the bias-corrected rate small."""
    glp[0] += gain * (g0 - glp[0])
    alp[0] += gain * (a0 - alp[0])
    dg = (g0 - glp[0]) ** 2
    da = (a0 - alp[0]) ** 2
    rate = (glp[0] - b[0]) ** 2
    glp[1] += gain * (g1 - glp[1])
    alp[1] += gain * (a1 - alp[1])
    dg += (g1 - glp[1]) ** 2
    da += (a1 - alp[1]) ** 2
    rate += (glp[1] - b[1]) ** 2
    glp[2] += gain * (g2 - glp[2])
    alp[2] += gain * (a2 - alp[2])
    dg += (g2 - glp[2]) ** 2
    da += (a2 - alp[2]) ** 2
    rate += (glp[2] - b[2]) ** 2
    th_g2 = c.th_g2
    # the bias-corrected rate must be small against what is known of the bias (χ², 3 dof,
    # 99.9 %), so the slow start of a motion is not learnt as bias; no test while the bias is
    # unknown to within the deviation threshold
    th_r2 = max(c.rate_floor2, 16.0 * max(P[3, 3], P[4, 4], P[5, 5]))
    norm_dev = abs(np.sqrt(alp[0] ** 2 + alp[1] ** 2 + alp[2] ** 2) - g)
    # the raw (low-passed) rate itself within what a bias can be: a steady turn (a level yaw
    # turn looks steady to every other test) is motion, not a bias to learn
    lp_max = max(abs(glp[0]), abs(glp[1]), abs(glp[2]))
    if (dg < th_g2 and da < c.th_a2 and (rate < th_r2 or th_r2 >= th_g2)
            and norm_dev < c.th_norm and lp_max < c.bias_max):
        return rest_time + dt
    return 0.0


@njit(cache=True, inline="always")
def _bias_at_rest(q, b, P, R, S, PH, K, dx, fl, alp, wx, wy, wz, dt, gain, g, c):
    """At rest the gyro reads its bias: z = ω_m, H = [0 I], per-sample noise σg²/dt (all three
    axes, the vertical one included). Returns the gravity refined from the accelerometer."""
    rb = c.sg2 / dt
    for i in range(3):
        for j in range(3):
            S[i, j] = P[3 + i, 3 + j] + (rb if i == j else 0.0)
    _inv3(S)
    for i in range(6):
        for j in range(3):
            PH[i, j] = P[i, 3 + j]
    for i in range(6):
        for j in range(3):
            K[i, j] = PH[i, 0] * S[0, j] + PH[i, 1] * S[1, j] + PH[i, 2] * S[2, j]
        dx[i] = K[i, 0] * wx + K[i, 1] * wy + K[i, 2] * wz
    _update_cov(P, K, PH, 3)
    _inject(q, b, dx, c.bias_max, fl)
    _rotmat(q, R)
    g += gain * 0.1 * (np.sqrt(alp[0] ** 2 + alp[1] ** 2 + alp[2] ** 2) - g)
    return min(max(g, 0.98 * c.g_nom), 1.02 * c.g_nom)


FL_FORCE = 9
"""``fl[0:9]``: the low-passed world-frame force (output, two states); then :data:`FL_BIAS`."""
FL_BIAS = 24
"""``fl[9:33]``: eight more channels of the same low-pass (output, two states each) for the bias
in motion: the world-horizontal rows of ``R`` (6) and of ``R·b`` (2)."""
FL_COEF = FL_FORCE + FL_BIAS
"""``fl[33:37]``: the step and the coefficients of the low-pass at it (:func:`_coeffs`)."""
FL_SIZE = FL_COEF + 4
@njit(cache=True, inline="always")
def _butter2(tau, dt):
    """Coefficients ``(b0, a1, a2)`` of the second-order Butterworth low-pass of time constant
    ``tau`` (cut-off ``√2/(2πτ)``, the convention of VQF) at step ``dt``, bilinear transform;
    ``b1 = 2·b0``, ``b2 = b0``. Its noise bandwidth is that of a first-order low-pass of the same
    ``τ`` (``1/(4τ)``), so the noise left after it is the same ``density²/(2τ)``."""
    fc = np.sqrt(2.0) / (2.0 * np.pi * tau)
    cc = np.tan(np.pi * min(fc * dt, 0.49))
    d = cc * cc + np.sqrt(2.0) * cc + 1.0
    b0 = cc * cc / d
    return b0, 2.0 * (cc * cc - 1.0) / d, (1.0 - np.sqrt(2.0) * cc + cc * cc) / d


@njit(cache=True, inline="always")
def _coeffs(fl, dt, c):
    """:func:`_butter2` for ``accel_lp_tau`` at ``dt``, kept in ``fl[FL_COEF:FL_COEF + 4]``
    (``dt, b0, a1, a2``) and recomputed only when the step changes."""
    o = FL_COEF
    if fl[o] != dt:
        fl[o] = dt
        fl[o + 1], fl[o + 2], fl[o + 3] = _butter2(c.lp_tau, dt)
    return fl[o + 1], fl[o + 2], fl[o + 3]


@njit(cache=True, inline="always")
def _prime(fl, b0, a2):
    """The low-pass's inner states ``fl[3:9]`` at the steady state of its output ``fl[0:3]``
    (it restarts from there: no memory of what came before): for a constant input ``v`` the
    transposed direct form holds ``s1 = v·(1 − b0)``, ``s2 = v·(b0 − a2)``."""
    for i in range(3):
        fl[3 + i] = fl[i] * (1.0 - b0)
        fl[6 + i] = fl[i] * (b0 - a2)


@njit(cache=True, inline="always")
def _tilt_innovation(a0, a1, a2, elapsed, R, fl, dt, lowpass, c):
    """The direction of the world-frame specific force as a tilt error ``(y0, y1)`` ≈ (−δθy,
    +δθx), and the low-pass gain it went through (1: none; ``lowpass`` in motion). ``elapsed``:
    the time since the first sample, ``t[k] − t[0]``.

    In motion the force is low-passed in the world frame by a second-order Butterworth filter
    (``fl[0:3]`` its output, ``fl[3:9]`` its two states, transposed direct form; they are
    linear in the force, so the correction steps rotate all three with the attitude and the
    frames never mix): −40 dB/decade on the
    accelerations of a motion, which average out, against −20 for a first-order filter of the
    same noise bandwidth. Until the filter has filled (``elapsed < τ``) it is a running mean
    (no memory of the initial guess); out of motion it follows the raw force."""
    c_lp = 1.0
    if lowpass:
        c_lp = 1.0 - np.exp(-dt / c.lp_tau)
        if elapsed < c.lp_tau:
            c_mean = dt / (elapsed + dt)
            for i in range(3):
                fi = R[i, 0] * a0 + R[i, 1] * a1 + R[i, 2] * a2
                fl[i] += c_mean * (fi - fl[i])
            b0, _, a2c = _coeffs(fl, dt, c)
            _prime(fl, b0, a2c)
            c_lp = max(c_lp, c_mean)
        else:
            b0, a1c, a2c = _coeffs(fl, dt, c)
            # y = b0·x + s1;  s1 ← 2·b0·x − a1·y + s2;  s2 ← b0·x − a2·y
            for i in range(3):
                fi = R[i, 0] * a0 + R[i, 1] * a1 + R[i, 2] * a2
                y = b0 * fi + fl[3 + i]
                fl[3 + i] = 2.0 * b0 * fi - a1c * y + fl[6 + i]
                fl[6 + i] = b0 * fi - a2c * y
                fl[i] = y
    else:
        for i in range(3):
            fl[i] = R[i, 0] * a0 + R[i, 1] * a1 + R[i, 2] * a2
        if c.lp_tau > 0.0:
            b0, _, a2c = _coeffs(fl, dt, c)
            _prime(fl, b0, a2c)
    fn = np.sqrt(fl[0] * fl[0] + fl[1] * fl[1] + fl[2] * fl[2])
    v0, v1, v2 = fl[0] / fn, fl[1] / fn, fl[2] / fn
    vxy = np.sqrt(v0 * v0 + v1 * v1)
    scale = np.arctan2(vxy, v2) / vxy if vxy > 1e-12 else 1.0  # exact tilt angle
    return v0 * scale, v1 * scale, c_lp


@njit(cache=True, inline="always")
def _accel_noise(an, fl, g, dt, c_lp, rest, peak, c):
    """The accelerometer's continuous-time noise density [m²/s³] and the disturbance peak.

    In motion (``reject_disturbances``) the noise grows with a decaying peak of the non-gravity
    acceleration: the vertical part of the low-passed force, plus a share of the raw
    ``| |a| − g |``."""
    sa2 = c.sa2
    rc = sa2
    if c.reject:
        excess = abs(an - g) - 3.0 * np.sqrt(sa2 / dt)
        if c_lp < 1.0:
            excess = max(c.raw_weight * excess,
                         abs(fl[2] - g) - 3.0 * np.sqrt(sa2 / (2.0 * c.lp_tau)))
        # the peak decays as the low-pass forgets (in motion), at least over ``hold``
        hold = max(c.hold, c.lp_tau) if c_lp < 1.0 else c.hold
        peak = max(max(excess, 0.0), peak * np.exp(-dt / hold))
        if not rest:
            rc += 2.0 * c.dist_tau * (c.motion2 + peak * peak)
    return rc, peak


BIAS_MOTION_STD = 0.05 * np.pi / 180.0
"""The 1σ the bias in motion settles to [rad/s] (0.05°/s; VQF states 0.1°/s, biasSigmaMotion): what the
corrections of a low-passed accelerometer tell of it."""


@njit(cache=True, inline="always")
def _lp_step(fl, o, x, b0, a1, a2):
    """One step of the low-pass on channel ``fl[o:o + 3]`` (output, two states), input ``x``."""
    y = b0 * x + fl[o + 1]
    fl[o + 1] = 2.0 * b0 * x - a1 * y + fl[o + 2]
    fl[o + 2] = b0 * x - a2 * y
    fl[o] = y


@njit(cache=True, inline="always")
def _bias_inputs(R, b):
    """The inputs of the bias channels: ``R[0, :]``, ``R[1, :]``, ``(R·b)_x``, ``(R·b)_y``."""
    return (R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2],
            R[0, 0] * b[0] + R[0, 1] * b[1] + R[0, 2] * b[2],
            R[1, 0] * b[0] + R[1, 1] * b[1] + R[1, 2] * b[2])


@njit(cache=True, inline="always")
def _prime_bias(fl, R, b, dt, c):
    """Out of motion (or while the force's low-pass fills) the bias channels follow their
    inputs, at their steady state."""
    if c.lp_tau > 0.0 and c.bias_motion_tau > 0.0:
        b0, _, a2c = _coeffs(fl, dt, c)
        x = _bias_inputs(R, b)
        for k in range(8):
            o = FL_FORCE + 3 * k
            fl[o] = x[k]
            fl[o + 1] = x[k] * (1.0 - b0)
            fl[o + 2] = x[k] * (b0 - a2c)


@njit(cache=True, inline="always")
def _bias_in_motion(b, P, R, dx, fl, dt, c):
    """The gyro bias in motion, from the attitude corrections of the low-passed force (which
    leave the bias alone, :func:`_tilt_update`) — the measurement model of VQF's motion bias
    estimation (Laidig & Seel 2023), our own derivation and code:

    a bias error ``δb = b − b̂`` drifts the attitude by ``−R·δb·dt`` per sample; the corrections
    ``δθ`` undo that drift as the low-pass lets it through, ``δθ/dt ≈ −LP(R)·b + LP(R·b̂)`` on
    the world-horizontal axes (gravity does not see the vertical one). So
    ``m = −δθ/dt + LP(R·b̂)`` measures ``LP(R)·b`` — the same low-pass on ``R`` and ``R·b̂``
    as on the force, so the filter's lag is in the model, and ``m`` does not depend on ``b̂``:
    the loop through it cannot ring. ``b̂`` follows by least-mean-squares steps of time
    constant ``bias_motion_tau``, clipped to ``gyro_bias_max``."""
    b0, a1c, a2c = _coeffs(fl, dt, c)
    o = FL_FORCE
    _lp_step(fl, o, R[0, 0], b0, a1c, a2c)
    _lp_step(fl, o + 3, R[0, 1], b0, a1c, a2c)
    _lp_step(fl, o + 6, R[0, 2], b0, a1c, a2c)
    _lp_step(fl, o + 9, R[1, 0], b0, a1c, a2c)
    _lp_step(fl, o + 12, R[1, 1], b0, a1c, a2c)
    _lp_step(fl, o + 15, R[1, 2], b0, a1c, a2c)
    _lp_step(fl, o + 18, R[0, 0] * b[0] + R[0, 1] * b[1] + R[0, 2] * b[2], b0, a1c, a2c)
    _lp_step(fl, o + 21, R[1, 0] * b[0] + R[1, 1] * b[1] + R[1, 2] * b[2], b0, a1c, a2c)
    mu = dt / c.bias_motion_tau
    # LP(R)[i, :] at fl[FL_FORCE + 9i + 3j], LP(R·b̂)_i at fl[FL_FORCE + 18 + 3i]
    e0 = (-dx[0] / dt + fl[o + 18]
          - (fl[o] * b[0] + fl[o + 3] * b[1] + fl[o + 6] * b[2]))
    e1 = (-dx[1] / dt + fl[o + 21]
          - (fl[o + 9] * b[0] + fl[o + 12] * b[1] + fl[o + 15] * b[2]))
    for j in range(3):
        h0, h1 = fl[FL_FORCE + 3 * j], fl[FL_FORCE + 9 + 3 * j]
        b[j] = min(max(b[j] + mu * (h0 * e0 + h1 * e1), -c.bias_max), c.bias_max)
        # its uncertainty: the axis's bias variance relaxes towards BIAS_MOTION_STD² as fast
        # as the axis is seen (h² = how horizontal it is), never growing here (a congruence
        # on row and column j of P: it stays positive)
        h2 = h0 * h0 + h1 * h1
        old = P[3 + j, 3 + j]
        new = (1.0 - mu * h2) * old + mu * h2 * BIAS_MOTION_STD ** 2
        if new < old:
            sc = np.sqrt(new / old)
            for i in range(6):
                P[3 + j, i] *= sc
                P[i, 3 + j] *= sc


@njit(cache=True, inline="always")
def _realign_at_rest(q, b, P, R, dx, fl, alp, r, dt, c):
    """At rest the accelerometer sees gravity only: a (low-passed) tilt off by far more than a
    sample's noise means the filter is wrong — the tilt is realigned to it, instead of letting a
    huge correction leak into the bias. Returns whether it was."""
    an_lp = np.sqrt(alp[0] ** 2 + alp[1] ** 2 + alp[2] ** 2)
    u0 = (R[0, 0] * alp[0] + R[0, 1] * alp[1] + R[0, 2] * alp[2]) / an_lp
    u1 = (R[1, 0] * alp[0] + R[1, 1] * alp[1] + R[1, 2] * alp[2]) / an_lp
    u2 = (R[2, 0] * alp[0] + R[2, 1] * alp[1] + R[2, 2] * alp[2]) / an_lp
    uxy = np.sqrt(u0 * u0 + u1 * u1)
    sc = np.arctan2(uxy, u2) / uxy if uxy > 1e-12 else 1.0
    if (uxy * sc) ** 2 > c.gate * (0.5 * (P[0, 0] + P[1, 1]) + r):
        for i in range(6):
            dx[i] = 0.0
            for j in range(2):
                P[i, j] = 0.0
                P[j, i] = 0.0
        P[0, 0] = P[1, 1] = r * dt / (2.0 * c.rest_tau)
        dx[0] = u1 * sc
        dx[1] = -u0 * sc
        _inject(q, b, dx, c.bias_max, fl)
        return True
    return False


@njit(cache=True, inline="always")
def _gate(P, y0, y1, r, rc, c_lp, dt, g, gated_time, peak, c):
    """The χ² gate on the tilt innovation, in motion; returns the measurement noise ``r`` (an
    outlier's inflated steeply, ``(d²/gate)²``, which rejects bursts) and the time gated.

    Gated for longer than ``recover_time``, the filter concludes it is off rather than disturbed
    and widens its tilt covariance, so it never locks itself out."""
    gate = c.gate
    # gate on what the innovation of the low-passed force should be: the tilt uncertainty plus
    # the noise left after the low-pass (density / 2τ)
    tau_eff = c.lp_tau if c_lp < 1.0 else 0.5 * dt
    sig2 = 0.5 * (P[0, 0] + P[1, 1]) + rc / (2.0 * tau_eff * g * g)
    d2 = (y0 * y0 + y1 * y1) / sig2
    gated_time = gated_time + dt if d2 > gate else 0.0
    if gated_time > c.recover_time:
        # a congruence: P stays positive
        target = (y0 * y0 + y1 * y1) / gate - rc / (2.0 * tau_eff * g * g)
        sc = np.sqrt(max(1.0, target / (0.5 * (P[0, 0] + P[1, 1]))))
        for i in range(6):
            for j in range(2):
                P[i, j] *= sc
                P[j, i] *= sc
        gated_time = 0.0
    elif d2 > gate:
        r *= (d2 / gate) ** 2
        if c_lp < 1.0 and c.dist_tau > 0.0:
            # what passed the low-pass stays in it for its memory: the peak detector keeps the
            # non-gravity acceleration this inflation stands for (decaying with the low-pass's
            # time constant, :func:`_accel_noise`), so the disturbance is not let in as soon as
            # the gate's own inflation lapses
            equiv = (r * dt * g * g - c.sa2) / (2.0 * c.dist_tau) - c.motion2
            if equiv > peak * peak:
                peak = np.sqrt(equiv)
    return r, gated_time, peak


@njit(cache=True, inline="always")
def _tilt_update(q, b, P, PH, K, dx, fl, y0, y1, r, bias_max, tilt_only):
    """The accelerometer's update: gravity sees only δθx, δθy, a 2D measurement ``y ≈ (−δθy,
    δθx)`` of noise ``r`` each (the heading error is exactly decoupled from it).

    ``tilt_only``: a consider (Schmidt) update that corrects the attitude, not the bias — for
    the low-passed force, whose lag (a second-order filter's, up to 180° of phase) would make
    the bias loop closed through it ring and run away; the bias error stays in P, its
    correlation with the attitude error kept, ``P − K·PHᵀ − PH·Kᵀ + K·S·Kᵀ``."""
    s00 = P[1, 1] + r
    s11 = P[0, 0] + r
    s01 = -P[0, 1]
    det = s00 * s11 - s01 * s01
    i00, i11, i01 = s11 / det, s00 / det, -s01 / det
    for i in range(6):
        PH[i, 0] = -P[i, 1]
        PH[i, 1] = P[i, 0]
        if tilt_only and i >= 3:
            K[i, 0] = 0.0
            K[i, 1] = 0.0
        else:
            K[i, 0] = PH[i, 0] * i00 + PH[i, 1] * i01
            K[i, 1] = PH[i, 0] * i01 + PH[i, 1] * i11
        dx[i] = K[i, 0] * y0 + K[i, 1] * y1
    if tilt_only:
        # K·S − PH in the third column of the scratch (the gain's rows past 3 are 0, and for
        # the attitude rows K·S = PH: the update is P − K·PHᵀ − PH·Kᵀ + K·S·Kᵀ =
        # P − K·PHᵀ − (PH − K·S)·Kᵀ)
        for i in range(6):
            PH[i, 2] = PH[i, 0] - (K[i, 0] * s00 + K[i, 1] * s01)
            K[i, 2] = PH[i, 1] - (K[i, 0] * s01 + K[i, 1] * s11)
        for i in range(6):
            for j in range(i, 6):
                v = (P[i, j] - K[i, 0] * PH[j, 0] - K[i, 1] * PH[j, 1]
                     - PH[i, 2] * K[j, 0] - K[i, 2] * K[j, 1])
                P[i, j] = v
                P[j, i] = v
    else:
        _update_cov(P, K, PH, 2)
    _inject(q, b, dx, bias_max, fl)


@njit(cache=True, inline="always")
def _heading_update(q, b, P, R, PH, K, dx, fl, heading, aligned, c):
    """An aiding heading (compass / GNSS, ZYX yaw [rad]): the first aligns the heading, the next
    ones are scalar updates. Returns whether the heading is aligned."""
    head_r = c.head_r
    bias_max = c.bias_max
    _rotmat(q, R)
    c2 = R[0, 0] ** 2 + R[1, 0] ** 2
    if not c2 > 1e-6:  # yaw is undefined looking straight up/down
        return aligned
    yaw = np.arctan2(R[1, 0], R[0, 0])
    y = wrap(heading - yaw)
    # ∂yaw/∂δθ for q ← Exp(δθ) ⊗ q: tilting a pitched sensor moves its yaw too
    h0 = -R[2, 0] * R[0, 0] / c2
    h1 = -R[2, 0] * R[1, 0] / c2
    if not aligned:
        # a rotation about world z by the whole innovation. It also takes in the part of the yaw
        # error that the tilt error makes (h₀δθx + h₁δθy), so the heading error left is the
        # aid's noise minus that part: correlated with the tilt (and, through it, the bias)
        # errors, not independent of them — a P that forgot this would take the next heading
        # samples for tilt information and hold on to the initial tilt error.
        for i in range(6):
            dx[i] = 0.0
            PH[i, 0] = h0 * P[i, 0] + h1 * P[i, 1]
        for i in range(6):
            P[2, i] = -PH[i, 0]
            P[i, 2] = -PH[i, 0]
        P[2, 2] = head_r + h0 * PH[0, 0] + h1 * PH[1, 0]
        dx[2] = y
        _inject(q, b, dx, bias_max, fl)
        return True
    for i in range(6):
        PH[i, 0] = h0 * P[i, 0] + h1 * P[i, 1] + P[i, 2]
    s = h0 * PH[0, 0] + h1 * PH[1, 0] + PH[2, 0] + head_r
    if c.heading_tilt:
        for i in range(6):
            K[i, 0] = PH[i, 0] / s
            dx[i] = K[i, 0] * y
        _update_cov(P, K, PH, 1)
    else:
        # a consider (Schmidt) update: the aid corrects the heading and the bias, not the tilt
        # (the tilt's share of the innovation, h₀δθx + h₁δθy, is still in s); the covariance
        # of that suboptimal gain, P − K·PHᵀ − PH·Kᵀ + s·K·Kᵀ
        for i in range(6):
            K[i, 0] = PH[i, 0] / s if i >= 2 else 0.0
            dx[i] = K[i, 0] * y
        for i in range(6):
            for j in range(i, 6):
                v = P[i, j] - K[i, 0] * PH[j, 0] - PH[i, 0] * K[j, 0] + s * K[i, 0] * K[j, 0]
                P[i, j] = v
                P[j, i] = v
    _inject(q, b, dx, bias_max, fl)
    return True


# ----------------------------------------------------------------------------------------------
# Linear algebra of the updates


@njit(cache=True)
def _inv3(S):
    a, b, c = S[0, 0], S[0, 1], S[0, 2]
    d, e, f = S[1, 0], S[1, 1], S[1, 2]
    g, h, i = S[2, 0], S[2, 1], S[2, 2]
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A + b * B + c * C
    S[0, 0], S[0, 1], S[0, 2] = A / det, (c * h - b * i) / det, (b * f - c * e) / det
    S[1, 0], S[1, 1], S[1, 2] = B / det, (a * i - c * g) / det, (c * d - a * f) / det
    S[2, 0], S[2, 1], S[2, 2] = C / det, (b * g - a * h) / det, (a * e - b * d) / det


@njit(cache=True)
def _update_cov(P, K, PH, m):
    """P ← P − K (P Hᵀ)ᵀ (= P − K S Kᵀ), kept exactly symmetric."""
    for i in range(6):
        for j in range(i, 6):
            s = 0.0
            for l in range(m):
                s += 0.5 * (K[i, l] * PH[j, l] + K[j, l] * PH[i, l])
            P[i, j] -= s
            P[j, i] = P[i, j]


@njit(cache=True)
def _inject(q, b, dx, bias_max, f):
    """q ← Exp(δθ) ⊗ q (world-frame error), b ← b + δb (clipped); the world vectors of ``f``
    (the low-pass's output and states, 3 each) rotated along."""
    e0, e1, e2, e3 = _qexp(dx[0], dx[1], dx[2])
    q[0], q[1], q[2], q[3] = _qmul(e0, e1, e2, e3, q[0], q[1], q[2], q[3])
    _normalise(q)
    for i in range(3):
        b[i] = min(max(b[i] + dx[3 + i], -bias_max), bias_max)
    # f ← Exp(δθ) f for the low-pass's output and its two states: v' = v + 2w (u × v) +
    # 2 u × (u × v), u the vector part
    for o in range(0, FL_FORCE, 3):
        cx = e2 * f[o + 2] - e3 * f[o + 1]
        cy = e3 * f[o] - e1 * f[o + 2]
        cz = e1 * f[o + 1] - e2 * f[o]
        f0 = f[o] + 2.0 * (e0 * cx + e2 * cz - e3 * cy)
        f1 = f[o + 1] + 2.0 * (e0 * cy + e3 * cx - e1 * cz)
        f2 = f[o + 2] + 2.0 * (e0 * cz + e1 * cy - e2 * cx)
        f[o], f[o + 1], f[o + 2] = f0, f1, f2
