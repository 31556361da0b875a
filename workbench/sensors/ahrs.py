"""``ahrs``: the vehicle attitude reference, an AHRS / INS output (roll, pitch, yaw of the vehicle).

What a SOTM terminal's vehicle-attitude source delivers: the true attitude at the sample's time of
validity, turned by a small error rotation — not noise added to Euler angles::

    R_out = Rz(ε_h) · Exp([ε_tilt ×]) · R(t − L)          R = Rz(yaw)·Ry(pitch)·Rx(roll) (world ← vehicle)
    ε_tilt = Rz(ψ) · (ε_r, ε_p, 0) + φ_lev                 (world frame, horizontal)
    ε_r, ε_p, ε_h = bias + m(t) + w                         (per component, rad)

**Frames** (the datasheet meaning of "roll/pitch accuracy" and "heading accuracy"): ``ε_r`` and
``ε_p`` are rotations about the *level* axes — the horizontal projection of the vehicle's x axis
and the horizontal axis 90° to its left (the heading frame, ``ψ`` the true yaw) — and ``ε_h`` a
rotation about the vertical. So the tilt error (the angle between the true vertical and the one
the unit indicates, seen from the body) is ``|ε_tilt|`` and the heading error ``ε_h`` whatever the
vehicle's roll and pitch; at a level attitude they are the roll, pitch and yaw errors. (Noise on
the Euler angles would instead give a heading error that grows with the tilt, and a tilt error that
depends on the heading.) ``w`` is white (``noise_deg`` for each tilt component,
``heading_noise_deg``), ``m`` a first-order Gauss–Markov drift of stationary σ ``drift_deg`` /
``heading_drift_deg`` and correlation time ``drift_time_s`` (the slow error of an aided INS),
``bias_deg`` a constant (roll, pitch = tilt about the level axes; yaw = heading). The output is
``R_out`` as ZYX roll, pitch, yaw [rad], yaw ENU (counter-clockwise from East) wrapped to
(−π, π] — the bus's ``vehicle_rpy`` convention.

**Dynamic tilt error of an accelerometer-levelled AHRS** (``leveling_time_s`` = τ > 0; 0 is an
inertially aided INS without it): a gyro-propagated attitude whose vertical is slaved to the
accelerometers with time constant τ indicates, as vertical, the low-passed direction of the
specific force ``f = a + g·ẑ`` felt at the unit (``a``: the vehicle's acceleration
``vehicle_accel`` plus ``α × r + ω × (ω × r)`` for the unit at ``lever_arm_m`` = r, vehicle axes
from the vehicle reference point). ``φ_lev`` is the world-frame rotation vector taking that
apparent vertical to the true one, ``atan2(|f_h|, f_z)`` about ``ẑ × f̂``, first-order low-passed
in the world frame (the gyros carry the estimate between the accelerometer corrections, so the
filter does not turn with the vehicle): ``φ̂ ← a·φ̂ + (1 − a)·φ_lev``, ``a = e^{−T/τ}`` per update
``T``, from 0 (the unit comes up levelled on the true vertical, the mean apparent vertical of
zero-mean accelerations such as a seaway's; starting at the first input would hold an instant's
extreme for several τ). In a steady turn at speed ``v`` and rate ``ω``
the input is ``atan(vω/g)`` of constant size turning at ω, so the tilt error settles (after a few
τ) at ``atan(vω/g)/√(1 + (ωτ)²)`` — ``atan(vω/g)`` when ωτ ≪ 1 —, lagging the centripetal
direction by ``atan(ωτ)``: the well-known error of MEMS AHRS in turns, and in a seaway for a unit
up a mast.

**Latency, rate, time stamps.** ``rate_hz`` output samples; ``latency_s`` a whole number of
*plant steps* ``m`` (not necessarily of samples): a sample taken at plant step ``k`` holds the
truth of step ``k − m`` (the unit's measurement epochs are ``L`` before its output ticks). When
``m`` is a whole number of samples the delay line runs at the sensor rate, otherwise the stage
runs every plant step to keep one (and writes its output on its sample steps only). The first
reading fills the delay line (the unit was on before t = 0, but the vehicle's motion before t = 0
is unknown). Slot ``sensors.<name>.stamp`` (diagnostic): ``time``, the time of validity of the
current output sample [s] (``t − L``; 0 while the line is filling), and ``valid`` (0 while the
line is filling, 1 after). Faults (:mod:`.faults`) act on the main slot only, so a faulted output
keeps its stamp.

**Presets** (``preset``): typical grades from datasheet figures, filling the keys the section does
not set (explicit keys override); see ``docs/sensors.md`` and :data:`PRESETS`. ``accuracy_deg``
(what the terminal is told) then defaults to the preset's datasheet figure, unless an error term
(``noise_deg``, ``drift_deg``, ``heading_noise_deg``, ``heading_drift_deg``,
``leveling_time_s``) is set explicitly — then, as without a preset, to the root sum square of the
noise and drift (:func:`workbench.monitors.mute.declared_attitude_accuracy`).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numba as nb
import numpy as np
from pydantic import model_validator

from workbench.components import (
    FLAG,
    SENSORS,
    Fields,
    Model,
    Output,
    Spec,
    bus as B,
    step_kernel,
)
from workbench.components.schema import NonNegative, Positive, Section
from workbench.models.angles import atan2_fast, wrap
from workbench.models.kinematics_nb import _cross, rpy_rotation
from workbench.sensors._noise import HEADER, noise_prepare

G0 = 9.80665
"""Standard gravity [m/s²]."""

Grade = Literal["navigation-ins", "tactical-ins", "mems-ahrs"]

WHITE_SHARE = 0.1
"""Share of a preset's variance in white noise; the rest is Gauss–Markov drift (an aided INS's
error is mostly slow): ``noise = σ·√0.1``, ``drift = σ·√0.9``, root sum square σ."""


def _split(sigma_tilt: float, sigma_heading: float) -> dict[str, float]:
    w, d = math.sqrt(WHITE_SHARE), math.sqrt(1.0 - WHITE_SHARE)
    return {"noise_deg": sigma_tilt * w, "drift_deg": sigma_tilt * d,
            "heading_noise_deg": sigma_heading * w, "heading_drift_deg": sigma_heading * d}


PRESETS: dict[str, dict[str, Any]] = {
    # A fibre-optic navigation INS, GNSS-aided (Exail PHINS / Kongsberg Seapath class):
    # roll/pitch 0.01°, heading 0.01°·sec(latitude) → 0.02° at mid latitudes.
    "navigation-ins": {"rate_hz": 200.0, "latency_s": 0.005, "drift_time_s": 60.0,
                       "leveling_time_s": 0.0, **_split(0.01, 0.02),
                       "accuracy_deg": (0.01, 0.02)},
    # A tactical-grade MEMS INS with dual-antenna GNSS heading (VectorNav VN-310 class):
    # roll/pitch 0.03°, heading 0.2°.
    "tactical-ins": {"rate_hz": 200.0, "latency_s": 0.01, "drift_time_s": 30.0,
                     "leveling_time_s": 0.0, **_split(0.03, 0.2), "accuracy_deg": (0.03, 0.2)},
    # A MEMS AHRS, accelerometer-levelled (Xsens MTi-30): roll/pitch 0.2° static, 0.5° dynamic,
    # heading 1.0°; the static figure as noise and drift, the dynamic part from the levelling.
    "mems-ahrs": {"rate_hz": 100.0, "latency_s": 0.01, "drift_time_s": 10.0,
                  "leveling_time_s": 10.0, **_split(0.2, 1.0), "accuracy_deg": (0.5, 1.0)},
}
"""The datasheet figures behind each ``preset`` (sources and the table: ``docs/sensors.md``)."""

ERROR_KEYS = ("noise_deg", "heading_noise_deg", "drift_deg", "heading_drift_deg",
              "leveling_time_s")
"""Keys that describe a different unit than the preset's datasheet: set explicitly, the preset's
``accuracy_deg`` is not used."""


class AhrsConfig(Section):
    """Vehicle attitude from an AHRS / INS (the tracker's attitude source)."""

    type: Literal["ahrs"] = "ahrs"
    preset: Grade | None = None  # datasheet defaults for the keys not set (docs/sensors.md)
    rate_hz: Positive = 100.0
    noise_deg: NonNegative = 0.0  # tilt (about each level axis), white, per sample
    heading_noise_deg: NonNegative = 0.0
    drift_deg: NonNegative = 0.0  # tilt, Gauss–Markov standard deviation
    heading_drift_deg: NonNegative = 0.0
    drift_time_s: Positive = 60.0
    bias_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)  # tilt about the level axes, heading
    latency_s: NonNegative = 0.0  # a whole number of plant steps
    leveling_time_s: NonNegative = 0.0  # accelerometer levelling time constant (0: none)
    lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # unit position, vehicle axes
    # What the terminal is told of it (the datasheet's 1σ: roll/pitch, heading [deg]); default
    # the preset's figure, else the root sum square of its noise and drift. The terminal cannot
    # know bias_deg.
    accuracy_deg: tuple[NonNegative, NonNegative] | None = None

    @model_validator(mode="before")
    @classmethod
    def _preset(cls, data):
        if not isinstance(data, dict) or not isinstance(data.get("preset"), str) \
                or data["preset"] not in PRESETS:
            return data  # no preset, or an unknown one: the field's own check names it
        table = dict(PRESETS[data["preset"]])
        if any(k in data for k in ERROR_KEYS):
            table.pop("accuracy_deg")
        return {**table, **data}


