"""``gnss``: a GNSS receiver's velocity of its antenna, world frame (ENU) [m/s].

The antenna sits at ``lever_arm_m`` from the vehicle reference point (vehicle axes), so it moves
with ``v = v_ref + R_world_vehicle·(ω × r)``: the velocity of the reference point (the loop
block's ``vehicle_velocity``) plus the rotation of the lever arm. Per sample, at ``rate_hz``::

    out = v(t − latency) + n,   n ~ N(0, diag(σ_h², σ_h², σ_v²))

``noise_m_s`` is the horizontal 1σ per axis (receivers quote 0.02–0.05 m/s for a single antenna
in open sky, Doppler-derived), ``vertical_noise_m_s`` the vertical one (default 1.5× the
horizontal: the geometry of the satellites above is weaker vertically). ``latency_s`` (a whole
number of samples) is the delay from the velocity's time of validity to its arrival at the
terminal; the first reading fills the delay line. Slot ``sensors.<name>`` = (east, north, up).

A receiver measures velocity, not acceleration: an estimator that wants the vehicle's acceleration
differences it (:mod:`estimators.attitude.loop`).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from workbench.components import SENSORS, Fields, Model, Output, Spec, bus as B, step_kernel
from workbench.components.schema import NonNegative, Positive, Section
from workbench.models.kinematics_nb import rpy_to_matrix
from workbench.sensors._noise import HEADER, noise_prepare

Vec3 = tuple[float, float, float]


class GnssConfig(Section):
    """GNSS velocity of the antenna (world ENU) at ``lever_arm_m`` (vehicle axes, from the
    vehicle reference point), with white noise, a rate and a latency."""

    type: Literal["gnss"] = "gnss"
    rate_hz: Positive = 10.0
    latency_s: NonNegative = 0.0  # a whole number of samples
    noise_m_s: NonNegative = 0.0  # horizontal, 1σ per axis
    vertical_noise_m_s: NonNegative | None = None  # default: 1.5 × noise_m_s
    lever_arm_m: Vec3 = (0.0, 0.0, 0.0)


SPEC = Spec(params=Fields(sigma=3, lever=3),
            state=Fields(**HEADER, R=9),
            ints=Fields(every=1, noise=1, noisy=1, nlat=1, ring=1),
            outputs=(Output(columns=("east", "north", "up"), unit="m/s"),), noise_width=3,
            reads_truth=True)
"""Parameters: the noise σ per axis (east, north, up), the lever arm. State: a scratch rotation,
then the delay line (3 per sample of latency), then the noise rows (3 normals per sample)."""
P, S, I = SPEC.P, SPEC.S, SPEC.I


@step_kernel
def gnss_step(f, i, s, bus, k):
    """The antenna's velocity ``v_ref + R·(ω × r)`` (world), plus noise, through the delay line."""
    R = s[S.R:S.R + 9]
    rpy_to_matrix(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2], R)
    w0, w1, w2 = bus[B.VEH_OMEGA], bus[B.VEH_OMEGA + 1], bus[B.VEH_OMEGA + 2]
    r0, r1, r2 = f[P.lever], f[P.lever + 1], f[P.lever + 2]
    c0, c1, c2 = w1 * r2 - w2 * r1, w2 * r0 - w0 * r2, w0 * r1 - w1 * r0  # ω × r, vehicle axes
    row = i[I.noise] + 3 * (k // i[I.every] - np.int64(s[S.j0]))
    n = i[I.nlat]
    slot = i[I.ring] + 3 * (np.int64(s[S.count]) % n) if n > 0 else 0
    first = s[S.count] == 0
    for a in range(3):
        v = bus[B.VEH_VEL + a] + R[3 * a] * c0 + R[3 * a + 1] * c1 + R[3 * a + 2] * c2
        if i[I.noisy] == 1:
            v += f[P.sigma + a] * s[row + a]
        if n > 0:
            if first:
                for m in range(n):
                    s[i[I.ring] + 3 * m + a] = v
            held = s[slot + a]
            s[slot + a] = v
            v = held
        bus[i[I.out] + a] = v
    s[S.count] += 1.0


@SENSORS.register("gnss", GnssConfig, SPEC, gnss_step,
                  "GNSS velocity of the antenna (world ENU): noise, rate, latency")
def build_gnss(cfg: GnssConfig, ctx) -> Model:
    """Slot ``sensors.<name>`` = (east, north, up) [m/s]."""
    every = ctx.every(cfg.rate_hz)
    dt = every * ctx.dt
    n_lat = ctx.steps(cfg.latency_s, dt)
    vertical = 1.5 * cfg.noise_m_s if cfg.vertical_noise_m_s is None else cfg.vertical_noise_m_s
    sigma = np.array([cfg.noise_m_s, cfg.noise_m_s, vertical])
    noisy = bool(np.any(sigma > 0))
    stream = ctx.rng()

    def fill(first, rows, s):
        stream.standard_normal(out=rows)

    ring = SPEC.state.size
    noise = ring + 3 * n_lat
    return Model(params={"sigma": sigma, "lever": cfg.lever_arm_m}, state_tail=np.zeros(3 * n_lat),
                 ints={"every": every, "noise": noise, "noisy": int(noisy), "nlat": n_lat,
                       "ring": ring},
                 every=every, prepare=noise_prepare(ctx.name, every, noise, 3, fill) if noisy
                 else None)
