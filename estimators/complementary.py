"""``complementary``: a per-axis complementary filter, the gyro above the crossover and the encoder
below it, with an integrator on the angle residual that learns the gyro bias
(:func:`estimators.axis.complementary_step`); inputs and outputs in :mod:`estimators._joint`.
"""

from __future__ import annotations

from typing import Literal

import numba as nb

from estimators._joint import INPUTS, OUTPUTS, SCORED, JointInputs, joint_measurements, period
from estimators.axis import complementary_gain, complementary_step
from workbench.components import ESTIMATORS, STEP_SIGNATURE, Fields, Model, Spec
from workbench.components.schema import NonNegative, Positive
from workbench.models.kinematics_nb import DH_SIZE


class ComplementaryConfig(JointInputs):
    """Per-axis complementary filter: gyro above the crossover, encoder below."""

    type: Literal["complementary"] = "complementary"
    crossover_hz: Positive = 2.0
    bias_gain: NonNegative = 0.2  # 1/s: integrator on the angle residual that learns the bias


SPEC = Spec(params=Fields(dh=DH_SIZE, dt=1, blend=1, bias_gain=1),
            state=Fields(x=9, init=1), inputs=INPUTS, outputs=OUTPUTS, scored=SCORED)
"""The blend ``a`` of :func:`~estimators.axis.complementary_gain` and the bias gain; the state:
(angle, —, bias) per axis and an initialised flag."""
P, S, I = SPEC.P, SPEC.S, SPEC.I


@nb.njit(STEP_SIGNATURE, cache=True)
def complementary_step_(f, i, s, bus, k):
    """Three independent complementary filters."""
    z_angle, z_rate = joint_measurements(f, P.dh, i, I.encoder, I.gyro, I.base_gyro, bus)
    out = i[I.out]
    for a in range(3):
        if s[S.init] == 0.0:
            s[S.x + 3 * a], s[S.x + 3 * a + 2] = z_angle[a], 0.0
        theta, bias = complementary_step(s[S.x + 3 * a], s[S.x + 3 * a + 2], z_angle[a],
                                         z_rate[a], f[P.blend], f[P.dt], f[P.bias_gain])
        s[S.x + 3 * a], s[S.x + 3 * a + 2] = theta, bias
        bus[out + a], bus[out + 3 + a], bus[out + 6 + a] = theta, z_rate[a] - bias, bias
        bus[out + 9 + a] = 0.0
    s[S.init] = 1.0


@ESTIMATORS.register("complementary", ComplementaryConfig, SPEC, complementary_step_,
                     "per-axis complementary filter on encoder + gyro")
def build_complementary(cfg: ComplementaryConfig, ctx) -> Model:
    every, dt = period(cfg, ctx)
    return Model(params={"dh": ctx.plant.dh_array, "dt": dt,
                         "blend": complementary_gain(cfg.crossover_hz, dt),
                         "bias_gain": cfg.bias_gain}, every=every)
