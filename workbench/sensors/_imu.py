"""The 3-axis inertial sensor model shared by the gyro and the accelerometer (on the dish or the base).

Measurement model, per sample ``j`` at ``t_k`` (``k = j·every``), ``x`` the true vector in the
sensor frame (gyro: inertial angular rate; accelerometer: specific force ``a − g``)::

    u = diag(1 + s)·M·x                       scale factor s, misalignment M (rows: sensor axes)
    y_j = e^{−2π·f_c·Δt}·y_{j−1} + (1 − e^{−2π·f_c·Δt})·u_j     first-order bandwidth f_c, exact
                                               for u_j held over (t_{j−1}, t_j]; y_0 = u_0
    z = y + b + b_turn-on + b_GM,j + b_RW,j + n_j
    out = clip(round(z / resolution)·resolution, ±range), delayed by latency/Δt samples (the
          first reading fills the delay line: the sensor was on before t = 0)

The true vector comes from the truth block of the bus: the vehicle's ω, α (body frame) and linear
acceleration (world, without gravity), and for ``mount = "dish"`` the joint angles and rates carried
through the DH chain (:mod:`workbench.sensors._kernels`). The joint accelerations the dish
accelerometer needs are not on the bus; they are the backward difference of the joint rates over
one sensor period (0 at the first sample).

The noise terms are specified at the output, the way datasheets measure them (Allan deviation of a
static record), so the bandwidth filter acts on the motion only. Discretisation at the sensor
period ``Δt`` (IEEE Std 952 / 1293 noise terms):

* white noise (angle / velocity random walk ``N``): ``n_j ~ N(0, N²/Δt)``, so that the Allan
  deviation is ``σ(τ) = N/√τ`` and ``σ(1 s) = N``. A noise density in ``/√Hz`` is the same number
  as the random walk in ``/√s`` (the industry convention ``ARW[°/√h] = ND[°/s/√Hz]·60``).
* rate / acceleration random walk ``K``: ``b_RW,j = b_RW,j−1 + K·√Δt·w_j`` from 0, so
  ``σ(τ) = K·√(τ/3)``.
* bias instability ``B``, a first-order Gauss–Markov process of correlation time ``T``:
  ``b_GM,j = φ·b_GM,j−1 + σ_GM·√(1 − φ²)·w_j``, ``φ = e^{−Δt/T}`` (exact), stationary from the
  start. Its Allan variance is ``σ²(τ) = (2σ_GM²T/τ)·[1 − T/(2τ)·(3 − 4e^{−τ/T} + e^{−2τ/T})]``,
  which peaks at ``τ ≈ 1.893·T`` with ``σ = 0.6174·σ_GM`` (:data:`GM_ALLAN_PEAK`). A datasheet's
  ``B`` is read off the flicker floor of the Allan curve, ``σ_floor = √(2 ln 2/π)·B = 0.6643·B``
  (:data:`FLICKER_FLOOR`). So ``σ_GM = 0.6643/0.6174·B = 1.0760·B``: the Gauss–Markov hump sits
  exactly at the level where the datasheet's floor is. (Taking ``σ_GM = B`` would read 7 % low.)
* constant bias ``b`` and run-to-run ``b_turn-on ~ N(0, repeatability²)``, drawn once per run.

The two bias processes are advanced at knots :data:`BIAS_KNOT_S` apart (every 10 samples of a
1 kHz gyro; the same recursions with ``Δt`` the knot spacing) and interpolated linearly between
them (:func:`draw_noise`): their Allan curves are unchanged from the knot spacing up, and below
it the white noise is 10⁴ times stronger. It saves two thirds of the random numbers of a
three-term sensor.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numba as nb
import numpy as np
from pydantic import Field, model_validator

from workbench.components import Fields, Model, Output, Spec, bus as B
from workbench.components.schema import NonNegative, Positive, Section
from workbench.models.kinematics_nb import (
    DH_SIZE,
    DH_STRIDE,
    _cross,
    _identity,
    _link,
    rpy_to_matrix,
)
from workbench.sensors._noise import HEADER, noise_prepare

GM_ALLAN_PEAK = 0.6173642831444415
"""Peak of the Allan deviation of a first-order Gauss–Markov process, in units of its σ."""
GM_ALLAN_PEAK_TAU = 1.8926178354517893
"""Where that peak is, in units of the correlation time."""
FLICKER_FLOOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
"""Allan-deviation floor of flicker (bias-instability) noise of coefficient B, in units of B."""

G0 = 9.80665
"""Standard gravity [m/s²]; ``g_world = (0, 0, −G0)`` in ENU."""
DEG = math.pi / 180.0
UG = 1e-6 * G0
EARTH_RATE = 7.292115e-5
"""Earth's rotation rate [rad/s] (WGS-84)."""

