"""The attitude estimators in the loop: ``attitude-ekf``, ``mahony`` and ``tilt-complementary`` on a
simulated base IMU, per step inside the compiled loop.

Configured as extra estimators (the joint-angle ``[estimator]`` stays what it is)::

    [estimators.ekf]
    type = "attitude-ekf"
    gyro = "imu_gyro"          # [sensors.imu_gyro]  type = "gyro", mount = "base"
    accel = "imu_accel"        # [sensors.imu_accel] type = "accelerometer", mount = "base"
    heading = "gnss_heading"   # optional: [sensors.*] type = "compass", mount = "base"
    gnss = "gnss"              # optional: [sensors.*] type = "gnss" (velocity, world ENU)

Each sample goes through the *same compiled step* as a whole record in ``workbench replay``
(:func:`~.ekf._ekf_sample`, :func:`~.mahony._mahony_sample`, :func:`~.complementary.
_tilt_sample`); this module only brings the sensors' samples to it:

- **the start**: the kernels start from the tilt of the first ``init_time`` of specific force
  (a record's first samples); in the loop the first samples are collected until that window
  has passed, then the filter starts and runs through them at once (catching up), so its
  estimates from then on are the replay kernel's on the same samples; during the window the
  output is the tilt of the samples so far;
- **the lever arm**: an accelerometer ``r`` away from the vehicle reference point feels
  ``α × r + ω × (ω × r)`` on top of the reference point's specific force. The filter is told ``r``
  (``lever_arm_m``, default the accelerometer's declared one: installation knowledge) and
  subtracts that term with ``ω`` from its gyro (bias-corrected) and ``α`` from the second-order
  backward difference of the gyro, ``(3ω_k − 4ω_{k−1} + ω_{k−2})/(2Δt)`` (exact for a rate
  quadratic in time; no half-sample lag). Over the start window, α comes from central
  differences (one-sided at its ends). ``lever_arm_compensation = false`` turns it off;
- **the heading aid**: a fresh valid sample of the compass slot (yaw, valid) — a new sample since
  the last update, on the compass's own sample steps — is the kernel's heading of that sample;
- **GNSS velocity**: the receiver's velocity is taken to the reference point with the filter's
  attitude and gyro (``v_ref = v − R̂·(ω̂ × r_gnss)``) and differenced between its samples into the
  reference point's acceleration, held until the next; that acceleration, rotated into the sensor
  frame, is subtracted from the specific force — its horizontal part only once the heading is
  aligned (before that the filter's yaw is arbitrary), its vertical part always. The receiver's
  latency is not compensated.

Output slot ``estimators.<name>``: ``attitude_roll, attitude_pitch, attitude_yaw`` (ZYX, vehicle →
world ENU, yaw in (−π, π]; the bus's ``vehicle_rpy`` convention) and ``rate_x, rate_y, rate_z``
(the bias-corrected body rate, rad/s); scored against ``vehicle_rpy`` and ``vehicle_omega``. The
IMU axes are the vehicle axes. Defaults of the filters from the declared sensor specs:
:mod:`.defaults`.
"""

from __future__ import annotations

import math
from typing import Literal

import numba as nb
import numpy as np
from pydantic import field_validator

from estimators.attitude.complementary import _tilt_sample
from estimators.attitude.defaults import DEFAULTS, declared_sigma, sensor_figures
from estimators.attitude.ekf import _ekf_sample
from estimators.attitude.ekf_steps import _constants, _start
from estimators.attitude.mahony import _mahony_heading, _mahony_sample
from estimators.attitude.params import PARAMS, make_params
from estimators.attitude.quaternion import (
    _euler,
    _qexp,
    _qmul,
    _quat_of_euler,
    _tilt_angles,
    _tilt_init,
)
from workbench.components import (
    ESTIMATORS,
    FLAG,
    Fields,
    Input,
    Model,
    Output,
    Scored,
    Spec,
    step_kernel,
)
from workbench.components.schema import Positive, Section
from workbench.errors import ParameterError, WorkbenchError

Vec3 = tuple[float, float, float]

COLUMNS = ("attitude_roll", "attitude_pitch", "attitude_yaw", "rate_x", "rate_y", "rate_z",
           "sigma_tilt", "sigma_heading", "valid")
INPUTS = (Input("gyro", 3, "sensors.{gyro}"), Input("accel", 3, "sensors.{accel}"),
          Input("heading", 2, "sensors.{heading}", optional=True),
          Input("gnss", 3, "sensors.{gnss}", optional=True))
OUTPUTS = (Output(columns=COLUMNS, unit={"attitude": "rad", "rate": "rad/s", "sigma": "rad",
                                         "valid": FLAG}),)
SCORED = (Scored("attitude", "vehicle_rpy", angle=True), Scored("rate", "vehicle_omega"))

COMMON_PARAMS = dict(plant_dt=1, init_time=1, window=1, lever=3, comp=1, corr=1, cf=1,
                     gnss_lever=3, h_every=1, g_every=1, trap=1, sigma=4)
"""Plant step [s]; the kernel's start window (``init_time``) and the loop's [s]; the compensated
lever arm [m] and 1 if on; 1 if any correction (lever arm, GNSS) runs, and the world-frame
low-pass coefficient per update; the GNSS antenna's lever arm [m]; plant steps per heading / GNSS
sample; 1 to integrate the trapezoid of two gyro samples; the declared 1σ of the tilt and the
heading, steady and the amplitudes of a start-up part (Mahony, complementary; the EKF gives its
covariance's)."""
COMMON_STATE = dict(started=1, nbuf=1, t0=1, tprev=1, htick=1, hlast=1, hseen=1, hval=1, gtick=1,
                    gt=1, gn=1, gpos=1, vref=3, aref=3, qo=4, qp=4, Fw=3, u=3, u2=3, nu=1,
                    C=4, msum=3, u0=3, gprev=3, ng=1, wh=1, whv=1, whC=4, wg0=7, wg1=7,
                    wgn=1)
