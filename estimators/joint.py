"""The per-axis estimators as runner components: ``kalman`` and ``complementary``.

Inputs, from the bus (named sensors of the scenario):

- ``encoder``: joint angles (an ``encoder`` sensor);
- ``gyro``: a dish-mounted 3-axis gyro, and optionally ``base_gyro`` on the vehicle. The per-axis
  rate measurement is the joint-rate vector that explains the relative angular velocity,
  ``R_vd·ω_dish − ω_base = Σ z_j q̇_j`` (:func:`workbench.models.kinematics_nb.joint_rates`, evaluated at
  the encoder angles). Without a base gyro the vehicle's own rotation is taken as zero, which is
  right only for a static base.

Output slot ``estimator``: ``angle_<axis>``, ``rate_<axis>``, ``bias_<axis>`` (the rate
measurement's bias) and ``var_angle_<axis>`` (the filter's angle variance; 0 for the
complementary filter). The estimator reads sensor slots only, never the truth block, so replaying
a log reproduces its estimates bit for bit.
"""

from __future__ import annotations

from typing import Literal, Optional

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from estimators.axis import (STEADY_STEPS, STEADY_TOL, complementary_gain, complementary_step,
                             design_kalman, kalman_covariance_flat, kalman_state)
from workbench import AXES
from workbench.sim import bus as B
from workbench.errors import WorkbenchError
from workbench.models.kinematics_nb import DH_SIZE, chain_frames, solve_axes
from workbench.components.registry import ESTIMATORS
from workbench.sim.runner import Built
from workbench.scenario.schema import NonNegative, Positive, Section, rad

COLUMNS = ([f"angle_{a}" for a in AXES] + [f"rate_{a}" for a in AXES]
           + [f"bias_{a}" for a in AXES] + [f"var_angle_{a}" for a in AXES])

TRUTH = {"angle": "q", "rate": "qd"}
"""What the runner scores the estimates against (joint angles and rates)."""

# int params: bus offsets of encoder, dish gyro, base gyro (-1: none), output
I_ENC, I_GYRO, I_BASE, I_OUT = range(4)
# float params
F_DH = 0  # DH_SIZE (packed DH table)
F_KF = F_DH + DH_SIZE  # F(9) Q(9) H(6) R(4)
F_DT = F_KF + 28
F_A, F_BG = F_DT + 1, F_DT + 2  # complementary: blend, bias gain
N_F = F_DT + 3
# state: x (3 axes × 3), the shared covariance P (9), initialised flag, the shared gain K (6) and
# the count of converged covariance steps
S_X, S_P, S_INIT, S_K, S_STEADY = 0, 9, 18, 19, 25
N_S = 26


class _Inputs(Section):
    rate_hz: Optional[Positive] = None  # default: the plant rate
    encoder: str = "encoder"
    gyro: str = "gyro"
    base_gyro: Optional[str] = None


class KalmanConfig(_Inputs):
    """Per-axis Kalman filter (angle, rate, gyro bias) on encoder + gyro."""

    type: Literal["kalman"] = "kalman"
    angle_noise_deg: Positive = 0.003  # encoder: about one LSB of a 16-bit encoder / √12
    rate_noise_deg_s: Positive = 0.05  # per sample, the gyro's white noise at its rate
    accel_psd_deg2_s3: Positive = 2000.0  # how hard the axis may be driven (random-walk rate)
    bias_walk_deg_s_sqrt_s: NonNegative = 0.002


class ComplementaryConfig(_Inputs):
    """Per-axis complementary filter: gyro above the crossover, encoder below."""

    type: Literal["complementary"] = "complementary"
    crossover_hz: Positive = 2.0
    bias_gain: NonNegative = 0.2  # 1/s: integrator on the angle residual that learns the bias


@nb.njit(cache=True, inline="always")
def _inputs(f, i, bus):
    """Encoder angles and the gyro-derived joint rates, as scalars (no scratch, no views):
    ``R_vd·ω_dish − ω_base = Σ z_j q̇_j`` at the encoder angles."""
    e, g, b = i[I_ENC], i[I_GYRO], i[I_BASE]
    a0, a1, a2 = bus[e], bus[e + 1], bus[e + 2]
    R, z0, z1, z2 = chain_frames(f, F_DH, a0, a1, a2)
    w0, w1, w2 = bus[g], bus[g + 1], bus[g + 2]
    r0 = R[0] * w0 + R[1] * w1 + R[2] * w2
    r1 = R[3] * w0 + R[4] * w1 + R[5] * w2
    r2 = R[6] * w0 + R[7] * w1 + R[8] * w2
    if b >= 0:
        r0, r1, r2 = r0 - bus[b], r1 - bus[b + 1], r2 - bus[b + 2]
    return (a0, a1, a2), solve_axes(z0, z1, z2, r0, r1, r2)


