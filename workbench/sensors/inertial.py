"""Gyroscope and accelerometer: 3-axis inertial sensors on the dish or on the vehicle base.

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
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Optional, Union

import numpy as np
from pydantic import Field, model_validator

from workbench.components.registry import SENSORS
from workbench.scenario.schema import NonNegative, Positive, Section
from workbench.sensors import _kernels as K
from workbench.sensors.common import (chunk_capacity, latency_samples, make_prepare, period,
                                      sensor_name)

GM_ALLAN_PEAK = 0.6173642831444415
"""Peak of the Allan deviation of a first-order Gauss–Markov process, in units of its σ."""
GM_ALLAN_PEAK_TAU = 1.8926178354517893
"""Where that peak is, in units of the correlation time."""
FLICKER_FLOOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
"""Allan-deviation floor of flicker (bias-instability) noise of coefficient B, in units of B."""

DEG = math.pi / 180.0
UG = 1e-6 * K.G0
EARTH_RATE = 7.292115e-5
"""Earth's rotation rate [rad/s] (WGS-84)."""

Vec3 = tuple[float, float, float]
Row = tuple[float, float, float]
Misalignment = Union[Vec3, tuple[Row, Row, Row]]
"""Three small rotation angles (x, y, z) of the sensor triad, or a 3×3 matrix of off-diagonal
cross-axis terms (diagonal 0): row i is how much sensor axis i sees of each mount axis."""


_Ppm = Annotated[float, Field(gt=-1e6)]


class _Inertial(Section):
    """Keys shared by the gyro and the accelerometer (all optional; defaults: an ideal sensor)."""

    mount: Literal["dish", "base"] = "base"
    rate_hz: Positive = 100.0
    latency_s: NonNegative = 0.0
    bandwidth_hz: Optional[Positive] = None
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


class GyroConfig(_Inertial):
    """3-axis gyro (datasheet units). ``mount = "dish"``: the dish frame's inertial rate (vehicle
    rate plus the joint rates through the DH chain) in dish axes; ``"base"``: the vehicle's, in
    vehicle axes. ``earth_rate`` adds Earth's rotation at the site latitude."""

    type: Literal["gyro"] = "gyro"
    arw_deg_per_sqrt_h: NonNegative = 0.0
    bias_instability_deg_per_h: NonNegative = 0.0
    rrw_deg_per_h_per_sqrt_h: NonNegative = 0.0
    bias_deg_per_h: Vec3 = (0.0, 0.0, 0.0)
    bias_repeatability_deg_per_h: NonNegative = 0.0
    resolution_deg_s: Optional[Positive] = None
    range_deg_s: Optional[Positive] = None
    earth_rate: bool = False


class AccelerometerConfig(_Inertial):
    """3-axis accelerometer (datasheet units): specific force at ``lever_arm_m`` — for ``mount =
    "base"`` the sensor position from the vehicle reference point in vehicle axes; for ``"dish"``
    its position from the dish-frame origin in dish axes (the DH chain adds the dish origin)."""

    type: Literal["accelerometer"] = "accelerometer"
    vrw_ug_per_sqrt_hz: NonNegative = 0.0
    bias_instability_ug: NonNegative = 0.0
    bias_random_walk_ug_per_sqrt_s: NonNegative = 0.0
    bias_ug: Vec3 = (0.0, 0.0, 0.0)
    bias_repeatability_ug: NonNegative = 0.0
    resolution_ug: Optional[Positive] = None
    range_g: Optional[Positive] = None
    lever_arm_m: Vec3 = (0.0, 0.0, 0.0)


def misalignment_matrix(misalignment_mrad) -> np.ndarray:
    """``M`` (sensor ← mount) from the config value: ``R(θ)ᵀ`` for three angles, ``I + m`` for a
    3×3 cross-axis matrix."""
    m = np.asarray(misalignment_mrad, dtype=float) * 1e-3
    if m.shape == (3, 3):
        return np.eye(3) + m
    from scipy.spatial.transform import Rotation

    return Rotation.from_rotvec(m).as_matrix().T


def discretise(white, instability, random_walk, correlation_time, dt):
    """Per-sample noise coefficients at period ``dt`` (SI in, see the module doc).

    Returns
    -------
    dict
        ``white`` σ of n_j; ``gm_sigma`` stationary σ_GM, ``gm_phi`` φ, ``gm_drive`` σ_GM·√(1−φ²);
        ``rw_step`` K·√dt.
    """
    phi = math.exp(-dt / correlation_time)
    sigma = instability * FLICKER_FLOOR / GM_ALLAN_PEAK
    return {"white": white / math.sqrt(dt), "gm_sigma": sigma, "gm_phi": phi,
            "gm_drive": sigma * math.sqrt(-math.expm1(-2.0 * dt / correlation_time)),
            "rw_step": random_walk * math.sqrt(dt)}


