"""``midpoint``: the joint angles at the middle of the encoder count, the rates by difference."""

from typing import Literal

import numba as nb
import numpy as np

from workbench import AXES
from workbench.components import (ESTIMATORS, STEP_SIGNATURE, Fields, Input, Model, Output,
                                  Scored, Section, Spec)


class MidpointConfig(Section):
    type: Literal["midpoint"] = "midpoint"
    encoder: str = "encoder"  # the encoder sensor it reads
    counts_per_rev: int = 65536


SPEC = Spec(params=Fields(half_count=1, dt=1), state=Fields(last=3, init=1),
            inputs=[Input("encoder", 3, "sensors.{encoder}")],
            outputs=[Output(columns=[f"{g}_{a}" for g in ("angle", "rate") for a in AXES])],
            scored=[Scored("angle", "q", angle=True), Scored("rate", "qd")])
P, S, I = SPEC.P, SPEC.S, SPEC.I


@nb.njit(STEP_SIGNATURE, cache=True)
def midpoint_step(f, i, s, bus, k):
    for a in range(3):
        angle = bus[i[I.encoder] + a] + f[P.half_count]  # a counter reads floor(): half a count low
        rate = 0.0 if s[S.init] == 0.0 else (angle - s[S.last + a]) / f[P.dt]
        bus[i[I.out] + a], bus[i[I.out] + 3 + a], s[S.last + a] = angle, rate, angle
    s[S.init] = 1.0


@ESTIMATORS.register("midpoint", MidpointConfig, SPEC, midpoint_step, "encoder count midpoint")
def build(cfg, ctx):
    return Model(params={"half_count": np.pi / cfg.counts_per_rev, "dt": ctx.dt})
