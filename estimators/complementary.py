"""``complementary``: a per-axis complementary filter, the gyro above the crossover and the encoder
below it, with an integrator on the angle residual that learns the gyro bias
(:func:`estimators.axis.complementary_step`); inputs and outputs in :mod:`estimators._joint`.
"""

from __future__ import annotations

import math
from typing import Literal

from estimators._joint import (
    FDIR,
    FDIR_STATE,
    FP,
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
from estimators._specs import gyro_sample_noise
from estimators.axis import complementary_gain, complementary_step
from workbench.components import ESTIMATORS, Fields, Model, Spec, step_kernel
from workbench.components.schema import NonNegative, Positive
from workbench.models.kinematics_nb import DH_SIZE


class ComplementaryConfig(JointInputs):
    """Per-axis complementary filter: gyro above the crossover, encoder below."""

    type: Literal["complementary"] = "complementary"
    crossover_hz: Positive = 2.0
    bias_gain: NonNegative = 0.2  # 1/s: integrator on the angle residual that learns the bias


SPEC = Spec(params=Fields(dh=DH_SIZE, dt=1, blend=1, bias_gain=1, fdir=FDIR.size),
            state=Fields(x=9, init=1, fdir=FDIR_STATE.size), inputs=INPUTS, outputs=OUTPUTS,
            scored=SCORED)
"""The blend ``a`` of :func:`~estimators.axis.complementary_gain`, the bias gain and the fault
detection's parameters; the state: (angle, —, bias) per axis, an initialised flag and the fault
detection's state (its frozen-gyro check: a gyro found frozen or saturated is left out and the
encoder alone gives the angle, its difference the rate)."""
P, S, I = SPEC.P, SPEC.S, SPEC.I


@step_kernel
def complementary_step_(f, i, s, bus, k):
    """Three independent complementary filters."""
    z_angle, z_rate = joint_measurements(f, P.dh, P.fdir + FP.half, i, I.encoder, I.gyro,
                                         I.base_gyro, bus)
    gyro_ok = gyro_frozen(f, P.fdir, s, S.fdir, i, I.gyro, I.base_gyro, bus, k)
    out = i[I.out]
    for a in range(3):
        if s[S.init] == 0.0:
            s[S.x + 3 * a], s[S.x + 3 * a + 2] = z_angle[a], 0.0
        if gyro_ok:
            theta, bias = complementary_step(s[S.x + 3 * a], s[S.x + 3 * a + 2], z_angle[a],
                                             z_rate[a], f[P.blend], f[P.dt], f[P.bias_gain])
            rate = z_rate[a] - bias
        else:  # the gyro left out: the encoder alone, its difference as the rate
            theta, bias = z_angle[a], s[S.x + 3 * a + 2]
            rate = (theta - s[S.x + 3 * a]) / f[P.dt]
        s[S.x + 3 * a], s[S.x + 3 * a + 2] = theta, bias
        bus[out + a], bus[out + 3 + a], bus[out + 6 + a] = theta, rate, bias
        bus[out + 9 + a] = 0.0
    bus[out + 12] = 1.0 if gyro_ok else 0.0
    bus[out + 13] = 1.0
    s[S.init] = 1.0


@ESTIMATORS.register("complementary", ComplementaryConfig, SPEC, complementary_step_,
                     "per-axis complementary filter on encoder + gyro")
def build_complementary(cfg: ComplementaryConfig, ctx) -> Model:
    every, dt = period(cfg, ctx)
    gyros = [g for g in (ctx.sensor_config(cfg.gyro),
                         ctx.sensor_config(cfg.base_gyro) if cfg.base_gyro else None)
             if g is not None and g.type == "gyro"]
    rate_sigma = math.sqrt(sum(gyro_sample_noise(g) ** 2 for g in gyros))
    return Model(params={"dh": ctx.plant.dh_array, "dt": dt,
                         "blend": complementary_gain(cfg.crossover_hz, dt),
                         "bias_gain": cfg.bias_gain,
                         "fdir": FDIR.pack(fdir_params(cfg, ctx, dt, rate_sigma))},
                 every=every, health={k: v for k, v in health(cfg).items() if k == "health_gyro"})
