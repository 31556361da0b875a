"""Joint encoders and a heading aid (compass / GNSS heading).

Encoder (per joint, angles in rad on the bus)::

    absolute:     out = floor((q + offset)·cpr/2π)·2π/cpr          (a multi-turn absolute reading)
    incremental:  out = offset + (floor(q·cpr/2π) − floor(q_0·cpr/2π))·2π/cpr  (reset at t=0)

``floor``, not rounding: a counter reads the last line it has passed, so the reading lags the angle
by half a count on average — an estimator should know.

Heading aid: the ENU yaw (rad, counter-clockwise from East, wrapped to (−π, π]; compass heading =
π/2 − yaw) of the vehicle's x axis (``mount = "base"``) or of the boresight's horizontal projection
(``"dish"``), plus a constant bias and white noise ``noise_deg``. Dropouts: a two-state Markov link
whose stationary dropped fraction is ``dropout_fraction`` and mean outage ``dropout_mean_s``
(default: one sample, i.e. independent dropouts), plus fixed ``dropout_windows_s``. A dropped
sample holds the last valid reading (0 before the first) with ``valid = 0``.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional

import numpy as np
from pydantic import Field, model_validator

from workbench import AXES
from workbench.errors import WorkbenchError
from workbench.components.registry import SENSORS
from workbench.scenario.schema import NonNegative, Positive, Section
from workbench.sensors import _kernels as K
from workbench.sensors.common import chunk_capacity, make_prepare, period, sensor_name

Counts = Annotated[int, Field(ge=1)]


class EncoderConfig(Section):
    """Joint encoders (azimuth, cross-level, elevation); ``rate_hz`` default: every plant step."""

    type: Literal["encoder"] = "encoder"
    kind: Literal["absolute", "incremental"] = "absolute"
    counts_per_rev: tuple[Counts, Counts, Counts] = (65536, 65536, 65536)
    offset_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_hz: Optional[Positive] = None


class CompassConfig(Section):
    """Heading aid (compass or GNSS dual-antenna heading) of the vehicle or of the dish."""

    type: Literal["compass"] = "compass"
    mount: Literal["dish", "base"] = "base"
    rate_hz: Positive = 10.0
    noise_deg: NonNegative = 0.0
    bias_deg: float = 0.0
    dropout_fraction: Annotated[float, Field(ge=0, lt=1)] = 0.0
    dropout_mean_s: Optional[Positive] = None
    dropout_windows_s: tuple[tuple[NonNegative, NonNegative], ...] = ()

    @model_validator(mode="after")
    def _windows(self):
        for start, end in self.dropout_windows_s:
            if not start < end:
                raise ValueError(f"dropout_windows_s: [{start}, {end}] must have start < end")
        return self


@SENSORS.register("encoder", EncoderConfig, "joint encoders: counts per rev, offset, abs/incr")
def build_encoder(cfg: EncoderConfig, ctx, name: str | None = None):
    """Build the encoders; slot ``sensors.<name>`` = joint angles (azimuth, cross_level, elevation)
    [rad]."""
    from workbench.sim.runner import Built

    where = f"sensors.{sensor_name(cfg, ctx, name)}"
    every, _ = period(ctx, cfg.rate_hz, where)
    cpr = np.asarray(cfg.counts_per_rev, dtype=float)
    f = np.concatenate([cpr / (2 * math.pi), 2 * math.pi / cpr, np.radians(cfg.offset_deg)])
    slot = ctx.layout.add(where, columns=list(AXES), unit="rad")
    i = np.array([slot.offset, every, int(cfg.kind == "incremental")], dtype=np.int64)
    return Built(where, K.encoder_step, f, i, np.zeros(4), every, [slot])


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


@SENSORS.register("compass", CompassConfig, "heading aid: noise, rate, dropouts")
def build_compass(cfg: CompassConfig, ctx, name: str | None = None):
    """Build the heading aid; slot ``sensors.<name>`` = (yaw [rad], valid [0/1])."""
    from workbench.sim.runner import Built

    where = f"sensors.{sensor_name(cfg, ctx, name)}"
    every, dt = period(ctx, cfg.rate_hz, where)
    drop, recover = markov_dropouts(cfg.dropout_fraction, cfg.dropout_mean_s, dt, where)
    windows = np.asarray(cfg.dropout_windows_s, dtype=float).reshape(-1)
    f = np.zeros(K.FC_WIN + windows.size)
    f[K.FC_SIGMA], f[K.FC_BIAS] = math.radians(cfg.noise_deg), math.radians(cfg.bias_deg)
    f[K.FC_PVI], f[K.FC_PIV], f[K.FC_P] = drop, recover, cfg.dropout_fraction
    f[K.FC_BS:K.FC_BS + 3] = ctx.plant.boresight
    f[K.FC_DH:K.FC_DH + K.DH_SIZE] = ctx.plant.dh_array
    f[K.FC_WIN:] = windows
    noisy = cfg.noise_deg > 0 or cfg.dropout_fraction > 0
    slot = ctx.layout.add(where, columns=["yaw", "valid"], unit="rad")
    i = np.zeros(6, dtype=np.int64)
    i[K.IC_OUT], i[K.IC_EVERY], i[K.IC_MOUNT] = slot.offset, every, int(cfg.mount == "dish")
    i[K.IC_NOISE], i[K.IC_NOISY], i[K.IC_NWIN] = K.SC_HEADER, int(noisy), windows.size // 2
    s = np.zeros(K.SC_HEADER + (2 * chunk_capacity(ctx, every) if noisy else 0))
    s[K.SC_UP] = 1.0
    built = Built(where, K.compass_step, f, i, s, every, [slot])
    normal, uniform = ctx.rng(where).spawn(2)

    def fill(first, rows, s):
        m = rows.shape[0]
        rows[:, 0] = normal.standard_normal(m) if cfg.noise_deg > 0 else 0.0
        rows[:, 1] = uniform.random(m) if cfg.dropout_fraction > 0 else 1.0

    if noisy:
        built.prepare = make_prepare(built, K.SC_HEADER, 2, fill)
    return built
