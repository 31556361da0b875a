"""Vehicle attitude reference: an AHRS / INS output (roll, pitch, yaw of the vehicle).

What a SOTM terminal's vehicle-attitude source delivers, as errors on the true attitude::

    out = rpy_true(t − latency) + bias + m(t) + w

with ``w`` white noise (``noise_deg`` for roll/pitch, ``heading_noise_deg`` for yaw), ``m`` a
first-order Gauss–Markov drift of standard deviation ``drift_deg`` / ``heading_drift_deg`` and
correlation time ``drift_time_s`` (the slow error of an aided INS), and a constant ``bias_deg``.
Angles in rad on the bus, yaw ENU (counter-clockwise from East) wrapped to (−π, π].
"""

from __future__ import annotations

import math
from typing import Literal

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.sim import bus as B
from workbench.components.registry import SENSORS
from workbench.scenario.schema import NonNegative, Positive, Section
from workbench.sensors import _kernels as K
from workbench.sensors.common import (chunk_capacity, latency_samples, make_prepare, period,
                                      sensor_name)

# state: header (S_J0, S_COUNT, S_NEXT), ring index, drift (3), ring (3 per latency sample),
# then the noise rows (white (3) and drift driving noise (3) per sample)
S_RING_POS, S_DRIFT, S_RING = 3, 4, 7
I_OUT, I_EVERY, I_NLAT, I_NOISE, I_NOISY = range(5)
F_SIGMA, F_PHI, F_DRIVE, F_BIAS = 0, 3, 4, 7  # 3 white σ, Φ, 3 drive σ, 3 bias


class AhrsConfig(Section):
    """Vehicle attitude from an AHRS / INS (the tracker's attitude source)."""

    type: Literal["ahrs"] = "ahrs"
    rate_hz: Positive = 100.0
    noise_deg: NonNegative = 0.0  # roll and pitch, white, per sample
    heading_noise_deg: NonNegative = 0.0
    drift_deg: NonNegative = 0.0  # roll and pitch, Gauss–Markov standard deviation
    heading_drift_deg: NonNegative = 0.0
    drift_time_s: Positive = 60.0
    bias_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)  # roll, pitch, yaw
    latency_s: NonNegative = 0.0


@nb.njit(B.STEP_SIGNATURE, cache=True)
def ahrs_step(f, i, s, bus, k):
    """One AHRS sample: delayed true attitude plus bias, drift and white noise."""
    noisy = i[I_NOISY] == 1
    row = i[I_NOISE] + 6 * (k // i[I_EVERY] - np.int64(s[K.S_J0]))
    nlat = i[I_NLAT]
    pos = np.int64(s[S_RING_POS])
    for c in range(3):
        truth = bus[B.VEH_RPY + c]
        if nlat > 0:  # delay line: write now, read the sample taken `nlat` samples ago
            slot = S_RING + 3 * pos + c
            old = s[slot] if s[K.S_COUNT] >= nlat else truth
            s[slot] = truth
            truth = old
        value = truth + f[F_BIAS + c]
        if noisy:
            s[S_DRIFT + c] = f[F_PHI] * s[S_DRIFT + c] + f[F_DRIVE + c] * s[row + 3 + c]
            value += s[S_DRIFT + c] + f[F_SIGMA + c] * s[row + c]
        if c == 2:
            value = math.atan2(math.sin(value), math.cos(value))
        bus[i[I_OUT] + c] = value
    if nlat > 0:
        s[S_RING_POS] = (pos + 1) % nlat
    s[K.S_COUNT] += 1.0


@SENSORS.register("ahrs", AhrsConfig, "vehicle attitude (AHRS / INS): noise, drift, bias, lag")
def build_ahrs(cfg: AhrsConfig, ctx, name: str | None = None):
    """Build the AHRS; slot ``sensors.<name>`` = vehicle (roll, pitch, yaw) [rad]."""
    from workbench.sim.runner import Built

    where = f"sensors.{sensor_name(cfg, ctx, name)}"
    every, dt = period(ctx, cfg.rate_hz, where)
    nlat = latency_samples(cfg.latency_s, dt, where)
    sigma = np.radians([cfg.noise_deg, cfg.noise_deg, cfg.heading_noise_deg])
    drift = np.radians([cfg.drift_deg, cfg.drift_deg, cfg.heading_drift_deg])
    phi = math.exp(-dt / cfg.drift_time_s)
    f = np.zeros(10)
    f[F_SIGMA:F_SIGMA + 3], f[F_PHI] = sigma, phi
    f[F_DRIVE:F_DRIVE + 3] = drift * math.sqrt(1.0 - phi * phi)  # stationary σ = drift
    f[F_BIAS:F_BIAS + 3] = np.radians(cfg.bias_deg)
    noisy = bool(np.any(sigma > 0) or np.any(drift > 0))
    slot = ctx.layout.add(where, columns=["roll", "pitch", "yaw"], unit="rad")
    noise_at = S_RING + 3 * nlat
    i = np.array([slot.offset, every, nlat, noise_at, int(noisy)], dtype=np.int64)
    s = np.zeros(noise_at + (6 * chunk_capacity(ctx, every) if noisy else 0))
    built = Built(where, ahrs_step, f, i, s, every, [slot])
    start, noise = ctx.rng(where).spawn(2)
    s[S_DRIFT:S_DRIFT + 3] = drift * start.standard_normal(3)  # stationary from the start

    def fill(first_sample, rows, state):
        noise.standard_normal(out=rows)  # sequential draws: chunking cannot matter

    if noisy:
        built.prepare = make_prepare(built, noise_at, 6, fill)
    return built
