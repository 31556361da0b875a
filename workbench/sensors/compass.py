"""``compass``: a heading aid (compass, gyrocompass or GNSS dual-antenna heading) of the vehicle or
of the dish.

The ENU yaw (rad, counter-clockwise from East, wrapped to (−π, π]; compass heading = π/2 − yaw)
of the vehicle's x axis (``mount = "base"``) or of the boresight's horizontal projection
(``"dish"``), plus a constant bias, a first-order Gauss–Markov drift (stationary σ ``drift_deg``,
correlation time ``drift_time_s``: a gyrocompass's slow dynamic error) and white noise
``noise_deg``. Dropouts: a two-state Markov link whose stationary dropped fraction is
``dropout_fraction`` and mean outage ``dropout_mean_s`` (default: one sample, i.e. independent
dropouts), plus fixed ``dropout_windows_s``. A dropped sample holds the last valid reading (0
before the first) with ``valid = 0``.

Over a serial link (NMEA 0183 ``HDT``): ``resolution_deg`` is the step of the heading as the
sentence prints it (0.1° or 0.01°; the compass heading from North, rounded to the nearest step),
and ``latency_s`` (a whole number of plant steps) the delay from the heading's time of validity to
its arrival — at 4800 baud a 20-character ``$HEHDT,123.4,T*2B`` takes 42 ms to send, and with the
compass's own update and the receiver's buffering 100 ms or more is typical. A sample at plant
step ``k`` holds the heading of step ``k − m``; when ``m`` is not a whole number of samples the
stage runs every plant step to keep the delay line (output on its sample steps only); the first
reading fills the line. ``preset = "nmea-gyrocompass"``: a marine gyrocompass over NMEA
(``docs/sensors.md``), filling the keys the section does not set.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numba as nb
import numpy as np
from pydantic import Field, model_validator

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
from workbench.errors import WorkbenchError
from workbench.models.angles import wrap
from workbench.models.kinematics_nb import DH_SIZE, dish_rotation, rpy_to_matrix
from workbench.sensors._noise import HEADER, noise_prepare

PRESETS: dict[str, dict[str, float]] = {
    # A marine gyrocompass (Anschütz Standard 22 class) sending HDT at 10 Hz: dynamic error
    # ±0.4°·sec(latitude) → ~0.5° at 35°, a slow error (minutes); 0.1° in the sentence, ≥ 100 ms.
    "nmea-gyrocompass": {"rate_hz": 10.0, "latency_s": 0.1, "resolution_deg": 0.1,
                         "noise_deg": 0.02, "drift_deg": 0.5, "drift_time_s": 300.0},
}
"""The datasheet figures behind each ``preset`` (sources: ``docs/sensors.md``)."""


class CompassConfig(Section):
    """Heading aid (compass, gyrocompass or GNSS dual-antenna heading) of the vehicle or dish."""

    type: Literal["compass"] = "compass"
    preset: Literal["nmea-gyrocompass"] | None = None  # defaults for the keys not set
    mount: Literal["dish", "base"] = "base"
    rate_hz: Positive = 10.0
    noise_deg: NonNegative = 0.0
    drift_deg: NonNegative = 0.0  # Gauss–Markov standard deviation
    drift_time_s: Positive = 300.0
    bias_deg: float = 0.0
    latency_s: NonNegative = 0.0  # a whole number of plant steps
    resolution_deg: Positive | None = None  # the heading's step in the sentence (None: exact)
    dropout_fraction: Annotated[float, Field(ge=0, lt=1)] = 0.0
    dropout_mean_s: Positive | None = None
    dropout_windows_s: tuple[tuple[NonNegative, NonNegative], ...] = ()

    @model_validator(mode="before")
    @classmethod
    def _preset(cls, data):
        if not isinstance(data, dict) or not isinstance(data.get("preset"), str) \
                or data["preset"] not in PRESETS:
            return data  # no preset, or an unknown one: the field's own check names it
        return {**PRESETS[data["preset"]], **data}

    @model_validator(mode="after")
    def _windows(self):
        for start, end in self.dropout_windows_s:
            if not start < end:
                raise ValueError(f"dropout_windows_s: [{start}, {end}] must have start < end")
        return self


SPEC = Spec(params=Fields(sigma=1, bias=1, p_drop=1, p_recover=1, fraction=1, boresight=3,
                          dh=DH_SIZE, phi=1, drive=1, res=1),
            state=Fields(**HEADER, up=1, last=1, R=9, drift=1, ring_pos=1, runs=1),
            ints=Fields(every=1, mount=1, noise=1, noisy=1, windows=1, nlat=1, ring=1),
            outputs=(Output(columns=("yaw", "valid"), unit={"yaw": "rad", "valid": FLAG}),), noise_width=3,
            reads_truth=True)
"""Parameters: noise σ, bias [rad], the Markov link's P(drop | up), P(recover | down) and
stationary dropped fraction, the boresight (dish frame), the DH table, the drift's Φ and driving
σ, the resolution [deg] (0: none), then 2 per dropout window (start, end [s]). State: the link (1
up, 0 dropped), the last valid reading, a scratch rotation, the drift, the delay line's position
and the stage's runs so far, then the delay line (2 per entry: true yaw, 1 if defined), then the
noise rows (normal, uniform, drift driving normal) per sample."""
P, S, I = SPEC.P, SPEC.S, SPEC.I
WINDOWS = SPEC.params.size
RING = SPEC.state.size


@nb.njit(cache=True, inline="always")
def _true_heading(f, i, s, bus):
    """The true ENU yaw of the vehicle x axis (base) or of the boresight (dish), and 1.0 when it
    is defined (0.0 looking straight up)."""
    R = s[S.R:S.R + 9]
    if i[I.mount] == 0:
        rpy_to_matrix(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2], R)
        bx, by = R[0], R[3]
    else:
        dish_rotation(f[P.dh:P.dh + DH_SIZE], bus[B.Q:B.Q + 3], R)
        b0 = R[0] * f[P.boresight] + R[1] * f[P.boresight + 1] + R[2] * f[P.boresight + 2]
        b1 = R[3] * f[P.boresight] + R[4] * f[P.boresight + 1] + R[5] * f[P.boresight + 2]
        b2 = R[6] * f[P.boresight] + R[7] * f[P.boresight + 1] + R[8] * f[P.boresight + 2]
        rpy_to_matrix(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2], R)
        bx = R[0] * b0 + R[1] * b1 + R[2] * b2
        by = R[3] * b0 + R[4] * b1 + R[5] * b2
    if math.hypot(bx, by) > 1e-9:
        return math.atan2(by, bx), 1.0
    return 0.0, 0.0  # heading undefined when looking straight up


@step_kernel
def compass_step(f, i, s, bus, k):
    """Heading aid: ENU yaw of the vehicle x axis (base) or of the boresight (dish) and a validity
    flag; a dropped sample holds the last valid reading with flag 0."""
    true_yaw, defined = _true_heading(f, i, s, bus)
    nlat = i[I.nlat]
    if nlat > 0:  # delay line: read the entry written nlat runs ago, then write now
        at = i[I.ring] + 2 * np.int64(s[S.ring_pos])
        if s[S.runs] == 0.0:
            for n in range(nlat):
                s[i[I.ring] + 2 * n], s[i[I.ring] + 2 * n + 1] = true_yaw, defined
        old_yaw, old_defined = s[at], s[at + 1]
        s[at], s[at + 1] = true_yaw, defined
        true_yaw, defined = old_yaw, old_defined
        s[S.ring_pos] = (np.int64(s[S.ring_pos]) + 1) % nlat
    s[S.runs] += 1.0
    if k % i[I.every] != 0:
        return  # between samples (a stage run every plant step for a fractional latency)
    normal, uniform, walk = 0.0, 1.0, 0.0
    if i[I.noisy] == 1:
        row = i[I.noise] + 3 * (k // i[I.every] - np.int64(s[S.j0]))
        normal, uniform, walk = s[row], s[row + 1], s[row + 2]
    s[S.drift] = f[P.phi] * s[S.drift] + f[P.drive] * walk
    # Two-state Markov link: stationary dropped fraction, mean outage set by P(recover).
    if s[S.count] == 0:
        up = uniform >= f[P.fraction]
    elif s[S.up] == 1.0:
        up = not uniform < f[P.p_drop]
    else:
        up = uniform < f[P.p_recover]
    s[S.up] = 1.0 if up else 0.0
    valid = up and defined == 1.0
    t = bus[B.TIME]
    for n in range(i[I.windows]):
        if f[WINDOWS + 2 * n] <= t < f[WINDOWS + 2 * n + 1]:
            valid = False
    if valid:
        yaw = wrap(true_yaw + f[P.bias] + s[S.drift] + f[P.sigma] * normal)
        if f[P.res] > 0.0:  # as the sentence prints it: compass heading [deg] to the step
            heading = (90.0 - math.degrees(yaw)) % 360.0
            heading = math.floor(heading / f[P.res] + 0.5) * f[P.res]
            yaw = wrap(math.radians(90.0 - heading))
        s[S.last] = yaw
    bus[i[I.out]] = s[S.last]
    bus[i[I.out] + 1] = 1.0 if valid else 0.0
    s[S.count] += 1.0


def markov_dropouts(fraction: float, mean_s: float | None, dt: float, where: str):
    """(P(drop | up), P(recover | down)) per sample for a stationary dropped ``fraction``."""
    if fraction == 0.0:
        return 0.0, 1.0
    recover = 1.0 - fraction if mean_s is None else min(1.0, dt / mean_s)
    drop = fraction * recover / (1.0 - fraction)
    if drop > 1.0:
        raise WorkbenchError(f"{where}.dropout_mean_s: too short for dropout_fraction "
                             f"{fraction:g} at {1 / dt:g} Hz (outages must last longer)")
    return drop, recover


@SENSORS.register("compass", CompassConfig, SPEC, compass_step,
                  "heading aid: noise, drift, rate, latency, resolution, dropouts, presets")
def build_compass(cfg: CompassConfig, ctx) -> Model:
    """Slot ``sensors.<name>`` = (yaw [rad], valid [0/1])."""
    every = ctx.every(cfg.rate_hz)
    dt = every * ctx.dt
    m = ctx.steps(cfg.latency_s)  # plant steps
    run = every if m % every == 0 else 1  # the delay line at the sensor rate when it can be
    nlat = m // run
    drop, recover = markov_dropouts(cfg.dropout_fraction, cfg.dropout_mean_s, dt, ctx.where)
    windows = np.asarray(cfg.dropout_windows_s, dtype=float).reshape(-1)
    noisy = cfg.noise_deg > 0 or cfg.dropout_fraction > 0 or cfg.drift_deg > 0
    normal, uniform, walk, start = ctx.rng().spawn(4)  # the first two as before drift existed
    drift = math.radians(cfg.drift_deg)
    phi = math.exp(-dt / cfg.drift_time_s)

    def fill(first, rows, s):
        m = rows.shape[0]
        rows[:, 0] = normal.standard_normal(m) if cfg.noise_deg > 0 else 0.0
        rows[:, 1] = uniform.random(m) if cfg.dropout_fraction > 0 else 1.0
        rows[:, 2] = walk.standard_normal(m) if cfg.drift_deg > 0 else 0.0

    ring = SPEC.state.size
    noise_at = ring + 2 * nlat
    return Model(params={"sigma": math.radians(cfg.noise_deg), "bias": math.radians(cfg.bias_deg),
                         "p_drop": drop, "p_recover": recover, "fraction": cfg.dropout_fraction,
                         "boresight": ctx.plant.boresight, "dh": ctx.plant.dh_array,
                         "phi": phi, "drive": drift * math.sqrt(1.0 - phi * phi),
                         "res": cfg.resolution_deg or 0.0},
                 params_tail=windows,
                 state={"up": 1.0, "drift": drift * start.standard_normal() if drift > 0 else 0.0},
                 state_tail=np.zeros(2 * nlat),
                 ints={"every": every, "mount": int(cfg.mount == "dish"), "noise": noise_at,
                       "noisy": int(noisy), "windows": windows.size // 2, "nlat": nlat,
                       "ring": ring},
                 every=run, prepare=noise_prepare(ctx.name, every, noise_at, 3, fill) if noisy
                 else None)
