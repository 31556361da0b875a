"""``accelerometer``: a 3-axis accelerometer on the dish or the vehicle base (error model:
:mod:`._imu`). It measures the specific force ``a − g`` at ``lever_arm_m``: for ``mount =
"base"`` the sensor position from the vehicle reference point in vehicle axes; for ``"dish"`` its
position from the dish-frame origin in dish axes (the DH chain adds the dish origin). Slot
``sensors.<name>`` = (x, y, z) [m/s²] in the sensor frame.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from workbench.components import SENSORS, step_kernel
from workbench.components.schema import NonNegative, Positive
from workbench.sensors._imu import (
    G0,
    UG,
    InertialConfig,
    S,
    Vec3,
    build_imu,
    imu_motion,
    imu_spec,
    measure,
)


class AccelerometerConfig(InertialConfig):
    """3-axis accelerometer (datasheet units): specific force at ``lever_arm_m`` — for ``mount =
    "base"`` the sensor position from the vehicle reference point in vehicle axes; for ``"dish"``
    its position from the dish-frame origin in dish axes (the DH chain adds the dish origin)."""

    type: Literal["accelerometer"] = "accelerometer"
    vrw_ug_per_sqrt_hz: NonNegative = 0.0
    bias_instability_ug: NonNegative = 0.0
    bias_random_walk_ug_per_sqrt_s: NonNegative = 0.0
    bias_ug: Vec3 = (0.0, 0.0, 0.0)
    bias_repeatability_ug: NonNegative = 0.0
    resolution_ug: Positive | None = None
    range_g: Positive | None = None
    lever_arm_m: Vec3 = (0.0, 0.0, 0.0)


SPEC = imu_spec("m/s²")


@step_kernel
def accelerometer_step(f, i, s, bus, k):
    """3-axis accelerometer: specific force ``a − g`` at its position, in the sensor frame."""
    imu_motion(f, i, s, bus, True)
    measure(f, i, s, bus, k, s[S.ac:S.ac + 3])


@SENSORS.register("accelerometer", AccelerometerConfig, SPEC, accelerometer_step,
                  "3-axis accelerometer: specific force with lever arm (VRW, GM bias …)")
def build_accelerometer(cfg: AccelerometerConfig, ctx):
    """Datasheet units to SI, once: m/s² and seconds."""
    return build_imu(cfg, ctx, white=cfg.vrw_ug_per_sqrt_hz * UG,
                     instability=cfg.bias_instability_ug * UG,
                     walk=cfg.bias_random_walk_ug_per_sqrt_s * UG,
                     bias=np.asarray(cfg.bias_ug) * UG, repeat=cfg.bias_repeatability_ug * UG,
                     res=None if cfg.resolution_ug is None else cfg.resolution_ug * UG,
                     lim=None if cfg.range_g is None else cfg.range_g * G0,
                     lever=cfg.lever_arm_m)
