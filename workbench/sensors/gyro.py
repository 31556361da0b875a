"""``gyro``: a 3-axis gyroscope on the dish or on the vehicle base (error model: :mod:`._imu`).

``mount = "dish"``: the dish frame's inertial rate (vehicle rate plus the joint rates through the
DH chain) in dish axes; ``"base"``: the vehicle's, in vehicle axes. ``earth_rate`` adds Earth's
rotation at the site latitude. Slot ``sensors.<name>`` = (x, y, z) [rad/s] in the sensor frame.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from workbench.components import SENSORS, bus as B, step_kernel
from workbench.components.schema import NonNegative, Positive
from workbench.models.kinematics_nb import rpy_to_matrix
from workbench.sensors._imu import (
    DEG,
    EARTH_RATE,
    I,
    InertialConfig,
    P,
    S,
    Vec3,
    build_imu,
    imu_spec,
    measure_axes,
)


class GyroConfig(InertialConfig):
    """3-axis gyro (datasheet units). ``mount = "dish"``: the dish frame's inertial rate (vehicle
    rate plus the joint rates through the DH chain) in dish axes; ``"base"``: the vehicle's, in
    vehicle axes. ``earth_rate`` adds Earth's rotation at the site latitude."""

    type: Literal["gyro"] = "gyro"
    arw_deg_per_sqrt_h: NonNegative = 0.0
    bias_instability_deg_per_h: NonNegative = 0.0
    rrw_deg_per_h_per_sqrt_h: NonNegative = 0.0
    bias_deg_per_h: Vec3 = (0.0, 0.0, 0.0)
    bias_repeatability_deg_per_h: NonNegative = 0.0
    resolution_deg_s: Positive | None = None
    range_deg_s: Positive | None = None
    earth_rate: bool = False


SPEC = imu_spec("rad/s")


@step_kernel
def gyro_step(f, i, s, bus, k):
    """3-axis gyro: inertial angular rate of its mount, in the sensor frame, through the errors.

    ``ω = ω_vehicle (+ Earth's rate) + Σ_j z_j q̇_j`` (dish mount), seen in the mount's axes; the
    joint axes and ``R_vehicle_dish`` at the true angles come from the loop block, where the
    loop writes them once per step."""
    w0, w1, w2 = bus[B.VEH_OMEGA], bus[B.VEH_OMEGA + 1], bus[B.VEH_OMEGA + 2]
    if f[P.earth] != 0.0 or f[P.earth + 1] != 0.0 or f[P.earth + 2] != 0.0:
        Rw = s[S.R:S.R + 9]  # world ← vehicle: rotate the world-frame Earth rate into the vehicle
        rpy_to_matrix(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2], Rw)
        e0, e1, e2 = f[P.earth], f[P.earth + 1], f[P.earth + 2]
        w0 += Rw[0] * e0 + Rw[3] * e1 + Rw[6] * e2
        w1 += Rw[1] * e0 + Rw[4] * e1 + Rw[7] * e2
        w2 += Rw[2] * e0 + Rw[5] * e1 + Rw[8] * e2
    if i[I.mount] == 1:  # the chain at the true angles, from the loop block
        d0, d1, d2 = bus[B.QD], bus[B.QD + 1], bus[B.QD + 2]
        z = B.JOINT_AXES
        w0 += bus[z] * d0 + bus[z + 3] * d1 + bus[z + 6] * d2
        w1 += bus[z + 1] * d0 + bus[z + 4] * d1 + bus[z + 7] * d2
        w2 += bus[z + 2] * d0 + bus[z + 5] * d1 + bus[z + 8] * d2
        R = B.R_VD
        measure_axes(f, i, s, bus, k, bus[R] * w0 + bus[R + 3] * w1 + bus[R + 6] * w2,
                     bus[R + 1] * w0 + bus[R + 4] * w1 + bus[R + 7] * w2,
                     bus[R + 2] * w0 + bus[R + 5] * w1 + bus[R + 8] * w2)
    else:
        measure_axes(f, i, s, bus, k, w0, w1, w2)


@SENSORS.register("gyro", GyroConfig, SPEC, gyro_step,
                  "3-axis gyro on the dish or the base (ARW, GM bias, RRW …)")
def build_gyro(cfg: GyroConfig, ctx):
    """Datasheet units to SI, once: rad/s and seconds."""
    per_h = DEG / 3600.0
    earth = None
    if cfg.earth_rate:
        lat = math.radians(ctx.scenario.config.site.latitude_deg)
        earth = EARTH_RATE * np.array([0.0, math.cos(lat), math.sin(lat)])
    return build_imu(cfg, ctx, white=cfg.arw_deg_per_sqrt_h * DEG / 60.0,
                     instability=cfg.bias_instability_deg_per_h * per_h,
                     walk=cfg.rrw_deg_per_h_per_sqrt_h * per_h / 60.0,
                     bias=np.asarray(cfg.bias_deg_per_h) * per_h,
                     repeat=cfg.bias_repeatability_deg_per_h * per_h,
                     res=None if cfg.resolution_deg_s is None else cfg.resolution_deg_s * DEG,
                     lim=None if cfg.range_deg_s is None else cfg.range_deg_s * DEG,
                     lever=(0.0, 0.0, 0.0), earth=earth)