Vec3 = tuple[float, float, float]
Row = tuple[float, float, float]
Misalignment = Vec3 | tuple[Row, Row, Row]
"""Three small rotation angles (x, y, z) of the sensor triad, or a 3×3 matrix of off-diagonal
cross-axis terms (diagonal 0): row i is how much sensor axis i sees of each mount axis."""

_Ppm = Annotated[float, Field(gt=-1e6)]


class InertialConfig(Section):
    """Keys shared by the gyro and the accelerometer (all optional; defaults: an ideal sensor)."""

    mount: Literal["dish", "base"] = "base"
    rate_hz: Positive = 100.0
    latency_s: NonNegative = 0.0
    bandwidth_hz: Positive | None = None
    bias_correlation_time_s: Positive = 100.0
    scale_factor_ppm: tuple[_Ppm, _Ppm, _Ppm] = (0.0, 0.0, 0.0)
    misalignment_mrad: Misalignment = (0.0, 0.0, 0.0)

    @model_validator(mode="after")
    def _shapes(self):
        m = self.misalignment_mrad
        if isinstance(m[0], tuple) and any(m[a][a] != 0.0 for a in range(3)):
            raise ValueError("misalignment_mrad: a 3×3 matrix holds cross-axis terms only; its "
                             "diagonal must be 0 (use scale_factor_ppm)")
        return self


PARAMS = Fields(A=9, lpf=1, res=1, range=1, lever=3, dh=DH_SIZE, dt=1, earth=3)
"""``A``: diag(1 + scale factor)·misalignment (row-major); ``lpf``: exp(−2π·bandwidth·Δt), 0
without a filter; ``res``: quantisation step (0: none); ``range``: saturation (inf: none);
``lever``: sensor position (base: vehicle frame; dish: dish frame, from the dish origin); ``dh``:
the packed DH table; ``dt``: the sensor period [s]; ``earth``: Earth's rate in world coordinates."""
STATE = Fields(**HEADER, lpf=3, qd=3, gm=6, rw=6, R=9, w=3, al=3, ac=3)
"""Low-pass filter state; joint rates at the previous sample (q̈ by difference); the Gauss–Markov
and random-walk biases at the knots before and after the current sample, carried between chunks
(Python side); scratch rotation, ω, α and specific
acceleration. Then the delay line (3 per sample of latency), then the noise rows."""
INTS = Fields(every=1, mount=1, nlat=1, ring=1, noise=1, noisy=1)
"""Plant steps per sample; 0 base, 1 dish; latency in samples; state offsets of the delay line and
of the noise rows; 1 when the noise rows are filled."""


def imu_spec(unit: str) -> Spec:
    """The layout of a 3-axis inertial sensor whose output is in ``unit``."""
    return Spec(params=PARAMS, state=STATE, ints=INTS,
                outputs=(Output(columns=("x", "y", "z"), unit=unit),),
                noise_width=3, reads_truth=True)


_LAYOUT = imu_spec("")
P, S, I = _LAYOUT.P, _LAYOUT.S, _LAYOUT.I


@nb.njit(cache=True, inline="always")
def _rigid(w, al, acc, r0, r1, r2):
    """``acc += α × r + ω × (ω × r)``: a point ``r`` of a rigid body."""
    t0, t1, t2 = _cross(al[0], al[1], al[2], r0, r1, r2)
    u0, u1, u2 = _cross(w[0], w[1], w[2], r0, r1, r2)
    v0, v1, v2 = _cross(w[0], w[1], w[2], u0, u1, u2)
    acc[0] += t0 + v0
    acc[1] += t1 + v1
    acc[2] += t2 + v2


