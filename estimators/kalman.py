"""``kalman``: a per-axis Kalman filter (angle, rate, gyro bias) on encoder + gyro.

Three independent filters in filterpy's recursion (:mod:`estimators.axis`), one per axis; inputs
and outputs in :mod:`estimators._joint`. The axes share one design, so one covariance / gain
sequence serves all three; it is frozen at the steady-state gain once the Riccati recursion has
converged to round-off (:data:`estimators.axis.STEADY_TOL`), after which a step is the state
update alone. A slowly learnt bias (a good gyro's small bias walk) keeps the recursion moving for
minutes; after :data:`SETTLE_S` of it the filter takes the steady-state gain of the algebraic
Riccati equation (:func:`scipy.linalg.solve_discrete_are`) — where the recursion is heading —
and stops paying for the covariance every step.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from estimators._joint import (
    FDIR,
    FDIR_STATE,
    FP,
    FS,
    INPUTS,
    OUTPUTS,
    SCORED,
    JointInputs,
    fdir_params,
    gyro_frozen,
    health,
    joint_measurements,
    period,
)
from estimators._riccati import steady_state
from estimators._specs import encoder_quantisation, gyro_bias_sigma, gyro_noise, gyro_sample_noise
from estimators.axis import (
    STEADY_STEPS,
    STEADY_TOL,
    design_kalman,
    kalman_covariance_flat,
)
from workbench.components import ESTIMATORS, Fields, Model, Spec, step_kernel
from workbench.components.schema import NonNegative, Positive, rad
from workbench.models.kinematics_nb import DH_SIZE


class KalmanConfig(JointInputs):
    """Per-axis Kalman filter (angle, rate, gyro bias) on encoder + gyro. The noise keys default
    to what the sensors declare (:mod:`estimators._specs`)."""

    type: Literal["kalman"] = "kalman"
    angle_noise_deg: Positive | None = None  # default: the encoder's count/√12
    rate_noise_deg_s: Positive | None = None  # default: the gyros' white noise per sample
    accel_psd_deg2_s3: Positive = 2.0  # how hard the axis may be driven (PSD of a white angular acceleration)
    bias_walk_deg_s_sqrt_s: NonNegative | None = None  # default: the gyros' bias instability
    initial_bias_deg_s: NonNegative | None = None  # default: the gyros' turn-on repeatability


SETTLE_S = 1.0
"""How long the Riccati recursion runs at most before the steady-state gain is taken [s]."""
SPEC = Spec(params=Fields(dh=DH_SIZE, F=9, Q=9, H=6, R=4, dt=1, K_angle=2, K_steady=6,
                          settle=1, fdir=FDIR.size),
            state=Fields(x=9, P=9, init=1, K=6, steady=1, fdir=FDIR_STATE.size, steps=1),
            inputs=INPUTS, outputs=OUTPUTS, scored=SCORED)
"""The design ``F, Q, H, R`` (row-major, one for the three axes), the steady-state gain of the
angle measurement alone (angle, rate) and the fault detection's parameters; the state: ``x`` (3
axes × 3), the shared covariance ``P``, an initialised flag, the shared gain ``K``, the count of
converged covariance steps and the fault detection's state."""
P, S, I = SPEC.P, SPEC.S, SPEC.I