SPEC = Spec(params=Fields(sigma=3, phi=1, drive=3, bias=3, lev_a=1, lever=3, latency=1),
            state=Fields(**HEADER, ring_pos=1, runs=1, t0=1, drift=3, lev=2),
            ints=Fields(every=1, nlat=1, noise=1, noisy=1, exact=1, level=1),
            outputs=(Output(columns=("roll", "pitch", "yaw"), unit="rad"),
                     Output("stamp", columns=("time", "valid"), unit={"time": "s", "valid": FLAG},
                            diagnostic=True)),
            noise_width=6, reads_truth=True)
"""Parameters: white σ (tilt x, tilt y, heading), the drift's Φ and driving σ, the bias, the
levelling filter's coefficient ``e^{−T/τ}``, the lever arm, the latency [s]. State: the delay
line's position, the stage's runs so far and the time of the first, the drift, the levelling
filter (world x, y), then the delay line (:data:`ENTRY` per entry: roll, pitch, yaw and the
levelling error), then the noise rows (white (3) and drift driving noise (3) per sample). Ints:
plant steps per sample, delay-line entries, the noise rows' offset, 1 when noisy, 1 when the
output is the truth itself (no error term), 1 with levelling."""
P, S, I = SPEC.P, SPEC.S, SPEC.I
RING = SPEC.state.size
ENTRY = 5