@nb.njit(cache=True, inline="always")
def chain(dh, q, qd, qdd, accel, R, w, al, acc):
    """Carry ω (and, with ``accel``, α and the acceleration) through the links; see module doc.

    ``R`` must hold the identity on entry and holds ``R_vehicle_dish`` on return; all vectors are in
    vehicle coordinates.
    """
    for j in range(3):
        zx, zy, zz, x0, x1, x2 = _link(dh, j, q, R)
        if accel:
            c0, c1, c2 = _cross(w[0], w[1], w[2], zx, zy, zz)
            al[0] += qdd[j] * zx + qd[j] * c0
            al[1] += qdd[j] * zy + qd[j] * c1
            al[2] += qdd[j] * zz + qd[j] * c2
        w[0] += qd[j] * zx
        w[1] += qd[j] * zy
        w[2] += qd[j] * zz
        if accel:
            a, d = dh[DH_STRIDE * j], dh[DH_STRIDE * j + 1]
            _rigid(w, al, acc, d * zx + a * x0, d * zy + a * x1, d * zz + a * x2)


@nb.njit(cache=True, inline="always")
def imu_motion(f, i, s, bus, accel):
    """Inertial ω and specific force of the sensor into s[S.w], s[S.ac] (vehicle coords) and
    ``R_vehicle_sensor`` into s[S.R]."""
    R, w, al, acc = s[S.R:S.R + 9], s[S.w:S.w + 3], s[S.al:S.al + 3], s[S.ac:S.ac + 3]
    earth = f[P.earth] != 0.0 or f[P.earth + 1] != 0.0 or f[P.earth + 2] != 0.0
    if accel or earth:  # the vehicle attitude matters only for world-frame vectors
        rpy_to_matrix(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2], R)
    for c in range(3):  # R is world ← vehicle here: rotate world vectors into the vehicle
        w[c] = bus[B.VEH_OMEGA + c]
        if earth:
            w[c] += R[c] * f[P.earth] + R[3 + c] * f[P.earth + 1] + R[6 + c] * f[P.earth + 2]
        al[c] = bus[B.VEH_ALPHA + c]
        if accel:
            acc[c] = R[c] * bus[B.VEH_ACCEL] + R[3 + c] * bus[B.VEH_ACCEL + 1] \
                + R[6 + c] * (bus[B.VEH_ACCEL + 2] + G0)
    _identity(R)
    if i[I.mount] == 1:
        q, qd = bus[B.Q:B.Q + 3], bus[B.QD:B.QD + 3]
        prev = s[S.qd:S.qd + 3]
        if s[S.count] == 0:
            for c in range(3):
                prev[c] = qd[c]
        for c in range(3):  # q̈ by backward difference over the sensor period, in place
            prev[c] = (qd[c] - prev[c]) / f[P.dt]
        chain(f[P.dh:P.dh + DH_SIZE], q, qd, prev, accel, R, w, al, acc)
        for c in range(3):
            prev[c] = qd[c]
    if accel:
        L = f[P.lever:P.lever + 3]
        _rigid(w, al, acc, R[0] * L[0] + R[1] * L[1] + R[2] * L[2],
               R[3] * L[0] + R[4] * L[1] + R[5] * L[2], R[6] * L[0] + R[7] * L[1] + R[8] * L[2])


@nb.njit(cache=True, inline="always")
def measure(f, i, s, bus, k, v):
    """:func:`measure_axes` of the true vector ``v`` (vehicle coords) in the sensor axes
    ``R^T·v`` (``R = R_vehicle_sensor`` in s[S.R])."""
    R = s[S.R:S.R + 9]
    measure_axes(f, i, s, bus, k, R[0] * v[0] + R[3] * v[1] + R[6] * v[2],
                 R[1] * v[0] + R[4] * v[1] + R[7] * v[2], R[2] * v[0] + R[5] * v[1] + R[8] * v[2])


