"""``encoder``: joint encoders (azimuth, cross-level, elevation), angles in rad on the bus::

    absolute:     out = floor((q + offset)·cpr/2π)·2π/cpr          (a multi-turn absolute reading)
    incremental:  out = offset + (floor(q·cpr/2π) − floor(q_0·cpr/2π))·2π/cpr  (reset at t=0)

``floor``, not rounding: a counter reads the last line it has passed, so the reading lags the angle
by half a count on average — an estimator should know.

``side = "motor"`` reads the motor side of the transmission (``motor_q``, referred to the load:
the motor shaft's angle over the gear ratio, so ``counts_per_rev`` is per load-side turn — a motor
encoder of n counts per motor turn through N:1 gives n·N); it needs ``[antenna.transmission]``.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from workbench import AXES
from workbench.components import SENSORS, Fields, Model, Output, Spec, bus as B, step_kernel
from workbench.components.schema import Positive, Section
from workbench.errors import WorkbenchError

Counts = Annotated[int, Field(ge=1)]


class EncoderConfig(Section):
    """Joint encoders (azimuth, cross-level, elevation); ``rate_hz`` default: every plant step."""

    type: Literal["encoder"] = "encoder"
    kind: Literal["absolute", "incremental"] = "absolute"
    counts_per_rev: tuple[Counts, Counts, Counts] = (65536, 65536, 65536)
    offset_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_hz: Positive | None = None
    side: Literal["load", "motor"] = "load"  # motor: the transmission's motor side


SPEC = Spec(params=Fields(cpr=3, res=3, offset=3), state=Fields(init=1, c0=3),
            ints=Fields(every=1, incremental=1, src=1),
            outputs=(Output(columns=AXES, unit="rad"),), reads_truth=True)
"""``cpr``: counts per radian, ``res``: radians per count, ``offset`` [rad]; state: the counts at
the first sample (incremental)."""
P, S, I = SPEC.P, SPEC.S, SPEC.I


@step_kernel
def encoder_step(f, i, s, bus, k):
    """Joint encoders: the angle quantised to whole counts (floor, as a counter reads)."""
    out = i[I.out]
    for c in range(3):
        q = bus[i[I.src] + c]
        if i[I.incremental] == 0:
            bus[out + c] = math.floor((q + f[P.offset + c]) * f[P.cpr + c]) * f[P.res + c]
        else:
            n = math.floor(q * f[P.cpr + c])
            if s[S.init] == 0.0:
                s[S.c0 + c] = n
            bus[out + c] = f[P.offset + c] + (n - s[S.c0 + c]) * f[P.res + c]
    s[S.init] = 1.0


@SENSORS.register("encoder", EncoderConfig, SPEC, encoder_step,
                  "joint encoders: counts per rev, offset, abs/incr")
def build_encoder(cfg: EncoderConfig, ctx) -> Model:
    """Slot ``sensors.<name>`` = joint angles (azimuth, cross_level, elevation) [rad]."""
    every = ctx.every(cfg.rate_hz)
    cpr = np.asarray(cfg.counts_per_rev, dtype=float)
    if cfg.side == "motor" and not ctx.plant.has_transmission:
        raise WorkbenchError(f"{ctx.where}.side: 'motor' reads the transmission's motor side; "
                             f"this antenna has no [antenna.transmission]")
    return Model(params={"cpr": cpr / (2 * math.pi), "res": 2 * math.pi / cpr,
                         "offset": np.radians(cfg.offset_deg)},
                 ints={"every": every, "incremental": int(cfg.kind == "incremental"),
                       "src": B.MOTOR_Q if cfg.side == "motor" else B.Q},
                 every=every)
