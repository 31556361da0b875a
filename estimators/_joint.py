"""What the joint-angle estimators (``kalman``, ``complementary``) share: their inputs, outputs and
the measurement they derive from the sensors.

Inputs, from the bus (named sensors of the scenario):

- ``encoder``: joint angles (an ``encoder`` sensor);
- ``gyro``: a dish-mounted 3-axis gyro, and optionally ``base_gyro`` on the vehicle. The per-axis
  rate measurement is the joint-rate vector that explains the relative angular velocity,
  ``R_vd·ω_dish − ω_base = Σ z_j q̇_j`` (:func:`workbench.models.kinematics_nb.joint_rates`,
  evaluated at the encoder angles). Without a base gyro the vehicle's own rotation is taken as
  zero, which is right only for a static base.

Output slot (``estimator``): ``angle_<axis>``, ``rate_<axis>``, ``bias_<axis>`` (the rate
measurement's bias) and ``var_angle_<axis>`` (the filter's angle variance; 0 for the
complementary filter). The estimators read sensor slots only, never the truth, so replaying a log
reproduces their estimates bit for bit.
"""

from __future__ import annotations

import numba as nb

from workbench import AXES
from workbench.components import Input, Output, Scored
from workbench.components.schema import Positive, Section
from workbench.errors import WorkbenchError
from workbench.models.kinematics_nb import chain_frames, solve_axes

COLUMNS = (tuple(f"angle_{a}" for a in AXES) + tuple(f"rate_{a}" for a in AXES)
           + tuple(f"bias_{a}" for a in AXES) + tuple(f"var_angle_{a}" for a in AXES))
INPUTS = (Input("encoder", 3, "sensors.{encoder}"), Input("gyro", 3, "sensors.{gyro}"),
          Input("base_gyro", 3, "sensors.{base_gyro}", optional=True))
OUTPUTS = (Output(columns=COLUMNS),)
SCORED = (Scored("angle", "q", angle=True), Scored("rate", "qd"))
"""What the runner scores the estimates against (joint angles and rates)."""


class JointInputs(Section):
    """The keys naming the sensors (and the rate) of a joint-angle estimator."""

    rate_hz: Positive | None = None  # default: the plant rate
    encoder: str = "encoder"
    gyro: str = "gyro"
    base_gyro: str | None = None


@nb.njit(cache=True, inline="always")
def joint_measurements(f, dh, i, enc, gyro, base, bus):
    """Encoder angles and the gyro-derived joint rates, as scalars (no scratch, no views):
    ``R_vd·ω_dish − ω_base = Σ z_j q̇_j`` at the encoder angles. ``dh``: where the packed DH table
    is in ``f``; ``enc``, ``gyro``, ``base``: where the inputs' offsets are in ``i``."""
    e, g, b = i[enc], i[gyro], i[base]
    a0, a1, a2 = bus[e], bus[e + 1], bus[e + 2]
    R, z0, z1, z2 = chain_frames(f, dh, a0, a1, a2)
    w0, w1, w2 = bus[g], bus[g + 1], bus[g + 2]
    r0 = R[0] * w0 + R[1] * w1 + R[2] * w2
    r1 = R[3] * w0 + R[4] * w1 + R[5] * w2
    r2 = R[6] * w0 + R[7] * w1 + R[8] * w2
    if b >= 0:
        r0, r1, r2 = r0 - bus[b], r1 - bus[b + 1], r2 - bus[b + 2]
    return (a0, a1, a2), solve_axes(z0, z1, z2, r0, r1, r2)


def period(cfg: JointInputs, ctx) -> tuple[int, float]:
    """(plant steps per update, update period [s]); the gyro must be on the dish."""
    gyro_cfg = ctx.sensor_config(cfg.gyro)
    if gyro_cfg is not None and getattr(gyro_cfg, "mount", "dish") != "dish":
        raise WorkbenchError(f"{ctx.where}.gyro: sensor {cfg.gyro!r} must be mounted on the dish")
    every = ctx.every(cfg.rate_hz)
    return every, every * ctx.dt
