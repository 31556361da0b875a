"""``ins-gyro``: the vehicle attitude the terminal points with — its INS, propagated with the base
gyros between and beyond the INS samples, compensated for the INS latency, coasting through gaps.

An INS (an ``ahrs`` sensor) gives the vehicle attitude at ``rate_hz`` (10–200 Hz), ``L`` seconds
late (its declared latency, 5–100 ms); the base gyro gives the body rate ``ω`` at every step. Used
raw, the samples are a staircase that arrives late: at 10 ms and 25°/8 s of roll the reference is
0.2° behind. This estimator keeps the attitude the gyro integrates and corrects it with each INS
sample *at the time that sample is valid for*::

    g_k   = g_{k−1} ⊗ Exp(½(ω̂_{k−1} + ω̂_k)·Δt),   ω̂ = ω_gyro − b̂       (trapezoidal, body frame)
    q̂_k   = c ⊗ g_k                                                     (c: world-frame correction)
    on an INS sample q_ins (valid at t_k − L):
    δ     = 2·vec(q_ins ⊗ (c ⊗ g_{k−L})⁻¹)                              (world-frame error, small)
    c    ← Exp(K_θ ⊙ δ) ⊗ c ;   b̂ ← b̂ + R̂ᵀ·(K_b ⊙ δ)

so the estimate at ``t_k`` is the INS's past attitude carried forward by what the gyro saw since,
and the INS's white noise is smoothed by the gyro. Because the correction ``c`` multiplies from
the world side, correcting it also corrects every stored past attitude ``c ⊗ g_j`` (no history
rewrite). The gains are the steady-state Kalman gains of ``[angle error, gyro bias]`` per axis
(tilt: world x, y; heading: world z) between INS samples, from the declared specs: the base gyro's
ARW, bias instability (correlation time) and rate random walk as process noise, the INS's white
noise (``noise_deg`` / ``heading_noise_deg``) as measurement noise (:func:`design_gains`);
``time_constant_s`` overrides them with a first-order complementary filter.

Validity (FDIR of the attitude path): an INS sample identical to the previous one is stale (a
frozen or disconnected unit; a real INS's noise never repeats exactly) and is not used; an
innovation beyond the gate is rejected as a spike, unless they keep coming for ``realign_s`` —
then it is the propagated attitude that is off and it is realigned to the INS.
Without accepted samples the estimator coasts on the gyro and its declared 1σ grows with the
coasting time (ARW and the bias uncertainty); ``aided`` is 0 from the first sample it does not
use (its fault detection: the runner scores it against the INS's scheduled faults).

**The gate** follows what the INS declares. The innovation ``δ`` (per world axis: x, y tilt, z
heading) is the INS's error less the estimate's a-priori error. The estimate follows the INS's
slow error through its low-pass and passes its white noise ``σ_w`` with a variance of at most
``K/(2 − K)·σ_w²`` more, so per axis ``Var δ ≤ σ² + P⁻`` to first order: ``σ`` the INS's
declared 1σ (``accuracy_deg``, else the root sum square of its noise and drift: what the
terminal knows) and ``P⁻`` the estimate's a-priori variance (:func:`innovation_sigma`); for an
INS of white noise alone it is the Kalman filter's innovation variance exactly. The sample is a
spike when ``d² = Σ δ_a²/(σ_a² + P⁻_a) > k²``, ``k`` = :data:`GATE_SIGMA` = 5 (``gate_sigma``):
under the declared accuracy ``d²`` is at most χ² with 3 degrees of freedom, and ``P(χ²₃ > 25)
= 1.5·10⁻⁵`` — a good sample rejected once in 65 000 (11 minutes of a 100 Hz INS; a drifting
INS's innovations are smaller still, the estimate follows its drift), at the cost of one skipped
update; realigning needs ``realign_s`` of them in a row. What it rejects: a spike beyond 5σ of
the declared accuracy on its axis (a ``mems-ahrs``, 0.5° / 1.0°: 2.5° of tilt, 5.0° of
heading; the ship scenarios' INS, 0.022° / 0.054°: 0.11° / 0.27°); a smaller one is the INS's
own error as far as the terminal can tell. No axis' gate is below :data:`GATE_FLOOR_DEG`.
``gate_deg`` sets a fixed gate on ``|δ|`` instead (the same on every axis).

Slot ``estimators.<name>``: ``attitude_roll, attitude_pitch, attitude_yaw`` [rad] (ZYX, vehicle →
world ENU, as the bus's ``vehicle_rpy``; scored against it), ``rate_x, rate_y, rate_z`` the
bias-corrected body rate [rad/s], ``sigma_tilt``, ``sigma_heading`` its declared 1σ [rad],
``aided`` (1: the last INS sample was used), ``age`` [s] since the last accepted sample,
``quat_w, quat_x, quat_y, quat_z`` the same attitude as a unit quaternion (vehicle → world,
scalar first: what the tracker turns into a rotation without trigonometry, and a viewer's
transform).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numba as nb
import numpy as np
from pydantic import Field, model_validator

from estimators._riccati import steady_state
from estimators._specs import gyro_bias_sigma, gyro_noise
from estimators.attitude.quaternion import _euler, _qexp, _qmul, _quat_of_euler
from workbench.components import (
    ESTIMATORS,
    FLAG,
    Fields,
    Input,
    Model,
    Output,
    Scored,
    Spec,
    step_kernel,
)
from workbench.components.schema import NonNegative, Positive, Section
from workbench.errors import WorkbenchError

COLUMNS = ("attitude_roll", "attitude_pitch", "attitude_yaw", "rate_x", "rate_y", "rate_z",
           "sigma_tilt", "sigma_heading", "aided", "age", "quat_w", "quat_x", "quat_y", "quat_z")
DEG = math.pi / 180.0
NOISE_FLOOR_DEG = 1e-4
"""Measurement noise assumed for an INS declared noise-free (an ideal INS): the gains then reset
the attitude to each sample, as they should."""
GATE_SIGMA = 5.0
"""Default innovation gate [σ of the innovation, on the normalised 3-axis innovation]: a
Gaussian innovation at the declared accuracy exceeds it with ``P(χ²₃ > 25) = 1.5·10⁻⁵``."""
GATE_FLOOR_DEG = 0.01
"""The narrowest gate on an axis [deg], for an INS declared (nearly) ideal: the innovations of an
ideal INS are the propagation's own residue (below 0.002° on the ship with the INS 20 ms late),
and a spike under 0.01° is a twentieth of the 0.2° pointing budget."""


class InsGyroConfig(Section):
    """Vehicle attitude: the INS propagated with the base gyro, latency-compensated."""

    type: Literal["ins-gyro"] = "ins-gyro"
    ins: str = "ahrs"  # the INS / AHRS sensor
    gyro: str = "base"  # the base-mounted gyro
    rate_hz: Positive | None = None  # default: the plant rate
    ins_latency_s: NonNegative | None = None  # default: the INS's declared latency_s
    time_constant_s: Positive | None = None  # override the Kalman gains: 1st-order, no bias
    # the spike gate: default GATE_SIGMA σ of the innovation at the INS's declared accuracy;
    # gate_deg: a fixed gate on |innovation| instead
    gate_sigma: Annotated[float, Field(ge=1, le=100)] | None = None
    gate_deg: Positive | None = None
    realign_s: Positive = 0.5  # rejected this long: realign to the INS

    @model_validator(mode="after")
    def _one_gate(self):
        if self.gate_deg is not None and self.gate_sigma is not None:
            raise ValueError("gate_sigma: give gate_deg (fixed) or gate_sigma (× the declared "
                             "σ), not both")
        return self


SPEC = Spec(params=Fields(k_angle=3, k_bias=3, dt=1, gate=3, realign=1,
                          sigma_ins=2, arw=1, sigma_bias=1, period_ins=1),
            state=Fields(c=4, g=4, b=3, w=3, init=1, pos=1, age=1, rejected=1, last=3, used=1),
            ints=Fields(every_ins=1, nlat=1, check_stale=1),
            inputs=(Input("ins", 3, "sensors.{ins}", columns=("roll", "pitch", "yaw")),
                    Input("gyro", 3, "sensors.{gyro}")),
            outputs=(Output(columns=COLUMNS, unit={"attitude": "rad", "rate": "rad/s", "sigma": "rad",
                                                   "aided": FLAG, "age": "s", "quat": "1"}),),
            scored=(Scored("attitude", "vehicle_rpy", angle=True),))
"""Parameters: the angle and bias gains per world axis (x, y: tilt; z: heading), the period, the
gate as ``1/g²`` per world axis (``g`` [rad]: a spike when ``Σ δ_a²/g_a² > 1``), the
realignment time [s], the INS's declared 1σ (tilt, heading) [rad],
the gyro's ARW [rad/√s] and bias 1σ [rad/s], the INS period. State: the correction ``c`` and the
gyro attitude ``g`` (quaternions, scalar first), the bias, the last rate, flags, the ring
position, the time since the last accepted sample, the time rejected, the last INS sample,
whether it was used; then
the ring of past ``g`` (4 per step, ``nlat + 1`` steps)."""
P, S, I = SPEC.P, SPEC.S, SPEC.I
RING = SPEC.state.size


@nb.njit(cache=True)
def _normalised(w, x, y, z):
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        n = -n
    return w / n, x / n, y / n, z / n


@step_kernel
def ins_gyro_step(f, i, s, bus, k):
    """Propagate with the gyro; on an INS sample, correct at the sample's time of validity."""
    dt = f[P.dt]
    gi = i[I.gyro]
    b0, b1, b2 = s[S.b], s[S.b + 1], s[S.b + 2]
    w0, w1, w2 = bus[gi] - b0, bus[gi + 1] - b1, bus[gi + 2] - b2
    nlat = i[I.nlat]
    n = nlat + 1
    first = s[S.init] == 0.0 and s[S.age] == 0.0
    if first:  # the first step: nothing to integrate yet (g = 1 is the attitude at t = 0)
        s[S.g], s[S.g + 1], s[S.g + 2], s[S.g + 3] = 1.0, 0.0, 0.0, 0.0
        s[S.c], s[S.c + 1], s[S.c + 2], s[S.c + 3] = 1.0, 0.0, 0.0, 0.0
        s[S.w], s[S.w + 1], s[S.w + 2] = w0, w1, w2
        for j in range(n):  # the past before t = 0 is the start (the INS's delay line agrees)
            s[RING + 4 * j], s[RING + 4 * j + 1] = 1.0, 0.0
            s[RING + 4 * j + 2], s[RING + 4 * j + 3] = 0.0, 0.0
    h = 0.0 if first else 0.5 * dt
    e0, e1, e2, e3 = _qexp(h * (s[S.w] + w0), h * (s[S.w + 1] + w1), h * (s[S.w + 2] + w2))
    g0, g1, g2, g3 = _normalised(*_qmul(s[S.g], s[S.g + 1], s[S.g + 2], s[S.g + 3],
                                        e0, e1, e2, e3))
    s[S.g], s[S.g + 1], s[S.g + 2], s[S.g + 3] = g0, g1, g2, g3
    s[S.w], s[S.w + 1], s[S.w + 2] = w0, w1, w2
    pos = np.int64(s[S.pos])
    slot = RING + 4 * pos
    s[slot], s[slot + 1], s[slot + 2], s[slot + 3] = g0, g1, g2, g3
    s[S.pos] = (pos + 1) % n
    s[S.age] += dt
    if k % i[I.every_ins] == 0:
        ins = i[I.ins]
        r, p, y = bus[ins], bus[ins + 1], bus[ins + 2]
        stale = (i[I.check_stale] == 1 and s[S.init] == 1.0 and r == s[S.last]
                 and p == s[S.last + 1] and y == s[S.last + 2])
        s[S.last], s[S.last + 1], s[S.last + 2] = r, p, y
        s[S.used] = 0.0
        if not stale:
            past = RING + 4 * ((pos - nlat) % n)  # g at the sample's time of validity
            p0, p1, p2, p3 = s[past], s[past + 1], s[past + 2], s[past + 3]
            m0, m1, m2, m3 = _quat_of_euler(r, p, y)
            if s[S.init] == 0.0:
                align = True
            else:
                c0, c1, c2, c3 = s[S.c], s[S.c + 1], s[S.c + 2], s[S.c + 3]
                q0, q1, q2, q3 = _qmul(c0, c1, c2, c3, p0, p1, p2, p3)
                d0, d1, d2, d3 = _qmul(m0, m1, m2, m3, q0, -q1, -q2, -q3)
                sign = 2.0 if d0 >= 0.0 else -2.0
                dx, dy, dz = sign * d1, sign * d2, sign * d3
                align = False
                if (f[P.gate] * dx * dx + f[P.gate + 1] * dy * dy
                        + f[P.gate + 2] * dz * dz) > 1.0:
                    s[S.rejected] += f[P.period_ins]
                    if s[S.rejected] >= f[P.realign]:
                        align = True  # persistently off: it is the propagation that is wrong
                else:
                    s[S.rejected] = 0.0
                    a0, a1, a2, a3 = _qexp(f[P.k_angle] * dx, f[P.k_angle + 1] * dy,
                                           f[P.k_angle + 2] * dz)
                    s[S.c], s[S.c + 1], s[S.c + 2], s[S.c + 3] = _normalised(
                        *_qmul(a0, a1, a2, a3, c0, c1, c2, c3))
                    # the bias correction, world → body at the current attitude
                    u0, u1, u2 = f[P.k_bias] * dx, f[P.k_bias + 1] * dy, f[P.k_bias + 2] * dz
                    q0, q1, q2, q3 = _qmul(s[S.c], s[S.c + 1], s[S.c + 2], s[S.c + 3],
                                           g0, g1, g2, g3)
                    t0, t1, t2, t3 = _qmul(q0, -q1, -q2, -q3, 0.0, u0, u1, u2)
                    _, v0, v1, v2 = _qmul(t0, t1, t2, t3, q0, q1, q2, q3)
                    s[S.b] += v0
                    s[S.b + 1] += v1
                    s[S.b + 2] += v2
                    s[S.age], s[S.used] = 0.0, 1.0
            if align:
                s[S.c], s[S.c + 1], s[S.c + 2], s[S.c + 3] = _normalised(
                    *_qmul(m0, m1, m2, m3, p0, -p1, -p2, -p3))
                s[S.init], s[S.rejected], s[S.age], s[S.used] = 1.0, 0.0, 0.0, 1.0
    q0, q1, q2, q3 = _qmul(s[S.c], s[S.c + 1], s[S.c + 2], s[S.c + 3], g0, g1, g2, g3)
    roll, pitch, yaw = _euler(q0, q1, q2, q3)
    age = s[S.age] if s[S.init] == 1.0 else math.inf
    grow = f[P.arw] * f[P.arw] * age + (f[P.sigma_bias] * age) ** 2
    o = i[I.out]
    bus[o], bus[o + 1], bus[o + 2] = roll, pitch, yaw
    bus[o + 3], bus[o + 4], bus[o + 5] = w0, w1, w2
    bus[o + 6] = math.sqrt(f[P.sigma_ins] ** 2 + grow)
    bus[o + 7] = math.sqrt(f[P.sigma_ins + 1] ** 2 + grow)
    bus[o + 8] = s[S.used]
    bus[o + 9] = age
    bus[o + 10], bus[o + 11], bus[o + 12], bus[o + 13] = q0, q1, q2, q3