@nb.njit(cache=True, inline="always")
def measure_axes(f, i, s, bus, k, x0, x1, x2):
    """The error chain on the true vector ``x`` in sensor axes: scale/misalignment → low-pass →
    + noise and biases → quantisation → saturation → delay."""
    first = s[S.count] == 0
    a = f[P.lpf]
    row = i[I.noise] + 3 * (k // i[I.every] - np.int64(s[S.j0]))
    res, lim = f[P.res], f[P.range]
    n = i[I.nlat]
    slot = i[I.ring] + 3 * (np.int64(s[S.count]) % n) if n > 0 else 0
    for c in range(3):
        u = f[P.A + 3 * c] * x0 + f[P.A + 3 * c + 1] * x1 + f[P.A + 3 * c + 2] * x2
        if a != 0.0:
            u = u if first else a * s[S.lpf + c] + (1.0 - a) * u
            s[S.lpf + c] = u
        out = u
        if i[I.noisy] == 1:
            out += s[row + c]
        if res > 0.0:
            out = math.floor(out / res + 0.5) * res
        out = min(max(out, -lim), lim)
        if n > 0:
            if first:
                for m in range(n):
                    s[i[I.ring] + 3 * m + c] = out
            held = s[slot + c]
            s[slot + c] = out
            out = held
        bus[i[I.out] + c] = out
    s[S.count] += 1.0


# ------------------------------------------------------------------------------------------- noise
@nb.njit(cache=True)
def draw_noise(white, gm, walk, sigma_white, bias, phi, drive, sigma_gm, first, gm_state, step,
               rw_state, knot, j0, rows):
    """One chunk's noise rows (m, 3), in one compiled pass: ``rows[j] = σ_w·n_j + bias + b_j +
    r_j``, sample ``j0 + j`` of the run.

    The bias processes change over seconds to hours: they are advanced every ``knot`` samples
    (the samples ``j ≡ 0 mod knot``) and linear in between — the Gauss–Markov bias ``b_{i+1} =
    φ·b_i + c·u_i`` (``b_0 = σ_GM·u``, its stationary start, when ``first``) and the random walk
    ``r_{i+1} = r_i + K√(knot·dt)·v_i`` (``r_0 = 0``), ``φ``, ``c`` and the step given for the
    knot spacing (:func:`discretise`). Between two knots the interpolation leaves out the
    process's own wander, whose variance is below ``(K²·knot·dt)/4`` (the random walk's bridge):
    ~10⁻¹⁴ (rad/s)² for a tactical gyro at 10 ms knots, against the 10⁻⁶ of its white noise
    per sample.

    ``white``, ``gm``, ``walk``: the terms' own ``numpy.random.Generator`` streams, or ``None``
    for a term that is off (its stream is not drawn from). Each stream is drawn in sample order,
    axis by axis (the white noise every sample: the order of ``Generator.standard_normal(out=
    rows)``; the biases at their knots), and numba's ``standard_normal`` is numpy's algorithm on
    the same bit generator, so the numbers are the ones numpy would draw (tests/test_sensors.py).
    ``gm_state`` / ``rw_state`` (6) carry each process at the knot before and the knot after the
    current sample between chunks."""
    if first and gm is not None and rows.shape[0] > 0:
        for c in range(3):  # the stationary start, the knot "after" sample −1
            gm_state[3 + c] = sigma_gm * gm.standard_normal()
    for j in range(rows.shape[0]):
        at_knot = (j0 + j) % knot == 0
        for c in range(3):
            v = bias[c]
            if white is not None:
                v = sigma_white * white.standard_normal() + bias[c]
            if gm is not None:
                if at_knot:
                    gm_state[c] = gm_state[3 + c]
                    gm_state[3 + c] = phi * gm_state[c] + drive * gm.standard_normal()
                w = ((j0 + j) % knot) / knot
                v += gm_state[c] + w * (gm_state[3 + c] - gm_state[c])
            if walk is not None:
                if at_knot:
                    rw_state[c] = rw_state[3 + c]
                    rw_state[3 + c] = rw_state[c] + step * walk.standard_normal()
                w = ((j0 + j) % knot) / knot
                v += rw_state[c] + w * (rw_state[3 + c] - rw_state[c])
            rows[j, c] = v


# ------------------------------------------------------------------------------------------ builder
def misalignment_matrix(misalignment_mrad) -> np.ndarray:
    """``M`` (sensor ← mount) from the config value: ``R(θ)ᵀ`` for three angles, ``I + m`` for a
    3×3 cross-axis matrix."""
    m = np.asarray(misalignment_mrad, dtype=float) * 1e-3
    if m.shape == (3, 3):
        return np.eye(3) + m
    if not m.any():  # aligned: the identity, without scipy's ~50 ms import
        return np.eye(3)
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(m).as_matrix().T


BIAS_KNOT_S = 0.01
"""Spacing of the bias processes' knots [s] (:func:`draw_noise`): a whole number of sensor
samples, at most this long (every sample for a sensor slower than 100 Hz)."""


def bias_knot(dt: float) -> int:
    """Samples between the bias processes' knots at sample period ``dt``."""
    return max(1, int(math.floor(BIAS_KNOT_S / dt * (1 + 1e-9))))


def discretise(white, instability, random_walk, correlation_time, dt, knot=1):
    """Noise coefficients at sample period ``dt``, the bias processes' at ``knot`` samples
    (SI in, see the module doc).

    Returns
    -------
    dict
        ``white`` σ of n_j; ``gm_sigma`` stationary σ_GM, ``gm_phi`` φ, ``gm_drive``
        σ_GM·√(1−φ²) (φ = e^{−knot·dt/T}); ``rw_step`` K·√(knot·dt).
    """
    step = knot * dt
    phi = math.exp(-step / correlation_time)
    sigma = instability * FLICKER_FLOOR / GM_ALLAN_PEAK
    return {"white": white / math.sqrt(dt), "gm_sigma": sigma, "gm_phi": phi,
            "gm_drive": sigma * math.sqrt(-math.expm1(-2.0 * step / correlation_time)),
            "rw_step": random_walk * math.sqrt(step)}


def build_imu(cfg, ctx, *, white, instability, walk, bias, repeat, res, lim, lever,
              earth=None) -> Model:
    """The model of a 3-axis inertial sensor from its error terms in SI units (see the module
    doc): white noise, bias instability, random walk, constant and run-to-run bias, resolution,
    range, lever arm, and Earth's rate in world coordinates (gyro)."""
    every = ctx.every(cfg.rate_hz)
    dt = every * ctx.dt
    n_lat = ctx.steps(cfg.latency_s, dt)
    A = np.diag(1.0 + 1e-6 * np.asarray(cfg.scale_factor_ppm)) @ misalignment_matrix(
        cfg.misalignment_mrad)
    params = {"A": A, "lpf": 0.0 if cfg.bandwidth_hz is None else
              math.exp(-2 * math.pi * cfg.bandwidth_hz * dt),
              "res": 0.0 if res is None else res, "range": np.inf if lim is None else lim,
              "lever": lever, "dh": ctx.plant.dh_array, "dt": dt}
    if earth is not None:
        params["earth"] = earth
    streams = ctx.rng().spawn(4)  # white, Gauss–Markov, random walk, turn-on: one per term
    bias = bias + repeat * streams[3].standard_normal(3)
    knot = bias_knot(dt)
    d = discretise(white, instability, walk, cfg.bias_correlation_time_s, dt, knot)
    noisy = bool(d["white"] > 0 or d["gm_sigma"] > 0 or d["rw_step"] > 0 or np.any(bias != 0))
    ring = STATE.size
    noise = ring + 3 * n_lat
    ints = {"every": every, "mount": int(cfg.mount == "dish"), "nlat": n_lat, "ring": ring,
            "noise": noise, "noisy": int(noisy)}
    on = [streams[0] if d["white"] > 0 else None, streams[1] if d["gm_sigma"] > 0 else None,
          streams[2] if d["rw_step"] > 0 else None]

    def fill(first, rows, s):
        draw_noise(*on, d["white"], bias, d["gm_phi"], d["gm_drive"], d["gm_sigma"], first == 0,
                   s[S.gm:S.gm + 6], d["rw_step"], s[S.rw:S.rw + 6], knot, first, rows)

    return Model(params=params, ints=ints, state_tail=np.zeros(3 * n_lat), every=every,
                 prepare=noise_prepare(ctx.name, every, noise, 3, fill) if noisy else None)