@step_kernel
def kalman_step(f, i, s, bus, k):
    """Three independent filters, filterpy's recursion, one shared gain sequence; the
    measurements the fault detection leaves out are left out of the update."""
    z_angle, z_rate = joint_measurements(f, P.dh, P.fdir + FP.half, i, I.encoder, I.gyro,
                                         I.base_gyro, bus)
    gyro_ok = gyro_frozen(f, P.fdir, s, S.fdir, i, I.gyro, I.base_gyro, bus, k)
    if s[S.steady] < STEADY_STEPS:
        F, Q = f[P.F:P.F + 9], f[P.Q:P.Q + 9]  # flat views: no copies
        H, R = f[P.H:P.H + 6], f[P.R:P.R + 4]
        Pk, K = s[S.P:S.P + 9], s[S.K:S.K + 6]
        converged = kalman_covariance_flat(Pk, F, Q, H, R, K) <= STEADY_TOL
        s[S.steady] = s[S.steady] + 1.0 if converged else 0.0
        s[S.steps] += 1.0
        if s[S.steps] >= f[P.settle]:  # still learning the bias: take where it is heading
            for j in range(6):
                s[S.K + j] = f[P.K_steady + j]
            s[S.steady] = STEADY_STEPS
    out = i[I.out]
    first = s[S.init] == 0.0
    var = s[S.P]
    check = f[P.fdir + FP.enabled] == 1.0 and not first
    dt = f[P.dt]
    # the rate measurement against the prediction: a spike or a runaway is not used. Only once
    # the filter's rate is known well within the gate (6σ), and not on the first sample of a gyro
    # back from a fault (its rate estimate has coasted on the encoder alone: the gyro re-sets it)
    back = gyro_ok and s[S.fdir + FS.was_bad] == 1.0
    s[S.fdir + FS.was_bad] = 0.0 if gyro_ok else 1.0
    if back:
        for a in range(3):
            s[S.x + 3 * a + 1] = z_rate[a] - s[S.x + 3 * a + 2]
    spike = False
    if check and gyro_ok and not back:
        settled = 6.0 * math.sqrt(s[S.P + 4])
        for a in range(3):
            o = S.x + 3 * a
            gate = f[P.fdir + FP.rate_gate + a]
            if settled < gate and abs(z_rate[a] - (s[o + 1] + s[o + 2])) > gate:
                spike = True
        r = S.fdir + FS.rate_rejected
        s[r] = s[r] + 1.0 if spike else 0.0
        if s[r] >= f[P.fdir + FP.persist]:
            s[S.fdir + FS.bad] = f[P.fdir + FP.holdoff]  # a gyro that keeps disagreeing
    use_rate = gyro_ok and not spike
    encoder_ok = 1.0
    for a in range(3):
        o = S.x + 3 * a
        if first:
            s[o], s[o + 1], s[o + 2] = z_angle[a], z_rate[a], 0.0
        x0, x1, x2 = s[o], s[o + 1], s[o + 2]
        p0, p1, p2 = x0 + dt * x1, x1, x2  # F: constant rate, constant bias
        y0 = z_angle[a] - p0
        use_angle = True
        e = S.fdir + FS.enc_rejected + a
        if check and use_rate and abs(y0) > f[P.fdir + FP.angle_gate]:
            s[e] += 1.0  # an encoder jump the gyro does not see: coast on the gyro, a while
            use_angle = s[e] > f[P.fdir + FP.realign]
            if use_angle:
                s[e] = 0.0  # persistently off: it is the estimate, take the encoder again
        else:
            s[e] = 0.0
        if use_rate and use_angle:
            y1 = z_rate[a] - (p1 + p2)
            K = S.K
            x0, x1, x2 = (p0 + s[K] * y0 + s[K + 1] * y1, p1 + s[K + 2] * y0 + s[K + 3] * y1,
                          p2 + s[K + 4] * y0 + s[K + 5] * y1)
        elif use_angle:  # no gyro: the encoder alone (its steady-state gain), the bias held
            x0, x1, x2 = p0 + f[P.K_angle] * y0, p1 + f[P.K_angle + 1] * y0, p2
        else:  # no encoder: dead reckoning on the gyro
            encoder_ok = 0.0
            x0, x1, x2 = p0, z_rate[a] - p2, p2
        s[o], s[o + 1], s[o + 2] = x0, x1, x2
        bus[out + a], bus[out + 3 + a], bus[out + 6 + a] = x0, x1, x2
        bus[out + 9 + a] = var
    bus[out + 12] = 1.0 if use_rate else 0.0
    bus[out + 13] = encoder_ok
    s[S.init] = 1.0


def angle_only_gain(d, dt: float) -> np.ndarray:
    """The steady-state gain (angle, rate) of the angle measurement alone: the ``[θ, ω]`` part of
    the design (without the gyro the bias is unobservable and held), from
    :func:`estimators._riccati.steady_state` (scipy's DARE, memoised)."""
    F2 = np.asarray(d.F)[:2, :2]
    Q2 = np.asarray(d.Q)[:2, :2]
    H = np.array([[1.0, 0.0]])
    R = np.asarray(d.R)[:1, :1]
    return steady_state(F2, H, Q2, R)[1][:, 0].copy()