"""Started (0/1); rows collected; the first sample's time and the last update's; the heading
aid's last sample tick, its time, whether one was seen and its value; the GNSS's last sample tick, its
time, count, the write position of its delay line, the reference point's velocity and
acceleration; the attitude after the last update and the predicted one (quaternions); the
world-frame low-passed corrected specific force; the lever arm's velocity (world) one and two
updates ago and how many there are; over the start
window: the gyro's turn from its first sample, the sum of the turned specific force and the
lever arm's first velocity (the last one in ``u``); the previous gyro sample, and 1 once there is
one; in the start window, its first heading sample (seen, value, the gyro's turn then) and its
first and last GNSS samples (velocity, the antenna lever's velocity in the window's first frame,
time) and their count."""
INTS = Fields(cap=1, buf=1, gring=1, nlg=1)
"""Rows of the sample buffer; its offset in the state (a tail: t, gyro, accel, corrected accel,
heading, time since the previous heading, per row); the offset and length of the delay line of
the GNSS antenna's lever-arm velocity (the receiver's latency in updates, at least 1)."""


def _spec(n_params: int, **state) -> Spec:
    return Spec(params=Fields(**COMMON_PARAMS, est=n_params),
                state=Fields(**COMMON_STATE, **state), ints=INTS, inputs=INPUTS,
                outputs=OUTPUTS, scored=SCORED)


EKF_SPEC = _spec(len(PARAMS["attitude-ekf"]().array()), q=4, b=3, P=36, R=9, M=9, MC=9, T1=9,
                 PH=18, K=18, Sm=9, dx=6, glp=3, alp=3, fl=37, carry=5)
MAHONY_SPEC = _spec(len(PARAMS["mahony"]().array()), q=4, R=9, bi=3, aligned=1)
TILT_SPEC = _spec(len(PARAMS["tilt-complementary"]().array()), e=4)
P, S, I = EKF_SPEC.P, EKF_SPEC.S, EKF_SPEC.I  # the common fields, the same in all three
PE, SE = EKF_SPEC.P, EKF_SPEC.S
PM, SM = MAHONY_SPEC.P, MAHONY_SPEC.S
PT, ST = TILT_SPEC.P, TILT_SPEC.S
for _spec_ in (MAHONY_SPEC, TILT_SPEC):
    assert all(getattr(_spec_.P, n) == getattr(P, n) for n in COMMON_PARAMS)
    assert all(getattr(_spec_.S, n) == getattr(S, n) for n in COMMON_STATE)
    assert tuple(_spec_.I) == tuple(I)
EKF_N = len(PARAMS["attitude-ekf"]().array())
BUF_WIDTH = 15
"""Floats per buffer row: t, gyro (3), accel (3), corrected accel (3), heading, Δt heading, the
gyro the kernel integrates over the step before the sample (3)."""


# ----------------------------------------------------------------------------------------------
# What the three share: the sample buffer, the start window, the corrections, the output


@nb.njit(cache=True, inline="always")
def _buffers(i, s):
    cap = i[I.cap]
    o = i[I.buf]
    T = s[o:o + cap]
    G = s[o + cap:o + 4 * cap].reshape((cap, 3))
    A = s[o + 4 * cap:o + 7 * cap].reshape((cap, 3))
    A0 = s[o + 7 * cap:o + 10 * cap].reshape((cap, 3))
    H = s[o + 10 * cap:o + 11 * cap]
    TH = s[o + 11 * cap:o + 12 * cap]
    GM = s[o + 12 * cap:o + 15 * cap].reshape((cap, 3))
    return T, G, A, A0, H, TH, GM


@nb.njit(cache=True, inline="always")
def _rot(w, x, y, z, v0, v1, v2):
    """``R(q)·v`` for the unit quaternion ``(w, x, y, z)``."""
    return ((1 - 2 * (y * y + z * z)) * v0 + 2 * (x * y - w * z) * v1 + 2 * (x * z + w * y) * v2,
            2 * (x * y + w * z) * v0 + (1 - 2 * (x * x + z * z)) * v1 + 2 * (y * z - w * x) * v2,
            2 * (x * z - w * y) * v0 + 2 * (y * z + w * x) * v1 + (1 - 2 * (x * x + y * y)) * v2)


@nb.njit(cache=True, inline="always")
def _turn(w, x, y, z, w0, w1, w2, dt):
    """``q ⊗ Exp(ω dt)``, normalised."""
    e0, e1, e2, e3 = _qexp(w0 * dt, w1 * dt, w2 * dt)
    w, x, y, z = _qmul(w, x, y, z, e0, e1, e2, e3)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return w / n, x / n, y / n, z / n


@nb.njit(cache=True, inline="always")
def _cross_r(f, o, w0, w1, w2):
    """``ω × r`` for the lever arm at ``f[o:o + 3]``."""
    r0, r1, r2 = f[o], f[o + 1], f[o + 2]
    return w1 * r2 - w2 * r1, w2 * r0 - w0 * r2, w0 * r1 - w1 * r0