def design_gains(period_s: float, arw: float, bias_walk: float, noise: float):
    """Steady-state Kalman gains ``(K_angle, K_bias)`` of one axis between INS samples.

    State ``[θ, β]`` (angle, gyro bias), ``θ_{k+1} = θ_k + T·(ω_m − β_k)``: ``F = [[1, −T], [0,
    1]]``, process noise ``diag(arw²·T, bias_walk²·T)``, measurement ``θ + v``, ``v ~ N(0,
    noise²)``; the a-priori covariance from :func:`estimators._riccati.steady_state`, the gain
    ``K = P⁻Hᵀ/(HP⁻Hᵀ + R)``. ``K_bias`` is negative: an estimate running ahead means the bias
    estimate is too small. Also returns the steady-state bias 1σ (a-posteriori).

    A gyro that declares no bias process (``bias_walk`` 0: no bias instability, no rate random
    walk) has no bias to estimate: the angle alone is a random walk of variance ``q = arw²·T``
    per period measured in white noise, whose Riccati equation ``P⁻² = q·P⁻ + q·R`` has the root
    ``P⁻ = (q + √(q² + 4qR))/2`` (``K_bias`` = 0, bias 1σ 0); the two-state DARE with a
    vanishing bias noise is singular there (scipy refuses it)."""
    T = period_s
    if bias_walk <= 0.0:
        q = max(arw, 1e-12) ** 2 * T
        r = max(noise, NOISE_FLOOR_DEG * DEG) ** 2
        prior = (q + math.sqrt(q * q + 4.0 * q * r)) / 2.0
        return prior / (prior + r), 0.0, 0.0
    F = np.array([[1.0, -T], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    Q = np.diag([max(arw, 1e-12) ** 2 * T, max(bias_walk, 1e-15) ** 2 * T])
    R = np.array([[max(noise, NOISE_FLOOR_DEG * DEG) ** 2]])
    Pm, K = steady_state(F, H, Q, R)
    Pp = (np.eye(2) - K @ H) @ Pm
    return float(K[0, 0]), float(K[1, 0]), float(math.sqrt(max(Pp[1, 1], 0.0)))


def innovation_sigma(k_angle, white, declared, kalman: bool = True) -> np.ndarray:
    """1σ of the INS innovation per world axis [rad] the gate is drawn on: ``√(σ² + P⁻)``,
    ``σ`` the INS's ``declared`` 1σ and ``P⁻`` the estimate's a-priori variance at the angle
    gains ``k_angle``: for the Kalman gains of :func:`design_gains` ``K·R/(1 − K)`` (from ``K =
    P⁻/(P⁻ + R)``, ``R`` the ``white`` noise's variance, floored as there); for a
    ``time_constant_s`` filter the white noise through its first-order low-pass,
    ``K/(2 − K)·σ_w²``."""
    K = np.asarray(k_angle, dtype=float)
    white = np.asarray(white, dtype=float)
    if kalman:
        R = np.maximum(white, NOISE_FLOOR_DEG * DEG) ** 2
        prior = K * R / np.maximum(1.0 - K, 1e-12)
    else:
        prior = K / (2.0 - K) * white ** 2
    return np.sqrt(np.asarray(declared, dtype=float) ** 2 + prior)


@ESTIMATORS.register("ins-gyro", InsGyroConfig, SPEC, ins_gyro_step,
                     "vehicle attitude: INS propagated with the base gyro, latency-compensated")
def build_ins_gyro(cfg: InsGyroConfig, ctx) -> Model:
    from workbench.scoring.compliance import declared_attitude_accuracy

    ins_cfg, gyro_cfg = ctx.sensor_config(cfg.ins), ctx.sensor_config(cfg.gyro)
    if ins_cfg is None or ins_cfg.type != "ahrs":
        raise WorkbenchError(f"{ctx.where}.ins: no attitude sensor (type \"ahrs\") named "
                             f"{cfg.ins!r} in this scenario")
    if gyro_cfg is None or gyro_cfg.type != "gyro" or gyro_cfg.mount != "base":
        raise WorkbenchError(f"{ctx.where}.gyro: no base-mounted gyro named {cfg.gyro!r} in "
                             f"this scenario")
    every = ctx.every(cfg.rate_hz)
    dt = every * ctx.dt
    every_ins = ctx.every(ins_cfg.rate_hz, f"sensors.{cfg.ins}.rate_hz")
    if every_ins % every:
        raise WorkbenchError(f"{ctx.where}.rate_hz: must be a multiple of the INS rate "
                             f"({ins_cfg.rate_hz:g} Hz)")
    latency = ins_cfg.latency_s if cfg.ins_latency_s is None else cfg.ins_latency_s
    nlat = ctx.steps(latency, dt, "ins_latency_s", "estimator steps")
    T = every_ins * ctx.dt
    arw, walk = gyro_noise(gyro_cfg)
    k_angle, k_bias = np.zeros(3), np.zeros(3)
    if cfg.time_constant_s is not None:  # no bias estimation: as uncertain as the gyro declares
        k_angle[:] = min(1.0, T / cfg.time_constant_s)
        sigma_bias = gyro_bias_sigma(gyro_cfg)
    else:  # the steady-state bias uncertainty of the filter
        designed = [design_gains(T, arw, walk, noise_deg * DEG) for noise_deg in
                    (ins_cfg.noise_deg, ins_cfg.noise_deg, ins_cfg.heading_noise_deg)]
        k_angle[:] = [d[0] for d in designed]
        k_bias[:] = [d[1] for d in designed]
        sigma_bias = max(d[2] for d in designed)
    tilt, heading = declared_attitude_accuracy(ins_cfg)
    if cfg.gate_deg is not None:
        gate = np.full(3, cfg.gate_deg * DEG)
    else:
        white = np.array([ins_cfg.noise_deg, ins_cfg.noise_deg, ins_cfg.heading_noise_deg]) * DEG
        sigma = innovation_sigma(k_angle, white, np.array([tilt, tilt, heading]) * DEG,
                                 kalman=cfg.time_constant_s is None)
        k = GATE_SIGMA if cfg.gate_sigma is None else cfg.gate_sigma
        gate = np.maximum(k * sigma, GATE_FLOOR_DEG * DEG)
    return Model(params={"k_angle": k_angle, "k_bias": k_bias, "dt": dt,
                         "gate": 1.0 / gate ** 2, "realign": cfg.realign_s,
                         "sigma_ins": np.array([tilt, heading]) * DEG, "arw": arw,
                         "sigma_bias": sigma_bias, "period_ins": T},
                 ints={"every_ins": every_ins, "nlat": nlat,
                       # an INS declared noise-free (ideal) repeats itself on a still base
                       "check_stale": int(ins_cfg.noise_deg > 0 or ins_cfg.heading_noise_deg > 0)},
                 state_tail=np.zeros(4 * (nlat + 1)), every=every,
                 health={"aided": (cfg.ins,)})