def _build_imu(cfg, ctx, name, kind):
    from workbench.sim.runner import Built

    name = sensor_name(cfg, ctx, name)
    where = f"sensors.{name}"
    every, dt = period(ctx, cfg.rate_hz, where)
    n_lat = latency_samples(cfg.latency_s, dt, where)
    gyro = kind == "gyro"
    # Datasheet units to SI, once: rad/s (gyro) or m/s² (accelerometer) and seconds.
    if gyro:
        per_h = DEG / 3600.0
        white, instab = cfg.arw_deg_per_sqrt_h * DEG / 60.0, cfg.bias_instability_deg_per_h * per_h
        walk = cfg.rrw_deg_per_h_per_sqrt_h * per_h / 60.0
        bias = np.asarray(cfg.bias_deg_per_h) * per_h
        repeat = cfg.bias_repeatability_deg_per_h * per_h
        res = None if cfg.resolution_deg_s is None else cfg.resolution_deg_s * DEG
        lim = None if cfg.range_deg_s is None else cfg.range_deg_s * DEG
        lever = (0.0, 0.0, 0.0)
    else:
        white, instab = cfg.vrw_ug_per_sqrt_hz * UG, cfg.bias_instability_ug * UG
        walk = cfg.bias_random_walk_ug_per_sqrt_s * UG
        bias, repeat = np.asarray(cfg.bias_ug) * UG, cfg.bias_repeatability_ug * UG
        res = None if cfg.resolution_ug is None else cfg.resolution_ug * UG
        lim = None if cfg.range_g is None else cfg.range_g * K.G0
        lever = cfg.lever_arm_m

    f = np.zeros(K.F_IMU_SIZE)
    A = np.diag(1.0 + 1e-6 * np.asarray(cfg.scale_factor_ppm)) @ misalignment_matrix(
        cfg.misalignment_mrad)
    f[K.F_A:K.F_A + 9] = A.ravel()
    f[K.F_LPF] = 0.0 if cfg.bandwidth_hz is None else math.exp(-2 * math.pi * cfg.bandwidth_hz * dt)
    f[K.F_RES] = 0.0 if res is None else res
    f[K.F_RANGE] = np.inf if lim is None else lim
    f[K.F_LEVER:K.F_LEVER + 3] = lever
    f[K.F_DH:K.F_DH + K.DH_SIZE] = ctx.plant.dh_array
    f[K.F_DT] = dt
    if gyro and cfg.earth_rate:
        lat = math.radians(ctx.scenario.config.site.latitude_deg)
        f[K.F_EARTH:K.F_EARTH + 3] = EARTH_RATE * np.array([0.0, math.cos(lat), math.sin(lat)])

    rng = ctx.rng(where)
    streams = rng.spawn(4)  # white, Gauss–Markov, random walk, turn-on: one stream per term
    bias = bias + repeat * streams[3].standard_normal(3)
    d = discretise(white, instab, walk, cfg.bias_correlation_time_s, dt)
    noisy = bool(d["white"] > 0 or d["gm_sigma"] > 0 or d["rw_step"] > 0 or np.any(bias != 0))

    ring = K.S_IMU_HEADER
    noise = ring + 3 * n_lat
    i = np.zeros(K.I_IMU_SIZE, dtype=np.int64)
    slot = ctx.layout.add(where, columns=["x", "y", "z"], unit="rad/s" if gyro else "m/s²")
    i[K.I_OUT], i[K.I_EVERY], i[K.I_MOUNT] = slot.offset, every, int(cfg.mount == "dish")
    i[K.I_NLAT], i[K.I_RING], i[K.I_NOISE], i[K.I_NOISY] = n_lat, ring, noise, int(noisy)
    s = np.zeros(noise + (3 * chunk_capacity(ctx, every) if noisy else 0))
    step = K.gyro_step if gyro else K.accelerometer_step
    built = Built(where, step, f, i, s, every, [slot])

    scratch = []  # one reused buffer of normal draws (allocating per chunk costs a third more)

    def fill(first, rows, s):
        m = rows.shape[0]
        if not scratch or scratch[0].shape[0] < m:
            scratch[:] = [np.empty((m, 3))]
        w = scratch[0][:m]
        if d["white"] > 0:
            streams[0].standard_normal(out=rows)
            K.scale_add(rows, d["white"], bias)
        else:
            rows[:] = bias
        if d["gm_sigma"] > 0:
            streams[1].standard_normal(out=w)
            K.add_gauss_markov(w, d["gm_phi"], d["gm_drive"], d["gm_sigma"], first == 0,
                               s[K.S_GM:K.S_GM + 3], rows)
        if d["rw_step"] > 0:
            streams[2].standard_normal(out=w)
            K.add_random_walk(w, d["rw_step"], s[K.S_RW:K.S_RW + 3], rows)

    if noisy:
        built.prepare = make_prepare(built, noise, 3, fill)
    return built


@SENSORS.register("gyro", GyroConfig, "3-axis gyro on the dish or the base (ARW, GM bias, RRW …)")
def build_gyro(cfg: GyroConfig, ctx, name: str | None = None):
    """Build a gyro; slot ``sensors.<name>`` = (x, y, z) [rad/s] in the sensor frame."""
    return _build_imu(cfg, ctx, name, "gyro")


@SENSORS.register("accelerometer", AccelerometerConfig,
                  "3-axis accelerometer: specific force with lever arm (VRW, GM bias …)")
def build_accelerometer(cfg: AccelerometerConfig, ctx, name: str | None = None):
    """Build an accelerometer; slot ``sensors.<name>`` = (x, y, z) [m/s²] in the sensor frame."""
    return _build_imu(cfg, ctx, name, "accelerometer")
