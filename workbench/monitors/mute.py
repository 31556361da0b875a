"""``mute``: the terminal's transmit decision, from what the terminal knows (``[compliance]``).

At its rate the monitor estimates its own pointing error — the angle between the boresight as
the terminal sees it (its estimated joint angles through the DH chain, its estimated vehicle
attitude: the tracker's attitude source) and the line of sight the tracker aims at (its own
prediction, :mod:`workbench.trackers.ik`) — and bounds it with what it is
told about its sensors: the declared attitude accuracy (roll/pitch σ_t, heading σ_h; an AHRS's
``accuracy_deg``, else its noise and drift) seen at the satellite's elevation ``el``, and the
joint-angle accuracy (an encoder's count/√12 unless declared), and carried forward to its next
decision (every 5 ms by default) by the error's growth over the last period::

    bound = ê + confidence · √(σ_t² + (σ_h·cos el)² + σ_j²) + max(ê − ê_prev, 0)

The mute logic of 47 CFR 25.222 (:func:`workbench.scoring.compliance.mute_step`) runs on that
bound: the terminal mutes within ``mute_delay_s`` once it exceeds ``mute_threshold_deg`` and
resumes once it has stayed ≤ ``resume_deg`` for ``resume_dwell_s``. It comes up muted. An error it
cannot know — an INS bias, a mount misalignment — it cannot mute on: the rule is judged on the true
error against these decisions, so such a terminal fails it, as a real one would. A terminal whose
declared sensors cannot support the resume threshold never transmits, and ``tx_fraction`` shows it.
Without an attitude source or joint angles the error is unknown and the terminal stays muted; so it
is while its joint estimator reports a gyro or encoder fault (``health_*`` = 0).

With ``rf = "estimators.<name>"`` (an RF tracking estimator, ``rf-track``,
``docs/rf-tracking.md``) the terminal knows more than its INS. It is muted while that estimator is
not ``locked`` (searching, or the signal lost — blocked, faded: within the estimator's
``loss_dwell_s`` of the level's drop). While locked, its line of sight is the estimator's
(``los_*``: the prediction moved by the RF estimate of its error, which holds the INS heading
bias and the mount errors the INS cannot see; without the scan or search pattern, which is a
pointing error the terminal makes on purpose), and the bound's σ is the estimator's
(``sigma_xel``, ``sigma_el``: the Kalman filter's 1σ of that estimate, in place of the attitude σ
it absorbs)::

    bound = ê_rf + confidence · √(σ_xel² + σ_el² + σ_j²) + max(ê_rf − ê_rf,prev, 0)

``error_source = "truth"``: an ideal pointing-error sensor, for studies — the same logic on the
true error (labelled in the log's ``ideal`` metadata).

With a cable wrap (``[antenna.limits.azimuth] cable_wrap_deg``) the terminal mutes while its
tracker unwinds (``tracker:unwind_active``, its own decision from its own reference): at the
decision, before the pointing error grows.

Slot ``monitor``: ``error_deg`` (ê), ``bound_deg``, ``transmit``; the loop signal ``transmit``.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import model_validator

from workbench.components import (
    FLAG,
    MONITORS,
    Fields,
    Input,
    Model,
    NonNegative,
    Output,
    Positive,
    Section,
    bus as B,
    step_kernel,
)
from workbench.components.contract import Spec
from workbench.errors import WorkbenchError
from workbench.models.kinematics_nb import DH_SIZE, boresight_error, chain_frames
from workbench.scoring.compliance import (
    MUTE_STATE,
    TERMINAL_MUTE,
    TIME_TOL_S,
    declared_attitude_accuracy,
    mute_step,
)

COLUMNS = ("error_deg", "bound_deg", "transmit")
DECISION_PERIOD_S = 0.005
"""The default decision period (the nearest whole number of plant steps)."""


class MuteConfig(Section):
    """The terminal's transmit-mute logic on its own pointing-error bound.

    The defaults make 47 CFR 25.222 achievable: the rule allows no transmission beyond 0.2°
    ((a)(1)(ii)(A)) and asks for the cessation within 100 ms beyond 0.5° ((a)(1)(iii)(A)); a
    terminal muting only at 0.5° would transmit between 0.2° and 0.5°. So it mutes at once when
    its bound exceeds 0.2° and resumes once the bound has stayed ≤ 0.15° for 0.1 s."""

    type: Literal["mute"] = "mute"
    mute_threshold_deg: Positive = TERMINAL_MUTE["mute_threshold_deg"]
    mute_delay_s: NonNegative = TERMINAL_MUTE["mute_delay_s"]
    resume_deg: Positive = TERMINAL_MUTE["resume_deg"]
    resume_dwell_s: NonNegative = TERMINAL_MUTE["resume_dwell_s"]
    error_source: Literal["estimate", "truth"] = "estimate"  # "truth": an ideal sensor (studies)
    confidence: NonNegative = 2.0  # σ multiples of the declared accuracy added to the estimate
    attitude: str | None = None  # the vehicle attitude used; default: the tracker's
    joint_accuracy_deg: NonNegative | None = None  # default: the encoder's count/√12
    installed_accuracy_deg: NonNegative = 0.01  # a surveyed static base's attitude, 1σ
    rate_hz: Positive | None = None  # default: a decision every 5 ms (25.222 asks for 100 ms)
    # an RF tracking estimator ("estimators.<name>", rf-track): muted while it is not locked; its
    # line of sight and σ while it is
    rf: str | None = None

    @model_validator(mode="after")
    def _hysteresis(self):
        if self.resume_deg > self.mute_threshold_deg:  # it would mute and resume at once
            raise ValueError(f"resume_deg ({self.resume_deg:g}) must be <= mute_threshold_deg "
                             f"({self.mute_threshold_deg:g})")
        return self


SPEC = Spec(params=Fields(threshold=1, delay=1, resume=1, dwell=1, sigma_deg=1, known=1,
                          installed_rpy=3, los=3, boresight=3, dh=DH_SIZE, confidence=1,
                          cos_el=1, sigma_joint_deg=1),
            state=Fields(mute=MUTE_STATE, last=1),
            inputs=(Input("angles", 3, "estimator:angle", optional=True),
                    Input("attitude", 3, "sensors.{attitude}", optional=True,
                          columns=("roll", "pitch", "yaw")),
                    Input("attitude_sigma", 2, "", optional=True,
                          columns=("tilt", "heading")),
                    Input("health", 2, "", optional=True, columns=("gyro", "encoder")),
                    Input("los", 3, "", optional=True, columns=("east", "north", "up")),
                    Input("rf_sigma", 2, "", optional=True, columns=("xel", "el")),
                    Input("unwind", 1, "", optional=True, columns=("active",))),
            ints=Fields(rf_locked=1),
            outputs=(Output(columns=COLUMNS, unit={"error_deg": "deg", "bound_deg": "deg", "transmit": FLAG},
                            diagnostic=True), Output("tx", signal="transmit")))
"""Parameters: the mute logic's thresholds [deg] and times [s]; ``sigma_deg`` the confidence
bound on the declared accuracy; ``known`` 0 when the terminal has no estimate of its pointing
(it stays muted); the installed attitude of a static base; the line of sight (world), the
boresight (dish frame) and the DH table. With ``rf``: the input ``los`` is the RF estimator's,
``rf_sigma`` its 1σ, and the int ``rf_locked`` the bus offset of its ``locked`` (−1 without
``rf``: it is not a column group an input could name)."""
P, S, I = SPEC.P, SPEC.S, SPEC.I


@step_kernel
def mute_monitor_step(f, i, s, bus, k):
    """The estimated (or, ideally, true) pointing error, its bound, the mute logic."""
    e = math.inf
    if f[P.known] == 1.0:
        a = i[I.angles]
        R, _, _, _ = chain_frames(f, P.dh, bus[a], bus[a + 1], bus[a + 2])
        att = i[I.attitude]
        if att >= 0:
            r, p, y = bus[att], bus[att + 1], bus[att + 2]
        else:
            r, p, y = f[P.installed_rpy], f[P.installed_rpy + 1], f[P.installed_rpy + 2]
        lo = i[I.los]  # the tracker's aimed line of sight (it moves), else the fixed one
        l0, l1, l2 = ((bus[lo], bus[lo + 1], bus[lo + 2]) if lo >= 0 else
                      (f[P.los], f[P.los + 1], f[P.los + 2]))
        _, _, _, angle = boresight_error(R, r, p, y, f[P.boresight], f[P.boresight + 1],
                                         f[P.boresight + 2], l0, l1, l2)
        e = math.degrees(angle)
    sigma = f[P.sigma_deg]
    if i[I.attitude_sigma] >= 0:  # the attitude estimator's own 1σ (it grows when it coasts)
        st = math.degrees(bus[i[I.attitude_sigma]])
        sh = math.degrees(bus[i[I.attitude_sigma] + 1]) * f[P.cos_el]
        sigma = f[P.confidence] * math.sqrt(st * st + sh * sh + f[P.sigma_joint_deg] ** 2)
    rl = i[I.rf_locked]
    if rl >= 0:  # the RF estimate's 1σ takes the attitude's place
        sx = math.degrees(bus[i[I.rf_sigma]])
        sy = math.degrees(bus[i[I.rf_sigma] + 1])
        sigma = f[P.confidence] * math.sqrt(sx * sx + sy * sy + f[P.sigma_joint_deg] ** 2)
    # between decisions the error moves on: bound it where it will be at the next one (its
    # growth over the last period carried forward)
    grow = e - s[S.last] if math.isfinite(e) and math.isfinite(s[S.last]) else 0.0
    s[S.last] = e
    bound = e + sigma + max(grow, 0.0)
    h = i[I.health]
    if h >= 0 and (bus[h] < 1.0 or bus[h + 1] < 1.0):
        bound = math.inf  # a sensor fault detected: the terminal does not trust its pointing
    if rl >= 0 and bus[rl] < 1.0:
        bound = math.inf  # no RF lock: searching, or the signal lost (blocked, faded)
    uw = i[I.unwind]
    if uw >= 0 and bus[uw] >= 1.0:
        bound = math.inf  # the tracker unwinds the cable wrap: the terminal mutes at once
    tx = mute_step(s, S.mute, bus[B.TIME], bound, f[P.threshold], f[P.delay], f[P.resume],
                   f[P.dwell], TIME_TOL_S)
    o = i[I.out]
    bus[o], bus[o + 1], bus[o + 2] = e, bound, tx
    bus[i[I.tx]] = tx


def _joint_accuracy(cfg: MuteConfig, ctx, angles: str | None) -> float:
    if cfg.joint_accuracy_deg is not None:
        return cfg.joint_accuracy_deg
    sensors = ctx.scenario.config.sensors or {}
    counts = [min(s.counts_per_rev) for s in sensors.values() if s.type == "encoder"]
    return 360.0 / min(counts) / math.sqrt(12.0) if counts else 0.0


def _cable_wrap(config) -> bool:
    lim = config.antenna.limits
    return lim is not None and lim.azimuth is not None and lim.azimuth.cable_wrap_deg is not None


@MONITORS.register("mute", MuteConfig, SPEC, mute_monitor_step,
                   "transmit mute on the terminal's own pointing-error estimate")
def build_mute(cfg: MuteConfig, ctx) -> Model:
    from workbench.models.antenna import line_of_sight

    config = ctx.scenario.config
    los = line_of_sight(config)
    params = {"threshold": cfg.mute_threshold_deg, "delay": cfg.mute_delay_s,
              "resume": cfg.resume_deg, "dwell": cfg.resume_dwell_s, "los": los,
              "boresight": ctx.plant.boresight, "dh": ctx.plant.dh_array}
    state = {"mute": [0.0, 0.0, 0.0, math.nan], "last": math.nan}  # comes up muted
    every = (ctx.every(cfg.rate_hz) if cfg.rate_hz is not None else
             max(1, round(DECISION_PERIOD_S * ctx.plant_hz)))
    if cfg.error_source == "truth":
        return Model(params={**params, "known": 1.0, "sigma_deg": 0.0}, state=state, every=every,
                     sources={"angles": "q", "attitude": "vehicle_rpy",
                              "attitude_sigma": None, "health": None, "los": "line_of_sight",
                              "rf_sigma": None, "unwind": None}, ints={"rf_locked": -1},
                     ideal='compliance.error_source = "truth": mutes on the true pointing error')
    attitude = cfg.attitude or (getattr(config.tracking, "attitude", None)
                                if config.tracking is not None else None)
    angles = None
    if ctx.has("estimator:angle"):
        angles = "estimator:angle"
    else:
        encoders = [n for n, s in (config.sensors or {}).items() if s.type == "encoder"]
        angles = f"sensors.{encoders[0]}" if encoders else None
    # the joint estimator's fault detection: a detected gyro or encoder fault mutes
    sources = {"angles": angles, "attitude_sigma": None,
               "health": "estimator:health" if ctx.has("estimator:health") else None,
               "los": "tracker:los" if ctx.has("tracker:los") else None, "rf_sigma": None,
               # the tracker's cable unwind (with [antenna.limits.azimuth] cable_wrap_deg)
               "unwind": "tracker:unwind" if _cable_wrap(config) and ctx.has("tracker:unwind")
               else None}
    ints = {"rf_locked": -1}
    if cfg.rf is not None:  # an RF tracking estimator: its lock, line of sight and σ
        slot = ctx.layout.find(cfg.rf)
        if slot is None or "locked" not in slot.columns or not ctx.has(f"{cfg.rf}:los") \
                or not ctx.has(f"{cfg.rf}:sigma"):
            raise WorkbenchError(f"compliance.rf: {cfg.rf!r} gives no locked, los_* and sigma_* "
                                 f"values (name an RF tracking estimator, e.g. [estimators.rf] "
                                 f"type = \"rf-track\")")
        ctx.signal(cfg.rf, key="rf")  # read: its locked column
        ints["rf_locked"] = slot.offset + slot.columns.index("locked")
        sources["los"], sources["rf_sigma"] = f"{cfg.rf}:los", f"{cfg.rf}:sigma"
    if attitude == "installed":
        if config.vehicle.profile != "static":
            raise WorkbenchError("compliance.attitude: 'installed' needs a static vehicle profile")
        from workbench.models import vehicle as veh

        params["installed_rpy"] = veh.build(config.vehicle, ctx.rng("vehicle")).sample(
            np.zeros(1)).rpy[0]
        sources["attitude"] = None
        tilt = heading = cfg.installed_accuracy_deg
    elif attitude is not None and "." in attitude:  # an attitude estimator, with its own 1σ
        if not ctx.has(f"{attitude}:attitude") or not ctx.has(f"{attitude}:sigma"):
            raise WorkbenchError(f"compliance.attitude: {attitude!r} gives no attitude_* and "
                                 f"sigma_* values (an attitude estimator such as ins-gyro)")
        sources["attitude"] = f"{attitude}:attitude"
        sources["attitude_sigma"] = f"{attitude}:sigma"
        tilt = heading = 0.0  # read from the estimator at every step
    elif attitude is not None:
        sensor = ctx.sensor_config(attitude)
        if sensor is None:
            raise WorkbenchError(f"compliance.attitude: no sensor named {attitude!r} in this "
                                 f"scenario (add [sensors.{attitude}])")
        if sensor.type != "ahrs":
            raise WorkbenchError(f"compliance.attitude: sensor {attitude!r} is a {sensor.type!r}, "
                                 f"not an attitude source (ahrs)")
        sources["attitude"] = f"sensors.{attitude}"
        tilt, heading = declared_attitude_accuracy(sensor)
    else:
        sources["attitude"] = None
        tilt = heading = math.inf
    known = angles is not None and attitude is not None
    el = math.asin(max(-1.0, min(1.0, float(los[2]))))
    joint = _joint_accuracy(cfg, ctx, angles)
    sigma = math.sqrt(tilt ** 2 + (heading * math.cos(el)) ** 2 + joint ** 2) if known else 0.0
    return Model(params={**params, "known": float(known), "sigma_deg": cfg.confidence * sigma,
                         "confidence": cfg.confidence, "cos_el": math.cos(el),
                         "sigma_joint_deg": joint},
                 ints=ints if known else {"rf_locked": -1},
                 state=state, every=every, sources=sources if known else
                 {"angles": None, "attitude": None, "attitude_sigma": None, "health": None,
                  "los": None, "rf_sigma": None, "unwind": None})