@nb.njit(cache=True, inline="always")
def apparent_vertical(f, bus, roll, pitch, yaw):
    """World-frame rotation vector (x, y) taking the specific force's direction at the unit to
    the vertical: ``atan2(|f_h|, f_z)`` about ``(f_y, −f_x, 0)/|f_h|``."""
    wx, wy, wz = bus[B.VEH_OMEGA], bus[B.VEH_OMEGA + 1], bus[B.VEH_OMEGA + 2]
    ax, ay, az = bus[B.VEH_ALPHA], bus[B.VEH_ALPHA + 1], bus[B.VEH_ALPHA + 2]
    r0, r1, r2 = f[P.lever], f[P.lever + 1], f[P.lever + 2]
    t0, t1, t2 = _cross(ax, ay, az, r0, r1, r2)
    u0, u1, u2 = _cross(wx, wy, wz, r0, r1, r2)
    v0, v1, v2 = _cross(wx, wy, wz, u0, u1, u2)
    b0, b1, b2 = t0 + v0, t1 + v1, t2 + v2  # the lever arm's acceleration, vehicle axes
    R = rpy_rotation(roll, pitch, yaw)
    fx = bus[B.VEH_ACCEL] + R[0] * b0 + R[1] * b1 + R[2] * b2
    fy = bus[B.VEH_ACCEL + 1] + R[3] * b0 + R[4] * b1 + R[5] * b2
    fz = bus[B.VEH_ACCEL + 2] + R[6] * b0 + R[7] * b1 + R[8] * b2 + G0
    h = math.sqrt(fx * fx + fy * fy)
    scale = atan2_fast(h, fz) / h if h > 1e-12 else 1.0 / fz
    return scale * fy, -scale * fx


