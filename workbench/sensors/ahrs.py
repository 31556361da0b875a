"""``ahrs``: the vehicle attitude reference, an AHRS / INS output (roll, pitch, yaw of the vehicle).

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

from workbench.components import SENSORS, STEP_SIGNATURE, Fields, Model, Output, Spec, bus as B
from workbench.components.schema import NonNegative, Positive, Section
from workbench.models.angles import wrap
from workbench.sensors._noise import HEADER, noise_prepare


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
    # What the terminal is told of it (the datasheet's 1σ: roll/pitch, heading [deg]); default
    # the root sum square of its noise and drift. The terminal cannot know bias_deg.
    accuracy_deg: tuple[NonNegative, NonNegative] | None = None


SPEC = Spec(params=Fields(sigma=3, phi=1, drive=3, bias=3),
            state=Fields(**HEADER, ring_pos=1, drift=3),
            ints=Fields(every=1, nlat=1, noise=1, noisy=1),
            outputs=(Output(columns=("roll", "pitch", "yaw"), unit="rad"),), noise_width=6,
            reads_truth=True)
"""Parameters: white σ (roll, pitch, yaw), the drift's Φ and driving σ, the bias. State: the delay
line's position and the drift, then the delay line (3 per latency sample), then the noise rows
(white (3) and drift driving noise (3) per sample)."""
P, S, I = SPEC.P, SPEC.S, SPEC.I
RING = SPEC.state.size


@nb.njit(STEP_SIGNATURE, cache=True)
def ahrs_step(f, i, s, bus, k):
    """One AHRS sample: delayed true attitude plus bias, drift and white noise."""
    noisy = i[I.noisy] == 1
    row = i[I.noise] + 6 * (k // i[I.every] - np.int64(s[S.j0]))
    nlat = i[I.nlat]
    pos = np.int64(s[S.ring_pos])
    for c in range(3):
        truth = bus[B.VEH_RPY + c]
        if nlat > 0:  # delay line: write now, read the sample taken `nlat` samples ago
            slot = RING + 3 * pos + c
            old = s[slot] if s[S.count] >= nlat else truth
            s[slot] = truth
            truth = old
        value = truth + f[P.bias + c]
        if noisy:
            s[S.drift + c] = f[P.phi] * s[S.drift + c] + f[P.drive + c] * s[row + 3 + c]
            value += s[S.drift + c] + f[P.sigma + c] * s[row + c]
        if c == 2:
            value = wrap(value)
        bus[i[I.out] + c] = value
    if nlat > 0:
        s[S.ring_pos] = (pos + 1) % nlat
    s[S.count] += 1.0


@SENSORS.register("ahrs", AhrsConfig, SPEC, ahrs_step,
                  "vehicle attitude (AHRS / INS): noise, drift, bias, lag")
def build_ahrs(cfg: AhrsConfig, ctx) -> Model:
    """Slot ``sensors.<name>`` = vehicle (roll, pitch, yaw) [rad]."""
    every = ctx.every(cfg.rate_hz)
    dt = every * ctx.dt
    nlat = ctx.steps(cfg.latency_s, dt)
    sigma = np.radians([cfg.noise_deg, cfg.noise_deg, cfg.heading_noise_deg])
    drift = np.radians([cfg.drift_deg, cfg.drift_deg, cfg.heading_drift_deg])
    phi = math.exp(-dt / cfg.drift_time_s)
    noisy = bool(np.any(sigma > 0) or np.any(drift > 0))
    noise_at = RING + 3 * nlat
    start, noise = ctx.rng().spawn(2)

    def fill(first_sample, rows, state):
        noise.standard_normal(out=rows)  # sequential draws: chunking cannot matter

    return Model(params={"sigma": sigma, "phi": phi,
                         "drive": drift * math.sqrt(1.0 - phi * phi),  # stationary σ = drift
                         "bias": np.radians(cfg.bias_deg)},
                 state={"drift": drift * start.standard_normal(3)},  # stationary from the start
                 state_tail=np.zeros(3 * nlat),
                 ints={"every": every, "nlat": nlat, "noise": noise_at, "noisy": int(noisy)},
                 every=every, prepare=noise_prepare(ctx.name, every, noise_at, 6, fill) if noisy
                 else None)