@nb.njit(B.STEP_SIGNATURE, cache=True)
def kalman_component(f, i, s, bus, k):
    """Runner step of ``kalman``: three independent filters, filterpy's recursion.

    The axes share one design, so one covariance / gain sequence serves all three; it is frozen at
    the steady-state gain once the Riccati recursion has converged to round-off
    (:data:`estimators.axis.STEADY_TOL`), after which a step is the state update alone.
    """
    z_angle, z_rate = _inputs(f, i, bus)
    if s[S_STEADY] < STEADY_STEPS:
        F, Q = f[F_KF:F_KF + 9], f[F_KF + 9:F_KF + 18]  # flat views: no copies
        H, R = f[F_KF + 18:F_KF + 24], f[F_KF + 24:F_KF + 28]
        P, K = s[S_P:S_P + 9], s[S_K:S_K + 6]
        converged = kalman_covariance_flat(P, F, Q, H, R, K) <= STEADY_TOL
        s[S_STEADY] = s[S_STEADY] + 1.0 if converged else 0.0
    out = i[I_OUT]
    first = s[S_INIT] == 0.0
    var = s[S_P]
    for a in range(3):
        o = S_X + 3 * a
        if first:
            s[o], s[o + 1], s[o + 2] = z_angle[a], z_rate[a], 0.0
        x0, x1, x2 = kalman_state(s[o], s[o + 1], s[o + 2], s, S_K, f, F_KF, f, F_KF + 18,
                                  z_angle[a], z_rate[a])
        s[o], s[o + 1], s[o + 2] = x0, x1, x2
        bus[out + a], bus[out + 3 + a], bus[out + 6 + a] = x0, x1, x2
        bus[out + 9 + a] = var
    s[S_INIT] = 1.0


@nb.njit(B.STEP_SIGNATURE, cache=True)
def complementary_component(f, i, s, bus, k):
    """Runner step of ``complementary``."""
    z_angle, z_rate = _inputs(f, i, bus)
    out = i[I_OUT]
    for a in range(3):
        if s[S_INIT] == 0.0:
            s[S_X + 3 * a], s[S_X + 3 * a + 2] = z_angle[a], 0.0
        theta, bias = complementary_step(s[S_X + 3 * a], s[S_X + 3 * a + 2], z_angle[a],
                                         z_rate[a], f[F_A], f[F_DT], f[F_BG])
        s[S_X + 3 * a], s[S_X + 3 * a + 2] = theta, bias
        bus[out + a], bus[out + 3 + a], bus[out + 6 + a] = theta, z_rate[a] - bias, bias
        bus[out + 9 + a] = 0.0
    s[S_INIT] = 1.0


def _offset(ctx, sensor: str, field: str, size: int) -> int:
    try:
        slot = ctx.layout.get(f"sensors.{sensor}")
    except KeyError:
        raise WorkbenchError(f"estimator.{field}: no sensor named {sensor!r} in this scenario "
                             f"(add [sensors.{sensor}])") from None
    if slot.size != size:
        raise WorkbenchError(f"estimator.{field}: sensor {sensor!r} gives {slot.size} values, "
                             f"expected {size}")
    return slot.offset


def _common(cfg, ctx):
    """Offsets, rate and the float/int parameter arrays shared by both filters."""
    every = 1 if cfg.rate_hz is None else ctx.every(cfg.rate_hz, "estimator.rate_hz")
    sensors = (ctx.scenario.config.sensors or {})
    gyro_cfg = sensors.get(cfg.gyro)
    if gyro_cfg is not None and getattr(gyro_cfg, "mount", "dish") != "dish":
        raise WorkbenchError(f"estimator.gyro: sensor {cfg.gyro!r} must be mounted on the dish")
    i = np.array([_offset(ctx, cfg.encoder, "encoder", 3), _offset(ctx, cfg.gyro, "gyro", 3),
                  -1 if cfg.base_gyro is None else _offset(ctx, cfg.base_gyro, "base_gyro", 3),
                  ctx.layout.add("estimator", COLUMNS).offset], dtype=np.int64)
    f = np.zeros(N_F)
    f[F_DH:F_DH + DH_SIZE] = ctx.plant.dh_array
    f[F_DT] = every * ctx.dt
    return every, f, i


@ESTIMATORS.register("kalman", KalmanConfig, "per-axis Kalman filter on encoder + gyro")
def build_kalman(cfg: KalmanConfig, ctx) -> Built:
    every, f, i = _common(cfg, ctx)
    d = design_kalman(f[F_DT], rad(cfg.angle_noise_deg), rad(cfg.rate_noise_deg_s),
                      rad(1.0) ** 2 * cfg.accel_psd_deg2_s3, rad(cfg.bias_walk_deg_s_sqrt_s))
    f[F_KF:F_KF + 28] = np.concatenate([d.F.ravel(), d.Q.ravel(), d.H.ravel(), d.R.ravel()])
    s = np.zeros(N_S)
    s[S_P:S_P + 9] = d.P0.ravel()
    return Built("kalman", kalman_component, f, i, s, every, [ctx.layout.get("estimator")],
                 truth=TRUTH)


@ESTIMATORS.register("complementary", ComplementaryConfig,
                     "per-axis complementary filter on encoder + gyro")
def build_complementary(cfg: ComplementaryConfig, ctx) -> Built:
    every, f, i = _common(cfg, ctx)
    f[F_A] = complementary_gain(cfg.crossover_hz, f[F_DT])
    f[F_BG] = cfg.bias_gain
    return Built("complementary", complementary_component, f, i, np.zeros(N_S), every,
                 [ctx.layout.get("estimator")], truth=TRUTH)