@nb.njit(cache=True, inline="always")
def rotated_rpy(roll, pitch, yaw, tx, ty, h):
    """ZYX (roll, pitch, yaw) of ``Rz(h)·Exp([(tx, ty, 0)×])·R(roll, pitch, yaw)``, yaw in
    (−π, π]."""
    R = rpy_rotation(roll, pitch, yaw)
    t2 = tx * tx + ty * ty
    if t2 < 1e-8:  # sin θ/θ and (1 − cos θ)/θ² to O(θ⁴)
        a, b = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    else:
        th = math.sqrt(t2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / t2
    # Exp = I + a·K + b·K², K = [(tx, ty, 0)×]: rows (e00 e01 e02) (e10 e11 e12) (e20 e21 e22)
    e00, e01, e02 = 1.0 - b * ty * ty, b * tx * ty, a * ty
    e10, e11, e12 = b * tx * ty, 1.0 - b * tx * tx, -a * tx
    e20, e21, e22 = -a * ty, a * tx, 1.0 - b * t2
    m00 = e00 * R[0] + e01 * R[3] + e02 * R[6]  # (Exp·R): column 0 and row 2
    m10 = e10 * R[0] + e11 * R[3] + e12 * R[6]
    m20 = e20 * R[0] + e21 * R[3] + e22 * R[6]
    m21 = e20 * R[1] + e21 * R[4] + e22 * R[7]
    m22 = e20 * R[2] + e21 * R[5] + e22 * R[8]
    ch, sh = math.cos(h), math.sin(h)  # Rz(h) turns rows 0 and 1, keeps row 2
    n00, n10 = ch * m00 - sh * m10, sh * m00 + ch * m10
    return (atan2_fast(m21, m22), atan2_fast(-m20, math.sqrt(m21 * m21 + m22 * m22)),
            wrap(atan2_fast(n10, n00)))


@step_kernel
def ahrs_step(f, i, s, bus, k):
    """One run: the levelling filter and the delay line; on a sample step, the delayed true
    attitude turned by the error rotation, and its time stamp."""
    first = s[S.runs] == 0.0
    roll, pitch, yaw = bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2]
    lx, ly = 0.0, 0.0
    if i[I.level] == 1:
        ix, iy = apparent_vertical(f, bus, roll, pitch, yaw)
        a = f[P.lev_a]  # the filter state starts at 0 (Model.state)
        s[S.lev] = a * s[S.lev] + (1.0 - a) * ix
        s[S.lev + 1] = a * s[S.lev + 1] + (1.0 - a) * iy
        lx, ly = s[S.lev], s[S.lev + 1]
    nlat = i[I.nlat]
    filled = s[S.runs] >= nlat
    if first:
        s[S.t0] = bus[B.TIME]
    if nlat > 0:  # delay line: read the entry written nlat runs ago, then write now
        at = RING + ENTRY * np.int64(s[S.ring_pos])
        if first:
            for n in range(nlat):
                e = RING + ENTRY * n
                s[e], s[e + 1], s[e + 2], s[e + 3], s[e + 4] = roll, pitch, yaw, lx, ly
        r0, r1, r2, r3, r4 = s[at], s[at + 1], s[at + 2], s[at + 3], s[at + 4]
        s[at], s[at + 1], s[at + 2], s[at + 3], s[at + 4] = roll, pitch, yaw, lx, ly
        roll, pitch, yaw, lx, ly = r0, r1, r2, r3, r4
        s[S.ring_pos] = (np.int64(s[S.ring_pos]) + 1) % nlat
    s[S.runs] += 1.0
    if k % i[I.every] != 0:
        return  # between samples (a stage run every plant step for a fractional latency)
    o = i[I.out]
    if i[I.exact] == 1:
        bus[o], bus[o + 1], bus[o + 2] = roll, pitch, wrap(yaw)
    else:
        tx, ty, h = f[P.bias], f[P.bias + 1], f[P.bias + 2]
        if i[I.noisy] == 1:
            row = i[I.noise] + 6 * (k // i[I.every] - np.int64(s[S.j0]))
            for c in range(3):
                s[S.drift + c] = f[P.phi] * s[S.drift + c] + f[P.drive + c] * s[row + 3 + c]
            tx += s[S.drift] + f[P.sigma] * s[row]
            ty += s[S.drift + 1] + f[P.sigma + 1] * s[row + 1]
            h += s[S.drift + 2] + f[P.sigma + 2] * s[row + 2]
        cy, sy = math.cos(yaw), math.sin(yaw)  # heading frame → world, then the levelling error
        bus[o], bus[o + 1], bus[o + 2] = rotated_rpy(roll, pitch, yaw, cy * tx - sy * ty + lx,
                                                     sy * tx + cy * ty + ly, h)
    st = i[I.stamp]
    if st + 1 < bus.shape[0]:  # (an offline driver may give a bus for the main slot only)
        bus[st] = bus[B.TIME] - f[P.latency] if filled else s[S.t0]
        bus[st + 1] = 1.0 if filled else 0.0
    s[S.count] += 1.0


@SENSORS.register("ahrs", AhrsConfig, SPEC, ahrs_step,
                  "vehicle attitude (AHRS / INS): rotation error, levelling, latency, presets")
def build_ahrs(cfg: AhrsConfig, ctx) -> Model:
    """Slot ``sensors.<name>`` = vehicle (roll, pitch, yaw) [rad]; ``sensors.<name>.stamp`` =
    (time of validity [s], valid)."""
    every = ctx.every(cfg.rate_hz)
    dt = every * ctx.dt
    m = ctx.steps(cfg.latency_s)  # plant steps
    run = every if m % every == 0 else 1  # the delay line at the sensor rate when it can be
    nlat = m // run
    sigma = np.radians([cfg.noise_deg, cfg.noise_deg, cfg.heading_noise_deg])
    drift = np.radians([cfg.drift_deg, cfg.drift_deg, cfg.heading_drift_deg])
    bias = np.radians(cfg.bias_deg)
    phi = math.exp(-dt / cfg.drift_time_s)
    noisy = bool(np.any(sigma > 0) or np.any(drift > 0))
    level = cfg.leveling_time_s > 0
    exact = not (noisy or level or np.any(bias != 0))
    noise_at = RING + ENTRY * nlat
    start, noise = ctx.rng().spawn(2)

    def fill(first_sample, rows, state):
        noise.standard_normal(out=rows)  # sequential draws: chunking cannot matter

    return Model(params={"sigma": sigma, "phi": phi,
                         "drive": drift * math.sqrt(1.0 - phi * phi),  # stationary σ = drift
                         "bias": bias,
                         "lev_a": math.exp(-run * ctx.dt / cfg.leveling_time_s) if level else 0.0,
                         "lever": cfg.lever_arm_m, "latency": m * ctx.dt},
                 state={"drift": drift * start.standard_normal(3)},  # stationary from the start
                 state_tail=np.zeros(ENTRY * nlat),
                 ints={"every": every, "nlat": nlat, "noise": noise_at, "noisy": int(noisy),
                       "exact": int(exact), "level": int(level)},
                 every=run, prepare=noise_prepare(ctx.name, every, noise_at, 6, fill) if noisy
                 else None)
