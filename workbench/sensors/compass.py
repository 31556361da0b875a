"""``compass``: a heading aid (compass or GNSS dual-antenna heading) of the vehicle or of the dish.

The ENU yaw (rad, counter-clockwise from East, wrapped to (−π, π]; compass heading = π/2 − yaw)
of the vehicle's x axis (``mount = "base"``) or of the boresight's horizontal projection
(``"dish"``), plus a constant bias and white noise ``noise_deg``. Dropouts: a two-state Markov link
whose stationary dropped fraction is ``dropout_fraction`` and mean outage ``dropout_mean_s``
(default: one sample, i.e. independent dropouts), plus fixed ``dropout_windows_s``. A dropped
sample holds the last valid reading (0 before the first) with ``valid = 0``.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numba as nb
import numpy as np
from pydantic import Field, model_validator

from workbench.components import SENSORS, STEP_SIGNATURE, Fields, Model, Output, Spec, bus as B
from workbench.components.schema import NonNegative, Positive, Section
from workbench.errors import WorkbenchError
from workbench.models.angles import wrap
from workbench.models.kinematics_nb import DH_SIZE, dish_rotation, rpy_to_matrix
from workbench.sensors._noise import HEADER, noise_prepare


class CompassConfig(Section):
    """Heading aid (compass or GNSS dual-antenna heading) of the vehicle or of the dish."""

    type: Literal["compass"] = "compass"
    mount: Literal["dish", "base"] = "base"
    rate_hz: Positive = 10.0
    noise_deg: NonNegative = 0.0
    bias_deg: float = 0.0
    dropout_fraction: Annotated[float, Field(ge=0, lt=1)] = 0.0
    dropout_mean_s: Positive | None = None
    dropout_windows_s: tuple[tuple[NonNegative, NonNegative], ...] = ()

    @model_validator(mode="after")
    def _windows(self):
        for start, end in self.dropout_windows_s:
            if not start < end:
                raise ValueError(f"dropout_windows_s: [{start}, {end}] must have start < end")
        return self


SPEC = Spec(params=Fields(sigma=1, bias=1, p_drop=1, p_recover=1, fraction=1, boresight=3,
                          dh=DH_SIZE),
            state=Fields(**HEADER, up=1, last=1, R=9),
            ints=Fields(every=1, mount=1, noise=1, noisy=1, windows=1),
            outputs=(Output(columns=("yaw", "valid"), unit="rad"),), noise_width=2,
            reads_truth=True)
"""Parameters: noise σ, bias [rad], the Markov link's P(drop | up), P(recover | down) and
stationary dropped fraction, the boresight (dish frame), the DH table, then 2 per dropout window
(start, end [s]). State: the link (1 up, 0 dropped), the last valid reading, a scratch rotation,
then the noise rows (normal, uniform) per sample."""
P, S, I = SPEC.P, SPEC.S, SPEC.I
WINDOWS = SPEC.params.size


@nb.njit(STEP_SIGNATURE, cache=True)
def compass_step(f, i, s, bus, k):
    """Heading aid: ENU yaw of the vehicle x axis (base) or of the boresight (dish) and a validity
    flag; a dropped sample holds the last valid reading with flag 0."""
    R = s[S.R:S.R + 9]
    if i[I.mount] == 0:
        rpy_to_matrix(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2], R)
        bx, by = R[0], R[3]
    else:
        dish_rotation(f[P.dh:P.dh + DH_SIZE], bus[B.Q:B.Q + 3], R)
        b0 = R[0] * f[P.boresight] + R[1] * f[P.boresight + 1] + R[2] * f[P.boresight + 2]
        b1 = R[3] * f[P.boresight] + R[4] * f[P.boresight + 1] + R[5] * f[P.boresight + 2]
        b2 = R[6] * f[P.boresight] + R[7] * f[P.boresight + 1] + R[8] * f[P.boresight + 2]
        rpy_to_matrix(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2], R)
        bx = R[0] * b0 + R[1] * b1 + R[2] * b2
        by = R[3] * b0 + R[4] * b1 + R[5] * b2
    normal, uniform = 0.0, 1.0
    if i[I.noisy] == 1:
        row = i[I.noise] + 2 * (k // i[I.every] - np.int64(s[S.j0]))
        normal, uniform = s[row], s[row + 1]
    # Two-state Markov link: stationary dropped fraction, mean outage set by P(recover).
    if s[S.count] == 0:
        up = uniform >= f[P.fraction]
    elif s[S.up] == 1.0:
        up = not uniform < f[P.p_drop]
    else:
        up = uniform < f[P.p_recover]
    s[S.up] = 1.0 if up else 0.0
    valid = up and math.hypot(bx, by) > 1e-9  # heading undefined when looking straight up
    t = bus[B.TIME]
    for n in range(i[I.windows]):
        if f[WINDOWS + 2 * n] <= t < f[WINDOWS + 2 * n + 1]:
            valid = False
    if valid:
        s[S.last] = wrap(math.atan2(by, bx) + f[P.bias] + f[P.sigma] * normal)
    bus[i[I.out]] = s[S.last]
    bus[i[I.out] + 1] = 1.0 if valid else 0.0
    s[S.count] += 1.0


def markov_dropouts(fraction: float, mean_s: float | None, dt: float, where: str):
    """(P(drop | up), P(recover | down)) per sample for a stationary dropped ``fraction``."""
    if fraction == 0.0:
        return 0.0, 1.0
    recover = 1.0 - fraction if mean_s is None else min(1.0, dt / mean_s)
    drop = fraction * recover / (1.0 - fraction)
    if drop > 1.0:
        raise WorkbenchError(f"{where}.dropout_mean_s: too short for dropout_fraction "
                             f"{fraction:g} at {1 / dt:g} Hz (outages must last longer)")
    return drop, recover


@SENSORS.register("compass", CompassConfig, SPEC, compass_step,
                  "heading aid: noise, rate, dropouts")
def build_compass(cfg: CompassConfig, ctx) -> Model:
    """Slot ``sensors.<name>`` = (yaw [rad], valid [0/1])."""
    every = ctx.every(cfg.rate_hz)
    dt = every * ctx.dt
    drop, recover = markov_dropouts(cfg.dropout_fraction, cfg.dropout_mean_s, dt, ctx.where)
    windows = np.asarray(cfg.dropout_windows_s, dtype=float).reshape(-1)
    noisy = cfg.noise_deg > 0 or cfg.dropout_fraction > 0
    normal, uniform = ctx.rng().spawn(2)

    def fill(first, rows, s):
        m = rows.shape[0]
        rows[:, 0] = normal.standard_normal(m) if cfg.noise_deg > 0 else 0.0
        rows[:, 1] = uniform.random(m) if cfg.dropout_fraction > 0 else 1.0

    noise_at = SPEC.state.size
    return Model(params={"sigma": math.radians(cfg.noise_deg), "bias": math.radians(cfg.bias_deg),
                         "p_drop": drop, "p_recover": recover, "fraction": cfg.dropout_fraction,
                         "boresight": ctx.plant.boresight, "dh": ctx.plant.dh_array},
                 params_tail=windows, state={"up": 1.0},
                 ints={"every": every, "mount": int(cfg.mount == "dish"), "noise": noise_at,
                       "noisy": int(noisy), "windows": windows.size // 2},
                 every=every, prepare=noise_prepare(ctx.name, every, noise_at, 2, fill) if noisy
                 else None)
