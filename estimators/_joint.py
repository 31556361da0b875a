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
complementary filter), ``health_gyro``, ``health_encoder`` (1: used, 0: detected faulty and left
out). The estimators read sensor slots only, never the truth, so replaying a log reproduces their
estimates bit for bit.

The encoder reading is a counter's: the last line passed (``floor``), on average half a count
behind the angle. The estimators know it: their angle measurement is the middle of the count,
reading + ½ count (from the encoder's declared ``counts_per_rev``), so the quantisation is a
zero-mean error of ``count/√12``, not a bias.

Fault detection (``fdir``), from the sensors alone:

- *a frozen gyro*: a real gyro's noise never repeats, so ``repeat_samples`` identical samples in a
  row on any axis (of the dish or base gyro) mean a dead, stuck, stale or clipped output (a gyro
  declared noise-free is not checked: it may legitimately repeat); an output at its declared
  range is saturated. Either marks the gyro faulty for ``holdoff_s`` after the last symptom;
- *a gyro spike or runaway*: the rate measurement against the prediction, beyond
  ``rate_gate_deg_s`` (default: 10σ of its noise plus twice the innovation that the axis's full
  torque, as a constant acceleration, settles at in the filter): the sample is not used;
  ``persist_s`` of such samples mark the gyro faulty;
- *an encoder glitch*: the angle measurement against the prediction beyond ``angle_gate_deg``: not
  used while the gyro carries the estimate, for at most ``encoder_realign_s`` (then it is the
  estimate that is off, and the encoder is taken again).

A gyro marked faulty leaves the rate measurement out: the filter runs on the encoder alone (its
steady-state gain for that measurement); an encoder left out, on the gyro alone.
"""

from __future__ import annotations

from typing import Annotated

import numba as nb
import numpy as np
from pydantic import Field

from workbench import AXES
from workbench.components import FLAG, Fields, Input, Output, Scored
from workbench.components.schema import Positive, Section
from workbench.errors import WorkbenchError
from workbench.models.kinematics_nb import chain_frames, solve_axes

COLUMNS = (tuple(f"angle_{a}" for a in AXES) + tuple(f"rate_{a}" for a in AXES)
           + tuple(f"bias_{a}" for a in AXES) + tuple(f"var_angle_{a}" for a in AXES)
           + ("health_gyro", "health_encoder"))
INPUTS = (Input("encoder", 3, "sensors.{encoder}"), Input("gyro", 3, "sensors.{gyro}"),
          Input("base_gyro", 3, "sensors.{base_gyro}", optional=True))
OUTPUTS = (Output(columns=COLUMNS, unit={"angle": "rad", "rate": "rad/s", "bias": "rad/s",
                                         "var_angle": "rad²", "health": FLAG}),)
SCORED = (Scored("angle", "q", angle=True), Scored("rate", "qd"))
"""What the runner scores the estimates against (joint angles and rates)."""


class JointInputs(Section):
    """The keys naming the sensors (and the rate) of a joint-angle estimator, and its fault
    detection (see :mod:`estimators._joint`)."""

    rate_hz: Positive | None = None  # default: the plant rate
    encoder: str = "encoder"
    gyro: str = "gyro"
    base_gyro: str | None = None
    fdir: bool = True
    repeat_samples: Annotated[int, Field(ge=2)] = 3
    rate_gate_deg_s: Positive | None = None
    angle_gate_deg: Positive = 0.05
    persist_s: Positive = 0.02
    holdoff_s: Positive = 0.1
    encoder_realign_s: Positive = 0.5


FDIR = Fields(enabled=1, repeat=1, gyro_every=1, range=1, rate_gate=3, angle_gate=1,
              persist=1, holdoff=1, realign=1, half=3)
"""Parameters of the fault detection (times in estimator steps, angles in rad): on/off, identical
samples that make a frozen gyro, the gyro period (plant steps), its declared range (inf: none),
the rate and angle gates, then the half count added to the encoder reading."""
FDIR_STATE = Fields(last=6, repeats=1, bad=1, rate_rejected=1, enc_rejected=3, was_bad=1)
"""State: the last dish and base gyro samples, identical samples in a row, steps of faulty gyro
left, rate samples rejected in a row, encoder samples rejected in a row (per axis), whether the
gyro was left out at the previous step."""
FP, FS = FDIR.at, FDIR_STATE.at


@nb.njit(cache=True, inline="always")
def gyro_frozen(f, po, s, so, i, gyro, base, bus, k):
    """The frozen / saturated-gyro check of one step; returns whether the gyro is usable."""
    if f[po + FP.enabled] == 0.0:
        return True
    every = np.int64(f[po + FP.gyro_every])
    if k % every == 0:
        g, b = i[gyro], i[base]
        same = False
        hit = False
        for c in range(3):
            v = bus[g + c]
            same = same or v == s[so + FS.last + c]
            s[so + FS.last + c] = v
            hit = hit or abs(v) >= f[po + FP.range]
            if b >= 0:
                w = bus[b + c]
                same = same or w == s[so + FS.last + 3 + c]
                s[so + FS.last + 3 + c] = w
                hit = hit or abs(w) >= f[po + FP.range]
        s[so + FS.repeats] = s[so + FS.repeats] + 1.0 if same else 0.0
        if s[so + FS.repeats] >= f[po + FP.repeat] - 1.0 or hit:
            s[so + FS.bad] = f[po + FP.holdoff]
    if s[so + FS.bad] > 0.0:
        s[so + FS.bad] -= 1.0
        return False
    return True


@nb.njit(cache=True, inline="always")
def joint_measurements(f, dh, half, i, enc, gyro, base, bus):
    """Encoder angles (the middle of the count: reading + ``f[half:half + 3]``) and the
    gyro-derived joint rates, as scalars (no scratch, no views): ``R_vd·ω_dish − ω_base = Σ z_j
    q̇_j`` at the encoder angles. ``dh``: where the packed DH table is in ``f``; ``enc``,
    ``gyro``, ``base``: where the inputs' offsets are in ``i``."""
    e, g, b = i[enc], i[gyro], i[base]
    a0, a1, a2 = bus[e] + f[half], bus[e + 1] + f[half + 1], bus[e + 2] + f[half + 2]
    R, z0, z1, z2 = chain_frames(f, dh, a0, a1, a2)
    w0, w1, w2 = bus[g], bus[g + 1], bus[g + 2]
    r0 = R[0] * w0 + R[1] * w1 + R[2] * w2
    r1 = R[3] * w0 + R[4] * w1 + R[5] * w2
    r2 = R[6] * w0 + R[7] * w1 + R[8] * w2
    if b >= 0:
        r0, r1, r2 = r0 - bus[b], r1 - bus[b + 1], r2 - bus[b + 2]
    return (a0, a1, a2), solve_axes(z0, z1, z2, r0, r1, r2)


def fdir_params(cfg: JointInputs, ctx, dt: float, rate_sigma: float,
                lag_per_accel: float = 0.0) -> dict:
    """The :data:`FDIR` parameters of an estimator updating every ``dt``, whose rate measurement
    has noise ``rate_sigma`` [rad/s] per sample and whose rate innovation under a constant
    acceleration ``a`` settles at ``lag_per_accel·a`` [s] (the filter's lag)."""
    gyro = ctx.sensor_config(cfg.gyro)
    base = ctx.sensor_config(cfg.base_gyro) if cfg.base_gyro else None
    encoder = ctx.sensor_config(cfg.encoder)
    half = (np.pi / np.asarray(encoder.counts_per_rev, dtype=float) if encoder is not None
            and encoder.type == "encoder" else np.zeros(3))
    noisy = gyro is not None and gyro.arw_deg_per_sqrt_h > 0 and (
        base is None or base.arw_deg_per_sqrt_h > 0)
    ranges = [g.range_deg_s for g in (gyro, base) if g is not None and g.range_deg_s]
    if cfg.rate_gate_deg_s is not None:
        gate = np.full(3, np.radians(cfg.rate_gate_deg_s))
    else:  # 10σ of the noise, plus twice the innovation the axis's full torque causes
        params = ctx.plant.params
        gate = 10.0 * rate_sigma + 2.0 * params[:, 5] / params[:, 0] * max(dt, lag_per_accel)
    steps = max(1, round(cfg.persist_s / dt))
    return {"enabled": float(cfg.fdir and gyro is not None), "repeat": float(cfg.repeat_samples)
            if noisy else np.inf, "gyro_every": float(ctx.every(gyro.rate_hz, f"sensors."
                                                                 f"{cfg.gyro}.rate_hz"))
            if gyro is not None and getattr(gyro, "rate_hz", None) else 1.0,
            "range": np.radians(min(ranges)) * (1 - 1e-9) if ranges else np.inf,
            "rate_gate": gate, "angle_gate": np.radians(cfg.angle_gate_deg),
            "persist": float(steps), "holdoff": float(max(1, round(cfg.holdoff_s / dt))),
            "realign": float(max(1, round(cfg.encoder_realign_s / dt))), "half": half}


def health(cfg: JointInputs) -> dict:
    """Which sensors each health column watches (:attr:`Model.health`)."""
    gyros = (cfg.gyro,) + ((cfg.base_gyro,) if cfg.base_gyro else ())
    return {"health_gyro": gyros, "health_encoder": (cfg.encoder,)} if cfg.fdir else {}


def period(cfg: JointInputs, ctx) -> tuple[int, float]:
    """(plant steps per update, update period [s]); the gyro must be on the dish."""
    gyro_cfg = ctx.sensor_config(cfg.gyro)
    if gyro_cfg is not None and getattr(gyro_cfg, "mount", "dish") != "dish":
        raise WorkbenchError(f"{ctx.where}.gyro: sensor {cfg.gyro!r} must be mounted on the dish")
    every = ctx.every(cfg.rate_hz)
    return every, every * ctx.dt