@nb.njit(cache=True, inline="always")
def _collect(f, i, s, bus, k, T, G, A, H, TH, GM):
    """The current sample into the buffer; returns ``(rows, start)``: the rows to run now (0
    while the start window fills; all of them when it has, with ``start``; 1 after).

    With a correction, the start window also accumulates (in the frame of its first sample, the
    gyro turning the others into it) the specific force and the lever arm's velocity, for
    :func:`_window_force`."""
    t = k * f[P.plant_dt]
    h, dt_h = np.nan, 0.0
    hi = i[I.heading]
    if hi >= 0:
        tick = float(k // np.int64(f[P.h_every]))
        if tick != s[S.htick]:  # a new heading sample since the last update
            s[S.htick] = tick
            if bus[hi + 1] == 1.0:
                h = bus[hi]
                dt_h = t - s[S.hlast] if s[S.hseen] == 1.0 else 0.0
                s[S.hlast] = t
                s[S.hseen] = 1.0
                s[S.hval] = h
    started = s[S.started] == 1.0
    row = 0 if started else np.int64(s[S.nbuf])
    T[row] = t
    first = s[S.ng] == 0.0
    for a in range(3):
        G[row, a] = bus[i[I.gyro] + a]
        A[row, a] = bus[i[I.accel] + a]
        # the kernels integrate a sample as the mean rate over the step before it; the
        # simulated gyro samples the rate at its time: the trapezoid (``gyro_trapezoid``)
        mean = f[P.trap] != 0.0 and not first
        GM[row, a] = 0.5 * (s[S.gprev + a] + G[row, a]) if mean else G[row, a]
        s[S.gprev + a] = G[row, a]
    s[S.ng] = 1.0
    H[row] = h
    TH[row] = dt_h
    if started:
        return 1, False
    if row == 0:
        s[S.t0] = t
        s[S.C], s[S.C + 1], s[S.C + 2], s[S.C + 3] = 1.0, 0.0, 0.0, 0.0
    elif f[P.corr] != 0.0:
        s[S.C], s[S.C + 1], s[S.C + 2], s[S.C + 3] = _turn(
            s[S.C], s[S.C + 1], s[S.C + 2], s[S.C + 3], GM[row, 0], GM[row, 1], GM[row, 2],
            t - T[row - 1])
    if f[P.corr] != 0.0:
        cw, cx, cy, cz = s[S.C], s[S.C + 1], s[S.C + 2], s[S.C + 3]
        if row > 0:  # Σ C_j f_j over the steps
            x0, x1, x2 = _rot(cw, cx, cy, cz, A[row, 0], A[row, 1], A[row, 2])
            s[S.msum] += x0
            s[S.msum + 1] += x1
            s[S.msum + 2] += x2
        u0, u1, u2 = 0.0, 0.0, 0.0
        if f[P.comp] != 0.0:
            c0, c1, c2 = _cross_r(f, P.lever, G[row, 0], G[row, 1], G[row, 2])
            u0, u1, u2 = _rot(cw, cx, cy, cz, c0, c1, c2)
        if row == 0:
            s[S.u0], s[S.u0 + 1], s[S.u0 + 2] = u0, u1, u2
        s[S.u], s[S.u + 1], s[S.u + 2] = u0, u1, u2
        if np.isfinite(h) and s[S.wh] == 0.0:  # the window's first heading, and the turn then
            s[S.wh] = 1.0
            s[S.whv] = h
            s[S.whC], s[S.whC + 1], s[S.whC + 2], s[S.whC + 3] = cw, cx, cy, cz
        gi = i[I.gnss]
        if gi >= 0:
            tick = float(k // np.int64(f[P.g_every]))
            if tick != s[S.gtick]:  # a GNSS sample: its velocity and the antenna lever's
                s[S.gtick] = tick
                c0, c1, c2 = _cross_r(f, P.gnss_lever, G[row, 0], G[row, 1], G[row, 2])
                l0, l1, l2 = _rot(cw, cx, cy, cz, c0, c1, c2)
                o = S.wg0 if s[S.wgn] == 0.0 else S.wg1
                s[o], s[o + 1], s[o + 2] = bus[gi], bus[gi + 1], bus[gi + 2]
                s[o + 3], s[o + 4], s[o + 5] = l0, l1, l2
                s[o + 6] = t
                s[S.wgn] += 1.0
    s[S.nbuf] = row + 1
    if (row > 0 and t - s[S.t0] > f[P.window]) or row + 1 == i[I.cap]:
        return row + 1, True
    return 0, False


@nb.njit(cache=True, inline="always")
def _window_force(s, T, n):
    """The specific force at the reference point over the start window, in the frame of its first
    sample: the mean of the gyro-turned specific force minus the mean lever-arm acceleration —
    the difference of the (turned) lever-arm velocity between the window's ends over its length,
    ``α × r + ω × (ω × r)`` integrated exactly: its noise is the gyro's over the whole window,
    not over a step."""
    if n < 2:
        return 0.0, 0.0, 0.0
    span = T[n - 1] - T[0]
    m = n - 1.0
    return ((s[S.msum] / m) - (s[S.u] - s[S.u0]) / span,
            (s[S.msum + 1] / m) - (s[S.u + 1] - s[S.u0 + 1]) / span,
            (s[S.msum + 2] / m) - (s[S.u + 2] - s[S.u0 + 2]) / span)


@nb.njit(cache=True, inline="always")
def _start_rows(f, s, T, A, A0, rows):
    """Before the filter starts: the rows its start reads. Without a correction the window's own
    samples (as a replay starts); with one, a single row holding the window's specific force at
    the reference point, :func:`_window_force` (the tilt at the window's first sample)."""
    if f[P.corr] == 0.0 or rows < 2:
        for j in range(rows):
            for a in range(3):
                A0[j, a] = A[j, a]
        return rows
    m0, m1, m2 = _window_force(s, T, rows)
    if s[S.wgn] >= 2.0:
        # The reference point's mean acceleration over the window from the first and last GNSS
        # velocities in it (the antenna's lever velocity taken out), world frame, into the
        # frame of the window's first sample: its attitude is the tilt of the force and, with a
        # heading, the yaw that puts the heading's sample on it (twice: the tilt moves with it).
        span = s[S.wg1 + 6] - s[S.wg0 + 6]
        f0, f1, f2 = m0, m1, m2
        for _ in range(2):
            roll, pitch = np.arctan2(f1, f2), np.arctan2(-f0, np.sqrt(f1 * f1 + f2 * f2))
            qw, qx, qy, qz = _quat_of_euler(roll, pitch, 0.0)
            yaw = 0.0
            if s[S.wh] == 1.0:
                hw, hx, hy, hz = _qmul(qw, qx, qy, qz, s[S.whC], s[S.whC + 1], s[S.whC + 2],
                                       s[S.whC + 3])
                yaw = s[S.whv] - _euler(hw, hx, hy, hz)[2]
            qw, qx, qy, qz = _quat_of_euler(roll, pitch, yaw)
            d0, d1, d2 = _rot(qw, qx, qy, qz, s[S.wg1 + 3] - s[S.wg0 + 3],
                              s[S.wg1 + 4] - s[S.wg0 + 4], s[S.wg1 + 5] - s[S.wg0 + 5])
            a0 = (s[S.wg1] - s[S.wg0] - d0) / span
            a1 = (s[S.wg1 + 1] - s[S.wg0 + 1] - d1) / span
            a2 = (s[S.wg1 + 2] - s[S.wg0 + 2] - d2) / span
            if s[S.wh] != 1.0:
                a0 = a1 = 0.0
            e0, e1, e2 = _rot(qw, -qx, -qy, -qz, a0, a1, a2)
            f0, f1, f2 = m0 - e0, m1 - e1, m2 - e2
        m0, m1, m2 = f0, f1, f2
        # the window's mean acceleration stands for the reference point's until the next sample,
        # and the last sample's reference velocity is where the differences go on from
        s[S.aref], s[S.aref + 1], s[S.aref + 2] = a0, a1, a2
        l0, l1, l2 = _rot(qw, qx, qy, qz, s[S.wg1 + 3], s[S.wg1 + 4], s[S.wg1 + 5])
        s[S.vref], s[S.vref + 1], s[S.vref + 2] = s[S.wg1] - l0, s[S.wg1 + 1] - l1, \
            s[S.wg1 + 2] - l2
        s[S.gt] = s[S.wg1 + 6]
        s[S.gn] = 1.0
    A0[0, 0], A0[0, 1], A0[0, 2] = m0, m1, m2
    return 1


@nb.njit(cache=True, inline="always")
def _correct(f, i, s, bus, k, T, G, A, A0, GM, j, dt, first, live, b0, b1, b2):
    """Row ``j``'s specific force at the reference point (with a correction; the raw sample
    without), in the world frame at the predicted attitude (the last estimate turned by the gyro
    over the step): minus the lever arm's acceleration — the difference of its velocity
    ``R̂·(ω̂ × r)`` over the step, ``α × r + ω × (ω × r)`` in the world frame — and minus the
    GNSS-derived acceleration of the reference point (``live`` rows: the current sample, not the
    start window's); low-passed there with ``lever_filter_s`` (gravity is constant in the world
    frame, so the low-pass delays nothing of it; it averages the noise the differences make) and
    back into the sensor frame. ``first``: the first row after the start (already corrected, the
    filter starts on it)."""
    if f[P.corr] == 0.0:
        if j > 0 or not first:  # the start rows were copied already
            for a in range(3):
                A0[j, a] = A[j, a]
        return
    w0, w1, w2 = G[j, 0] - b0, G[j, 1] - b1, G[j, 2] - b2
    qw, qx, qy, qz = s[S.qo], s[S.qo + 1], s[S.qo + 2], s[S.qo + 3]
    if not first:
        qw, qx, qy, qz = _turn(qw, qx, qy, qz, GM[j, 0] - b0, GM[j, 1] - b1, GM[j, 2] - b2, dt)
    s[S.qp], s[S.qp + 1], s[S.qp + 2], s[S.qp + 3] = qw, qx, qy, qz
    u0, u1, u2 = 0.0, 0.0, 0.0
    if f[P.comp] != 0.0:
        c0, c1, c2 = _cross_r(f, P.lever, w0, w1, w2)
        u0, u1, u2 = _rot(qw, qx, qy, qz, c0, c1, c2)
    if first:  # the filter starts from the window's force: so does the world-frame filter
        s[S.Fw], s[S.Fw + 1], s[S.Fw + 2] = _rot(qw, qx, qy, qz, A0[j, 0], A0[j, 1], A0[j, 2])
        s[S.u], s[S.u + 1], s[S.u + 2] = u0, u1, u2
        s[S.nu] = 1.0
        return
    x0, x1, x2 = _rot(qw, qx, qy, qz, A[j, 0], A[j, 1], A[j, 2])
    # the lever arm's acceleration at this sample: the second-order backward difference of its
    # velocity (a first-order one would be half a step late, 0.08° up a 25 m mast)
    if s[S.nu] >= 2.0:
        x0 -= (3.0 * u0 - 4.0 * s[S.u] + s[S.u2]) / (2.0 * dt)
        x1 -= (3.0 * u1 - 4.0 * s[S.u + 1] + s[S.u2 + 1]) / (2.0 * dt)
        x2 -= (3.0 * u2 - 4.0 * s[S.u + 2] + s[S.u2 + 2]) / (2.0 * dt)
    else:
        x0 -= (u0 - s[S.u]) / dt
        x1 -= (u1 - s[S.u + 1]) / dt
        x2 -= (u2 - s[S.u + 2]) / dt
    s[S.u2], s[S.u2 + 1], s[S.u2 + 2] = s[S.u], s[S.u + 1], s[S.u + 2]
    s[S.u], s[S.u + 1], s[S.u + 2] = u0, u1, u2
    s[S.nu] = 2.0
    gi = i[I.gnss]
    if gi >= 0 and live:
        # the antenna's lever-arm velocity now, kept for the receiver's latency
        c0, c1, c2 = _cross_r(f, P.gnss_lever, w0, w1, w2)
        v0, v1, v2 = _rot(qw, qx, qy, qz, c0, c1, c2)
        ring, n = i[I.gring], i[I.nlg]
        d0, d1, d2 = v0, v1, v2
        if n > 0:  # the one `latency` ago (the first fills the line)
            at = ring + 3 * (np.int64(s[S.gpos]) % n)
            if s[S.gpos] == 0.0:
                for m in range(n):
                    s[ring + 3 * m], s[ring + 3 * m + 1], s[ring + 3 * m + 2] = v0, v1, v2
            d0, d1, d2 = s[at], s[at + 1], s[at + 2]
            s[at], s[at + 1], s[at + 2] = v0, v1, v2
            s[S.gpos] += 1.0
        tick = float(k // np.int64(f[P.g_every]))
        if tick != s[S.gtick]:  # a new GNSS sample: to the reference point, differenced
            s[S.gtick] = tick
            e0, e1, e2 = bus[gi] - d0, bus[gi + 1] - d1, bus[gi + 2] - d2
            if s[S.gn] > 0.0:
                span = T[j] - s[S.gt]
                s[S.aref] = (e0 - s[S.vref]) / span
                s[S.aref + 1] = (e1 - s[S.vref + 1]) / span
                s[S.aref + 2] = (e2 - s[S.vref + 2]) / span
            s[S.vref], s[S.vref + 1], s[S.vref + 2] = e0, e1, e2
            s[S.gt] = T[j]
            s[S.gn] += 1.0
    if gi >= 0:
        if s[S.hseen] == 1.0:  # before the heading is known the filter's yaw is arbitrary
            x0 -= s[S.aref]
            x1 -= s[S.aref + 1]
        x2 -= s[S.aref + 2]
    c = f[P.cf]
    s[S.Fw] += c * (x0 - s[S.Fw])
    s[S.Fw + 1] += c * (x1 - s[S.Fw + 1])
    s[S.Fw + 2] += c * (x2 - s[S.Fw + 2])
    A0[j, 0], A0[j, 1], A0[j, 2] = _rot(qw, -qx, -qy, -qz, s[S.Fw], s[S.Fw + 1], s[S.Fw + 2])


@nb.njit(cache=True, inline="always")
def _corrected(f, s, qw, qx, qy, qz):
    """After a row: the filter's correction of it (its attitude against the predicted one), a
    world-frame rotation, turns the world-frame filter and the lever-arm velocity along, so the
    frames never mix (as the EKF does with its own low-pass). Keeps the attitude."""
    if f[P.corr] != 0.0:
        pw, px, py, pz = s[S.qp], s[S.qp + 1], s[S.qp + 2], s[S.qp + 3]
        dw, dx, dy, dz = _qmul(qw, qx, qy, qz, pw, -px, -py, -pz)
        for o in (S.Fw, S.u, S.u2):
            s[o], s[o + 1], s[o + 2] = _rot(dw, dx, dy, dz, s[o], s[o + 1], s[o + 2])
    s[S.qo], s[S.qo + 1], s[S.qo + 2], s[S.qo + 3] = qw, qx, qy, qz


@nb.njit(cache=True, inline="always")
def _output(i, bus, qw, qx, qy, qz, w0, w1, w2, sigma_tilt, sigma_heading, valid=1.0):
    roll, pitch, yaw = _euler(qw, qx, qy, qz)
    o = i[I.out]
    bus[o], bus[o + 1], bus[o + 2] = roll, pitch, yaw
    bus[o + 3], bus[o + 4], bus[o + 5] = w0, w1, w2
    bus[o + 6], bus[o + 7] = sigma_tilt, sigma_heading
    bus[o + 8] = valid


@nb.njit(cache=True, inline="always")
def _waiting(f, i, s, bus, T, G, A):
    """While the start window fills: the tilt of the samples so far (with a correction, the
    window's force so far, turned to the current sample by the gyro), the aid's heading once
    there is one, the raw gyro."""
    n = np.int64(s[S.nbuf])
    if f[P.corr] != 0.0 and n >= 2:
        m0, m1, m2 = _window_force(s, T, n)
        roll, pitch = np.arctan2(m1, m2), np.arctan2(-m0, np.sqrt(m1 * m1 + m2 * m2))
        qw, qx, qy, qz = _quat_of_euler(roll, pitch, 0.0)
        qw, qx, qy, qz = _qmul(qw, qx, qy, qz, s[S.C], s[S.C + 1], s[S.C + 2], s[S.C + 3])
        roll, pitch, _ = _euler(qw, qx, qy, qz)
    else:
        roll, pitch = _tilt_angles(T[:n], A[:n], f[P.init_time])
    yaw = s[S.hval] if s[S.hseen] == 1.0 else 0.0
    qw, qx, qy, qz = _quat_of_euler(roll, pitch, yaw)
    _output(i, bus, qw, qx, qy, qz, G[n - 1, 0], G[n - 1, 1], G[n - 1, 2], np.pi, np.pi, 0.0)


# ----------------------------------------------------------------------------------------------
# The three steps


@step_kernel
def ekf_loop_step(f, i, s, bus, k):
    """``attitude-ekf`` on the base IMU: the replay kernel's sample step, per update."""
    T, G, A, A0, H, TH, GM = _buffers(i, s)
    rows, start = _collect(f, i, s, bus, k, T, G, A, H, TH, GM)
    if rows == 0:
        _waiting(f, i, s, bus, T, G, A)
        return
    p = f[PE.est:PE.est + EKF_N]
    c = _constants(p)
    q, b = s[SE.q:SE.q + 4], s[SE.b:SE.b + 3]
    Pm = s[SE.P:SE.P + 36].reshape((6, 6))
    R = s[SE.R:SE.R + 9].reshape((3, 3))
    M = s[SE.M:SE.M + 9].reshape((3, 3))
    MC = s[SE.MC:SE.MC + 9].reshape((3, 3))
    T1 = s[SE.T1:SE.T1 + 9].reshape((3, 3))
    PH = s[SE.PH:SE.PH + 18].reshape((6, 3))
    K = s[SE.K:SE.K + 18].reshape((6, 3))
    Sm = s[SE.Sm:SE.Sm + 9].reshape((3, 3))
    dx, glp, alp, fl = (s[SE.dx:SE.dx + 6], s[SE.glp:SE.glp + 3], s[SE.alp:SE.alp + 3],
                        s[SE.fl:SE.fl + 37])
    cr = SE.carry
    if start:
        n0 = _start_rows(f, s, T, A, A0, rows)
        s[cr] = _start(T[:n0], GM[:n0], A0[:n0], p, q, Pm, R, glp, alp, fl)
        s[S.qo], s[S.qo + 1], s[S.qo + 2], s[S.qo + 3] = q[0], q[1], q[2], q[3]
        s[S.started] = 1.0
    g, rest_time, peak, gated, aligned = s[cr], s[cr + 1], s[cr + 2], s[cr + 3], s[cr + 4] != 0.0
    for j in range(rows):
        prev = T[j - 1] if j > 0 else (T[0] if start else s[S.tprev])
        dt = T[j] - prev
        _correct(f, i, s, bus, k, T, G, A, A0, GM, j, dt, start and j == 0, not start,
                 b[0], b[1], b[2])
        g, rest_time, peak, gated, aligned = _ekf_sample(
            q, b, Pm, R, M, MC, T1, PH, K, Sm, dx, glp, alp, fl, GM[j, 0], GM[j, 1], GM[j, 2],
            A0[j, 0], A0[j, 1], A0[j, 2], dt, T[j] - s[S.t0], H[j], g, rest_time, peak, gated,
            aligned, c)
        _corrected(f, s, q[0], q[1], q[2], q[3])
    s[cr], s[cr + 1], s[cr + 2], s[cr + 3] = g, rest_time, peak, gated
    s[cr + 4] = 1.0 if aligned else 0.0
    s[S.tprev] = T[rows - 1]
    j = rows - 1
    _output(i, bus, q[0], q[1], q[2], q[3], G[j, 0] - b[0], G[j, 1] - b[1], G[j, 2] - b[2],
            math.sqrt(max(Pm[0, 0], Pm[1, 1])), math.sqrt(Pm[2, 2]) if aligned else np.pi)


@step_kernel
def mahony_loop_step(f, i, s, bus, k):
    """``mahony`` on the base IMU: the replay kernel's sample step, per update."""
    T, G, A, A0, H, TH, GM = _buffers(i, s)
    rows, start = _collect(f, i, s, bus, k, T, G, A, H, TH, GM)
    if rows == 0:
        _waiting(f, i, s, bus, T, G, A)
        return
    kp, ki, init_time = f[PM.est], f[PM.est + 1], f[PM.est + 2]
    kp_h, ki_h = f[PM.est + 3], f[PM.est + 4]
    q = s[SM.q:SM.q + 4]
    R = s[SM.R:SM.R + 9].reshape((3, 3))
    if start:
        n0 = _start_rows(f, s, T, A, A0, rows)
        _tilt_init(T[:n0], A0[:n0], init_time, q)
        s[S.qo], s[S.qo + 1], s[S.qo + 2], s[S.qo + 3] = q[0], q[1], q[2], q[3]
        s[S.started] = 1.0
    bi0, bi1, bi2 = s[SM.bi], s[SM.bi + 1], s[SM.bi + 2]
    aligned = s[SM.aligned] != 0.0
    for j in range(rows):
        prev = T[j - 1] if j > 0 else (T[0] if start else s[S.tprev])
        dt = T[j] - prev
        _correct(f, i, s, bus, k, T, G, A, A0, GM, j, dt, start and j == 0, not start,
                 -bi0, -bi1, -bi2)
        bi0, bi1, bi2 = _mahony_sample(q, R, GM[j, 0], GM[j, 1], GM[j, 2], A0[j, 0], A0[j, 1],
                                       A0[j, 2], dt, kp, ki, bi0, bi1, bi2)
        if np.isfinite(H[j]):
            aligned, bi0, bi1, bi2 = _mahony_heading(q, R, H[j], TH[j], aligned, kp_h, ki_h,
                                                     bi0, bi1, bi2)
        _corrected(f, s, q[0], q[1], q[2], q[3])
    s[SM.bi], s[SM.bi + 1], s[SM.bi + 2] = bi0, bi1, bi2
    s[SM.aligned] = 1.0 if aligned else 0.0
    s[S.tprev] = T[rows - 1]
    j = rows - 1
    age = T[j] - s[S.t0]
    st = math.hypot(f[P.sigma], f[P.sigma + 2] * math.exp(-0.5 * kp * age))
    # its heading is the yaw of its tilted attitude: the tilt's error leaks into it
    sh = math.hypot(math.hypot(f[P.sigma + 1], f[P.sigma + 3] * math.exp(-0.5 * kp_h * age)), st)
    _output(i, bus, q[0], q[1], q[2], q[3], G[j, 0] + bi0, G[j, 1] + bi1, G[j, 2] + bi2,
            st, sh if aligned else np.pi)


@step_kernel
def tilt_loop_step(f, i, s, bus, k):
    """``tilt-complementary`` on the base IMU: the replay kernel's sample step, per update."""
    T, G, A, A0, H, TH, GM = _buffers(i, s)
    rows, start = _collect(f, i, s, bus, k, T, G, A, H, TH, GM)
    if rows == 0:
        _waiting(f, i, s, bus, T, G, A)
        return
    tau, heading_tau, init_time = f[PT.est], f[PT.est + 1], f[PT.est + 2]
    e = s[ST.e:ST.e + 4]
    if start:
        n0 = _start_rows(f, s, T, A, A0, rows)
        e[0], e[1] = _tilt_angles(T[:n0], A0[:n0], init_time)
        s[S.qo], s[S.qo + 1], s[S.qo + 2], s[S.qo + 3] = _quat_of_euler(e[0], e[1], e[2])
        s[S.started] = 1.0
    for j in range(rows):
        prev = T[j - 1] if j > 0 else (T[0] if start else s[S.tprev])
        dt = T[j] - prev
        _correct(f, i, s, bus, k, T, G, A, A0, GM, j, dt, start and j == 0, not start,
                 0.0, 0.0, 0.0)
        _tilt_sample(e, GM[j, 0], GM[j, 1], GM[j, 2], A0[j, 0], A0[j, 1], A0[j, 2], dt, H[j],
                     TH[j], tau, heading_tau)
        qw, qx, qy, qz = _quat_of_euler(e[0], e[1], e[2])
        _corrected(f, s, qw, qx, qy, qz)
    s[S.tprev] = T[rows - 1]
    j = rows - 1
    _output(i, bus, s[S.qo], s[S.qo + 1], s[S.qo + 2], s[S.qo + 3], G[j, 0], G[j, 1], G[j, 2],
            f[P.sigma], f[P.sigma + 1] if e[3] != 0.0 else np.pi)


# ----------------------------------------------------------------------------------------------
# Configuration and build


class AttitudeLoopConfig(Section):
    """An attitude estimator on a base IMU: the sensors it reads and its installation."""

    rate_hz: Positive | None = None  # default: the gyro's rate
    gyro: str | None = None  # a base gyro: [sensors.<gyro>] type = "gyro", mount = "base"
    accel: str | None = None  # a base accelerometer: type = "accelerometer", mount = "base"
    heading: str | None = None  # optional heading aid: type = "compass", mount = "base"
    gnss: str | None = None  # optional GNSS velocity: type = "gnss"
    lever_arm_m: Vec3 | None = None  # the IMU's position, vehicle axes; default the accel's
    lever_arm_compensation: bool = True
    lever_filter_s: Positive = 1.0  # world-frame low-pass of the corrected specific force
    start_window_s: Positive = 1.0  # with a correction: the start's gyro-turned window
    gyro_trapezoid: bool = True  # integrate (ω_{k−1} + ω_k)/2 over a step (a sampled gyro)
    params: dict[str, float] = {}  # the estimator's parameters by name (SI), over the defaults

    @field_validator("params")
    @classmethod
    def _known(cls, value):
        name = cls.model_fields["type"].default
        known = {f for f in PARAMS[name].__dataclass_fields__}
        for key in value:
            if key not in known:
                raise ValueError(f"unknown parameter {key!r} of {name} (known: "
                                 f"{', '.join(sorted(known))})")
        return value


class EkfLoopConfig(AttitudeLoopConfig):
    """``attitude-ekf`` in the loop (parameters: :class:`~.params.EkfParams`)."""

    type: Literal["attitude-ekf"] = "attitude-ekf"


class MahonyLoopConfig(AttitudeLoopConfig):
    """``mahony`` in the loop (parameters: :class:`~.params.MahonyParams`)."""

    type: Literal["mahony"] = "mahony"


class TiltLoopConfig(AttitudeLoopConfig):
    """``tilt-complementary`` in the loop (parameters: :class:`~.params.TiltComplementaryParams`)."""

    type: Literal["tilt-complementary"] = "tilt-complementary"


_KINDS = {"gyro": ("gyro", True), "accel": ("accelerometer", True),
          "heading": ("compass", True), "gnss": ("gnss", False)}
"""Config key → (the sensor type it must name, whether it must be mounted on the base)."""


def _sensor(cfg, ctx, key: str, required: bool):
    name = getattr(cfg, key)
    kind, base = _KINDS[key]
    if name is None:
        if required:
            mount = ', mount = "base"' if base else ""
            raise WorkbenchError(f"{ctx.where}.{key}: required: the name of a {kind} sensor "
                                 f'([sensors.<name>] type = "{kind}"{mount})')
        return None
    sensor = ctx.sensor_config(name)
    if sensor is None:
        raise WorkbenchError(f"{ctx.where}.{key}: no sensor named {name!r} in this scenario (add "
                             f"[sensors.{name}])")
    if getattr(sensor, "type", None) != kind:
        raise WorkbenchError(f"{ctx.where}.{key}: sensor {name!r} is a {sensor.type!r}, not a "
                             f"{kind!r}")
    if base and getattr(sensor, "mount", "base") != "base":
        raise WorkbenchError(f"{ctx.where}.{key}: sensor {name!r} must be mounted on the base "
                             f"(mount = \"base\")")
    return sensor


def derived_params(cfg, ctx):
    """The estimator's parameters (derived from the declared sensor specs, then ``params``) and
    the 1σ of tilt and heading it declares (:func:`~.defaults.declared_sigma`)."""
    gyro = _sensor(cfg, ctx, "gyro", True)
    accel = _sensor(cfg, ctx, "accel", True)
    heading = _sensor(cfg, ctx, "heading", False)
    gnss = _sensor(cfg, ctx, "gnss", False)
    lever = lever_arm(cfg, accel)
    rate = cfg.rate_hz or gyro.rate_hz
    fig = sensor_figures(gyro, accel, heading, gnss, lever=lever if cfg.lever_arm_compensation
                         else (0.0, 0.0, 0.0), rate_hz=rate, filter_s=cfg.lever_filter_s)
    values = {**DEFAULTS[cfg.type](fig), **cfg.params}
    try:
        params = make_params(cfg.type, values)
    except ParameterError as exc:
        raise WorkbenchError(f"{ctx.where}.params: {exc}") from None
    return params, declared_sigma(cfg.type, fig, params)


def lever_arm(cfg, accel) -> tuple[float, float, float]:
    """The lever arm the filter compensates: its own key, else the accelerometer's declared one."""
    return tuple(cfg.lever_arm_m if cfg.lever_arm_m is not None else accel.lever_arm_m)


def _build(cfg, ctx) -> Model:
    params, sigma = derived_params(cfg, ctx)
    gyro = ctx.sensor_config(cfg.gyro)
    accel = ctx.sensor_config(cfg.accel)
    heading = _sensor(cfg, ctx, "heading", False)
    gnss = _sensor(cfg, ctx, "gnss", False)
    every = ctx.every(cfg.rate_hz if cfg.rate_hz is not None else gyro.rate_hz)
    dt = every * ctx.dt
    init_time = params.init_time
    n_state = {"attitude-ekf": EKF_SPEC, "mahony": MAHONY_SPEC,
               "tilt-complementary": TILT_SPEC}[cfg.type].state.size
    lever = lever_arm(cfg, accel)
    comp = cfg.lever_arm_compensation and any(v != 0.0 for v in lever)
    corr = comp or gnss is not None
    window = max(init_time, cfg.start_window_s) if corr else init_time
    cap = int(math.floor(window / dt + 1e-9)) + 3
    n_lat = 0 if gnss is None else int(round(gnss.latency_s / dt))
    return Model(params={"plant_dt": ctx.dt, "init_time": init_time, "window": window,
                         "lever": lever, "comp": float(comp), "corr": float(corr),
                         "cf": -math.expm1(-dt / cfg.lever_filter_s),
                         "gnss_lever": (0.0, 0.0, 0.0) if gnss is None else gnss.lever_arm_m,
                         "h_every": 1.0 if heading is None else ctx.every(heading.rate_hz,
                                                                          "heading"),
                         "g_every": 1.0 if gnss is None else ctx.every(gnss.rate_hz, "gnss"),
                         "trap": float(cfg.gyro_trapezoid), "sigma": sigma,
                         "est": params.array()},
                 ints={"cap": cap, "buf": n_state, "gring": n_state + BUF_WIDTH * cap,
                       "nlg": n_lat},
                 state={"htick": -1.0, "gtick": -1.0, "qo": (1.0, 0.0, 0.0, 0.0)},
                 state_tail=np.zeros(BUF_WIDTH * cap + 3 * max(n_lat, 1)), every=every)


@ESTIMATORS.register("attitude-ekf", EkfLoopConfig, EKF_SPEC, ekf_loop_step,
                     "attitude EKF on a base IMU (gyro + accel, lever arm; heading, GNSS aids)")
def build_ekf(cfg: EkfLoopConfig, ctx) -> Model:
    return _build(cfg, ctx)


@ESTIMATORS.register("mahony", MahonyLoopConfig, MAHONY_SPEC, mahony_loop_step,
                     "Mahony complementary filter on a base IMU (lever arm; heading, GNSS aids)")
def build_mahony(cfg: MahonyLoopConfig, ctx) -> Model:
    return _build(cfg, ctx)


@ESTIMATORS.register("tilt-complementary", TiltLoopConfig, TILT_SPEC, tilt_loop_step,
                     "first-order complementary tilt filter on a base IMU (lever arm; aids)")
def build_tilt(cfg: TiltLoopConfig, ctx) -> Model:
    return _build(cfg, ctx)