def steady_gain(d) -> np.ndarray:
    """The steady-state gain (3×2, row-major) of the design: the algebraic Riccati equation's."""
    return steady_state(d.F, d.H, d.Q, d.R)[1].ravel().copy()


def innovation_lag(d, dt: float, K=None) -> float:
    """The rate innovation a constant acceleration ``a`` settles at in the steady-state filter,
    per unit ``a`` [s]: the error ``e = x − x̂`` obeys ``e⁺ = (I − KH)(F e + w)`` with ``w = a·[½dt²,
    dt, 0]``, so ``e* = (I − (I − KH)F)⁻¹(I − KH)w`` and the innovation is ``H(F e* + w)``."""

    F, H = np.asarray(d.F), np.asarray(d.H)
    K = (steady_gain(d) if K is None else np.asarray(K)).reshape(3, 2)
    A = np.eye(3) - K @ H
    w = np.array([0.5 * dt * dt, dt, 0.0])
    e = np.linalg.solve(np.eye(3) - A @ F, A @ w)
    return float(abs((H @ (F @ e + w))[1]))


def noise_from_specs(cfg: KalmanConfig, ctx) -> tuple[float, float, float, float]:
    """(angle noise [rad], rate noise per sample [rad/s], bias walk [rad/s/√s], initial bias
    [rad/s]): the keys given, else from the declared sensors (:mod:`estimators._specs`); the rate
    measurement is dish gyro − base gyro, so their noises add."""
    gyros = [g for g in (ctx.sensor_config(cfg.gyro),
                         ctx.sensor_config(cfg.base_gyro) if cfg.base_gyro else None)
             if g is not None and g.type == "gyro"]
    encoder = ctx.sensor_config(cfg.encoder)
    angle = (rad(cfg.angle_noise_deg) if cfg.angle_noise_deg is not None else
             encoder_quantisation(encoder) if encoder is not None and encoder.type == "encoder"
             else rad(0.003))
    floor = rad(1e-4)  # a noise-free sensor: the filter still needs a finite R
    rate = (rad(cfg.rate_noise_deg_s) if cfg.rate_noise_deg_s is not None else
            max(math.sqrt(sum(gyro_sample_noise(g) ** 2 for g in gyros)), floor))
    walk = (rad(cfg.bias_walk_deg_s_sqrt_s) if cfg.bias_walk_deg_s_sqrt_s is not None else
            max(math.sqrt(sum(gyro_noise(g)[1] ** 2 for g in gyros)), 1e-9))
    bias0 = (rad(cfg.initial_bias_deg_s) if cfg.initial_bias_deg_s is not None else
             max(math.sqrt(sum(gyro_bias_sigma(g) ** 2 for g in gyros)), 1e-6))
    return max(angle, 1e-9), rate, walk, bias0


@ESTIMATORS.register("kalman", KalmanConfig, SPEC, kalman_step,
                     "per-axis Kalman filter on encoder + gyro")
def build_kalman(cfg: KalmanConfig, ctx) -> Model:
    every, dt = period(cfg, ctx)
    angle, rate, walk, bias0 = noise_from_specs(cfg, ctx)
    d = design_kalman(dt, angle, rate, rad(1.0) ** 2 * cfg.accel_psd_deg2_s3, walk,
                      initial_bias_std=bias0)
    K = steady_gain(d)
    return Model(params={"dh": ctx.plant.dh_array, "F": d.F, "Q": d.Q, "H": d.H, "R": d.R,
                         "dt": dt, "K_angle": angle_only_gain(d, dt),
                         "K_steady": K, "settle": max(1.0, round(SETTLE_S / dt)),
                         "fdir": FDIR.pack(fdir_params(cfg, ctx, dt, rate,
                                                       innovation_lag(d, dt, K)))},
                 state={"P": np.asarray(d.P0)}, every=every, health=health(cfg))
