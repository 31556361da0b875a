"""``kalman``: a per-axis Kalman filter (angle, rate, gyro bias) on encoder + gyro.

Three independent filters in filterpy's recursion (:mod:`estimators.axis`), one per axis; inputs
and outputs in :mod:`estimators._joint`. The axes share one design, so one covariance / gain
sequence serves all three; it is frozen at the steady-state gain once the Riccati recursion has
converged to round-off (:data:`estimators.axis.STEADY_TOL`), after which a step is the state
update alone.
"""

from __future__ import annotations

from typing import Literal

import numba as nb
import numpy as np

from estimators._joint import INPUTS, OUTPUTS, SCORED, JointInputs, joint_measurements, period
from estimators.axis import (
    STEADY_STEPS,
    STEADY_TOL,
    design_kalman,
    kalman_covariance_flat,
    kalman_state,
)
from workbench.components import ESTIMATORS, STEP_SIGNATURE, Fields, Model, Spec
from workbench.components.schema import NonNegative, Positive, rad
from workbench.models.kinematics_nb import DH_SIZE


class KalmanConfig(JointInputs):
    """Per-axis Kalman filter (angle, rate, gyro bias) on encoder + gyro."""

    type: Literal["kalman"] = "kalman"
    angle_noise_deg: Positive = 0.003  # encoder: about one LSB of a 16-bit encoder / √12
    rate_noise_deg_s: Positive = 0.05  # per sample, the gyro's white noise at its rate
    accel_psd_deg2_s3: Positive = 2000.0  # how hard the axis may be driven (random-walk rate)
    bias_walk_deg_s_sqrt_s: NonNegative = 0.002


SPEC = Spec(params=Fields(dh=DH_SIZE, F=9, Q=9, H=6, R=4, dt=1),
            state=Fields(x=9, P=9, init=1, K=6, steady=1),
            inputs=INPUTS, outputs=OUTPUTS, scored=SCORED)
"""The design ``F, Q, H, R`` (row-major, one for the three axes); the state: ``x`` (3 axes × 3),
the shared covariance ``P``, an initialised flag, the shared gain ``K`` and the count of
converged covariance steps."""
P, S, I = SPEC.P, SPEC.S, SPEC.I


@nb.njit(STEP_SIGNATURE, cache=True)
def kalman_step(f, i, s, bus, k):
    """Three independent filters, filterpy's recursion, one shared gain sequence."""
    z_angle, z_rate = joint_measurements(f, P.dh, i, I.encoder, I.gyro, I.base_gyro, bus)
    if s[S.steady] < STEADY_STEPS:
        F, Q = f[P.F:P.F + 9], f[P.Q:P.Q + 9]  # flat views: no copies
        H, R = f[P.H:P.H + 6], f[P.R:P.R + 4]
        Pk, K = s[S.P:S.P + 9], s[S.K:S.K + 6]
        converged = kalman_covariance_flat(Pk, F, Q, H, R, K) <= STEADY_TOL
        s[S.steady] = s[S.steady] + 1.0 if converged else 0.0
    out = i[I.out]
    first = s[S.init] == 0.0
    var = s[S.P]
    for a in range(3):
        o = S.x + 3 * a
        if first:
            s[o], s[o + 1], s[o + 2] = z_angle[a], z_rate[a], 0.0
        x0, x1, x2 = kalman_state(s[o], s[o + 1], s[o + 2], s, S.K, f, P.F, f, P.H,
                                  z_angle[a], z_rate[a])
        s[o], s[o + 1], s[o + 2] = x0, x1, x2
        bus[out + a], bus[out + 3 + a], bus[out + 6 + a] = x0, x1, x2
        bus[out + 9 + a] = var
    s[S.init] = 1.0


@ESTIMATORS.register("kalman", KalmanConfig, SPEC, kalman_step,
                     "per-axis Kalman filter on encoder + gyro")
def build_kalman(cfg: KalmanConfig, ctx) -> Model:
    every, dt = period(cfg, ctx)
    d = design_kalman(dt, rad(cfg.angle_noise_deg), rad(cfg.rate_noise_deg_s),
                      rad(1.0) ** 2 * cfg.accel_psd_deg2_s3, rad(cfg.bias_walk_deg_s_sqrt_s))
    return Model(params={"dh": ctx.plant.dh_array, "F": d.F, "Q": d.Q, "H": d.H, "R": d.R,
                         "dt": dt},
                 state={"P": np.asarray(d.P0)}, every=every)
