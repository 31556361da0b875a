"""``ik``: reference generation, from the estimated vehicle attitude to joint references (``q_ref``).

At its rate the tracker takes the line of sight it predicts in the local ENU frame — from what the
terminal knows: the satellite's slot (and, with ``ephemeris = true``, its inclined orbit; never the
station-keeping box) seen from the ``[site]``, moved by dead reckoning on a GNSS velocity when
``position`` names a ``gnss`` sensor; recomputed every ``geometry_period_s`` when any of that
changes; moved by an RF tracking estimator's ``offset`` (``rf``: cross-elevation and elevation in
the local level, its estimate of the prediction's error plus its scan) — turns it into the vehicle
frame with the *estimated* vehicle attitude (an
attitude estimator ``estimators.<name>`` such as ``ins-gyro``, an ``ahrs`` sensor used raw, or the
installed attitude of a static base), and solves the inverse kinematics
(:func:`workbench.models.kinematics_nb.ikine`: the cross-level axis takes over in the zenith
keyhole, the azimuth being held). Truth is used only for scoring.

Rate feed-forward that stabilises the line of sight. With an attitude estimator, which also gives
the vehicle's body rate ``ω``, the reference's rate is the derivative of the inverse kinematics
along the vehicle's rotation — the joint rates that keep the boresight on the line of sight (two
degrees of freedom; the dish's roll about the boresight is free), not the rates that would hold
the whole dish attitude inertially still. Below the keyhole, in closed form: the line of sight in
vehicle axes ``d`` turns as ``ḋ = d × ω``, so ``ȧz = (d_x ḋ_y − d_y ḋ_x)/(d_x² + d_y²)`` and
``ėl = (ḋ_z (d_x² + d_y²) − d_z (d_x ḋ_x + d_y ḋ_y)) / (|d|² √(d_x² + d_y²))`` (cross-level stays
0). In the keyhole (held azimuth) by a forward difference, ``q̇_ref = [IK(Θ + hΘ̇) − IK(Θ)]/h``
with ``Θ̇ = E(Θ)⁻¹ω`` the ZYX Euler rates (``h`` = 0.1 ms: its error ``½h·q̈`` is below 10⁻⁴ of
the rate on a ship), plus the held azimuth's own rate. A controller reads it as ``tracker:rate``
(the cascade's ``feedforward = "tracker"``). With a raw sensor the rate is the reference's
increment over the period.

Acquisition: the reference starts where the antenna is — its first encoder reading (``encoder``,
the middle of the count), else the stow pose (``antenna.initial_deg``) — and slews towards the
target at most ``slew_rate_deg_s`` per axis; once it has reached it (``acquired = 1``) it follows
the target. The azimuth reference is unwrapped (continuous through ±180°).

Limits (``[antenna.limits.<axis>]``, ``docs/limits.md``): the terminal's own configuration,
never the true state. ``rate_limit_deg_s`` bounds the reference's rate (with ``slew_rate_deg_s``:
the lesser). With ``accel_limit_deg_s2`` the reference is a rate- and acceleration-limited
trajectory towards the target: it lands on the target when one step at a rate within both
limits reaches it and the target's own rate is then within one step's acceleration, else it
accelerates (at most the limit) towards the rate
``v_t + sign(D)·(√(a²T² + 8a·|D|) − aT)/2`` — the target's rate ``v_t`` (the feed-forward, else
the target's difference) plus the braking curve on which the discrete reference, decelerating by
``a·T`` a step, stops on the target (``D`` the gap beyond the target's own step). From rest to a
fixed target that is the trapezoid (or triangle) of the two limits. With end stops the reference
stays ``soft_margin_deg`` inside them. With a ``cable_wrap_deg`` the azimuth goes the way round
that stays within ``±cable_wrap_deg`` of ``cable_wrap_centre_deg`` (its reference is continuous):
when the short way would cross the wrap it unwinds the long way, and ``unwind_active`` is 1 from
that decision until the azimuth is on its target again (the monitor mutes meanwhile).

Slot ``tracker``: ``target_<axis>`` (the IK solution now), ``rate_<axis>`` (the reference's rate),
``acquired`` (0/1), ``los_east, los_north, los_up`` (the line of sight it aims at: its prediction
with the RF offset, local ENU — what the terminal's monitor judges its pointing against),
``unwind_active`` (1 while a cable unwind is under way).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from workbench import AXES
from workbench.components import (
    FLAG,
    TRACKERS,
    Fields,
    Input,
    Model,
    Output,
    Spec,
    bus as B,
    step_kernel,
)
from workbench.components.schema import Positive, Section
from workbench.errors import WorkbenchError
from workbench.models.angles import wrap
from workbench.models.kinematics_nb import (
    ikine,
    ikine_rotation,
    quaternion_rotation,
    rpy_rotation,
)
from workbench.models.satellite import (
    SAT_SIZE,
    GeoSatellite,
    line_of_sight_nb,
    pack_satellite,
    site_after_displacement_nb,
)

COLUMNS = (tuple(f"target_{a}" for a in AXES) + tuple(f"rate_{a}" for a in AXES) + ("acquired",)
           + ("los_east", "los_north", "los_up") + ("unwind_active",))


class Tracking(Section):
    """Closed-loop pointing: how joint references are generated."""

    type: Literal["ik"] = "ik"
    # the vehicle attitude: an attitude estimator ("estimators.<name>"), a sensor used raw
    # ("ahrs"), or "installed" (a surveyed static base)
    attitude: str = "ahrs"
    rate_hz: Positive = 1000.0
    slew_rate_deg_s: Positive = 30.0
    keyhole_azimuth_rate_deg_s: Positive = 20.0  # how fast the held azimuth follows the target
    # what the terminal knows of the geometry: the satellite's slot, its inclined orbit with an
    # ephemeris, and where it is — the [site], moved by the integrated velocity of a gnss sensor
    ephemeris: bool = False
    position: str | None = None  # a gnss sensor: dead reckoning on its velocity
    geometry_period_s: Positive = 1.0  # how often the predicted line of sight is recomputed
    # RF tracking: an estimator ("estimators.<name>") whose offset_xel / offset_el [rad] (local
    # level: cross-elevation, elevation) move the predicted line of sight — its estimate of the
    # prediction's error plus its own scan or search pattern
    rf: str | None = None
    encoder: str = "encoder"  # where the antenna is at the start (absent: the stow pose)


SPEC = Spec(params=Fields(sat=SAT_SIZE, site=3, keyhole=1, slew=1, dt=1, installed_rpy=3, stow=3,
                          hold_rate=1, h=1, half=3, vmax=3, amax=3, lo=3, hi=3, wrap=1,
                          centre=1),
            state=Fields(ref=3, init=1, acquired=1, in_keyhole=1, hold=1, rpy=3, target=6,
                         rpy2=3, plus=3, los=3, disp=3, count=1, aim=3, vref=3, tprev=3,
                         unwind=1, los_h=1, los_el=1, los_az=1),
            ints=Fields(geometry_every=1),
            inputs=(Input("attitude", 3, "sensors.{attitude}", optional=True,
                          columns=("roll", "pitch", "yaw")),
                    Input("rate", 3, "", optional=True, columns=("x", "y", "z")),
                    Input("quaternion", 4, "", optional=True, columns=("w", "x", "y", "z")),
                    Input("velocity", 3, "sensors.{position}", optional=True),
                    Input("offset", 2, "", optional=True, columns=("xel", "el")),
                    Input("angles", 3, "sensors.{encoder}", optional=True)),
            outputs=(Output(columns=COLUMNS, unit={"target": "rad", "rate": "rad/s", "acquired": FLAG,
                                                   "los": "1", "unwind_active": FLAG}, diagnostic=True),
                     Output("ref", signal="q_ref")))
"""Parameters: the satellite as the terminal knows it (packed, :mod:`workbench.models.satellite`:
its slot, and its inclined orbit with an ephemeris; never its station-keeping box), the site
(geodetic lat, lon [rad], altitude [m]), the keyhole elevation, the slew rate, the period, the
installed attitude (static base), the stow pose, the held azimuth's rate limit. State: the
reference, flags, the keyhole's held azimuth, scratch for the attitude used and the IK solution (no
allocation per step), the predicted line of sight (local ENU) and the dead-reckoned displacement
from the site. Input ``attitude``: absent for ``"installed"``; ``rate``: the estimator's body rate
(absent for a raw sensor); ``quaternion``: the estimator's attitude as a unit quaternion, when
it gives one (the rotation is then built from it, with no sine or cosine; else from the Euler
angles); ``velocity``: a GNSS velocity (ENU) to dead-reckon the position on.
``h``: the feed-forward's difference step. Int ``geometry_every``: tracker steps between
recomputations of the predicted line of sight (0: once, the geometry the terminal knows is
fixed). Limits: ``vmax`` the reference's rate bound, ``amax`` its acceleration bound (``inf``:
none), ``lo``/``hi`` the soft limits (``∓inf``: none), ``wrap`` the cable wrap's half range (0:
none) about ``centre`` [rad]; state ``vref`` the reference's rate, ``tprev`` the last target,
``unwind`` the unwind latch; ``los_h``, ``los_el``, ``los_az`` the predicted line of sight's
horizontal length, elevation and azimuth (computed with it, for the RF offset)."""
P, S, I = SPEC.P, SPEC.S, SPEC.I


@step_kernel
def tracker_step(f, i, s, bus, k):
    """IK of the line of sight under the estimated attitude; rate-limited during acquisition."""
    rpy = s[S.rpy:S.rpy + 3]
    for c in range(3):
        rpy[c] = bus[i[I.attitude] + c] if i[I.attitude] >= 0 else f[P.installed_rpy + c]
    v = i[I.velocity]
    if v >= 0 and s[S.init] == 1.0:  # dead reckoning on the GNSS velocity
        for c in range(3):
            s[S.disp + c] += f[P.dt] * bus[v + c]
    update = i[I.geometry_every]
    if s[S.init] == 0.0 or update > 0 and np.int64(s[S.count]) % update == 0:
        lat, lon = site_after_displacement_nb(f[P.site], f[P.site + 1], s[S.disp], s[S.disp + 1])
        line_of_sight_nb(f[P.sat:P.sat + SAT_SIZE], bus[B.TIME], lat, lon,
                         f[P.site + 2] + s[S.disp + 2], s[S.los:S.los + 3])
        e, n, u = s[S.los], s[S.los + 1], s[S.los + 2]  # its azimuth and elevation, for RF
        h = math.hypot(e, n)
        s[S.los_h], s[S.los_el], s[S.los_az] = h, math.atan2(u, h), math.atan2(e, n)
    s[S.count] += 1.0
    if s[S.init] == 0.0:
        for c in range(3):
            a = i[I.angles]  # the middle of the first count read, or the stow pose
            s[S.ref + c] = bus[a + c] + f[P.half + c] if a >= 0 else f[P.stow + c]
        s[S.init] = 1.0
    target = s[S.target:S.target + 6]  # the IK solution, then the line of sight (vehicle)
    # Keyhole: at or above keyhole_elevation the azimuth is held and follows the target's azimuth
    # at most keyhole_azimuth_rate (near zenith that azimuth swings fast); cross-level and
    # elevation point the dish. The az-el branch resumes only once the held azimuth has caught
    # up with the target's (then cross-level is back at 0 and the switch is continuous), or when
    # the target is so low that the cross-level branch would near its own singularity.
    los = s[S.los:S.los + 3]
    o = i[I.offset]
    if o >= 0:  # the RF tracker's offset, in local-level angles about the predicted direction
        los = s[S.aim:S.aim + 3]
        el_p = s[S.los_el] + bus[o + 1]
        az_p = s[S.los_az] + bus[o] / max(s[S.los_h], 1e-9)  # h = cos(el) for a unit vector
        ce = math.cos(el_p)
        los[0], los[1], los[2] = ce * math.sin(az_p), ce * math.cos(az_p), math.sin(el_p)
    qa = i[I.quaternion]  # the estimator's attitude as a quaternion: its rotation without trig
    if qa >= 0:
        Rv = quaternion_rotation(bus[qa], bus[qa + 1], bus[qa + 2], bus[qa + 3])
    else:
        Rv = rpy_rotation(rpy[0], rpy[1], rpy[2])
    el = ikine_rotation(los, Rv, f[P.keyhole], 0.0, False, target)
    if s[S.in_keyhole] == 0.0 and el >= f[P.keyhole]:
        s[S.in_keyhole], s[S.hold] = 1.0, s[S.ref]
    hold_rate = 0.0
    if s[S.in_keyhole] == 1.0:
        gap = wrap(target[0] - s[S.hold])  # target[0]: the target's azimuth in either branch
        limit = f[P.hold_rate] * f[P.dt]
        if abs(gap) <= limit and el < f[P.keyhole] or el < f[P.keyhole] - 0.5:
            s[S.in_keyhole] = 0.0  # caught up (or too low): back to the az-el solution just computed
        else:
            move = min(max(gap, -limit), limit)
            s[S.hold] += move
            hold_rate = move / f[P.dt]
            ikine_rotation(los, Rv, -1.0, s[S.hold], True, target)
    w = i[I.rate]
    ff0, ff1, ff2 = 0.0, 0.0, 0.0
    if w >= 0 and s[S.in_keyhole] == 0.0:  # az-el: the derivative in closed form, ḋ = d × ω
        wx, wy, wz = bus[w], bus[w + 1], bus[w + 2]
        dx, dy, dz = target[3], target[4], target[5]
        ex, ey, ez = dy * wz - dz * wy, dz * wx - dx * wz, dx * wy - dy * wx
        hh = dx * dx + dy * dy
        ff0 = (dx * ey - dy * ex) / hh
        ff2 = (ez * hh - dz * (dx * ex + dy * ey)) / ((hh + dz * dz) * math.sqrt(hh))
    elif w >= 0:  # held azimuth: the joint rates that keep the boresight on the line of sight
        wx, wy, wz = bus[w], bus[w + 1], bus[w + 2]
        cr, sr = math.cos(rpy[0]), math.sin(rpy[0])
        cp = max(math.cos(rpy[1]), 1e-6)
        tp = math.sin(rpy[1]) / cp
        d0 = wx + (sr * wy + cr * wz) * tp  # ZYX Euler rates of the body rate
        d1 = cr * wy - sr * wz
        d2 = (sr * wy + cr * wz) / cp
        h = f[P.h]
        r2, plus = s[S.rpy2:S.rpy2 + 3], s[S.plus:S.plus + 3]
        r2[0], r2[1], r2[2] = rpy[0] + h * d0, rpy[1] + h * d1, rpy[2] + h * d2
        ikine(los, r2, -1.0, s[S.hold], True, plus)
        ff0 = wrap(plus[0] - target[0]) / h + hold_rate
        ff1 = wrap(plus[1] - target[1]) / h
        ff2 = wrap(plus[2] - target[2]) / h
    out, ref = i[I.out], i[I.ref]
    T = f[P.dt]
    done = True
    for c in range(3):
        r0 = s[S.ref + c]
        delta = wrap(target[c] - r0)  # continuous reference, through ±180°
        if c == 0 and f[P.wrap] > 0.0:  # the cable wrap: the way round that stays within it
            if r0 + delta > f[P.centre] + f[P.wrap]:
                delta -= 2.0 * math.pi
                s[S.unwind] = 1.0
            elif r0 + delta < f[P.centre] - f[P.wrap]:
                delta += 2.0 * math.pi
                s[S.unwind] = 1.0
        clamped = False
        if r0 + delta > f[P.hi + c]:  # the soft limits inside the end stops
            delta, clamped = f[P.hi + c] - r0, True
        elif r0 + delta < f[P.lo + c]:
            delta, clamped = f[P.lo + c] - r0, True
        ffc = ff0 if c == 0 else (ff1 if c == 1 else ff2)
        vmax, amax = f[P.vmax + c], f[P.amax + c]
        goal = delta  # where the reference goes, from where it is
        if amax < math.inf:  # a rate- and acceleration-limited reference
            v = s[S.vref + c]
            aT = amax * T
            vt = 0.0
            tp = s[S.tprev + c]  # NaN before the first target
            if not clamped and (w >= 0 or tp == tp):  # the target's own rate
                vt = ffc if w >= 0 else wrap(target[c] - tp) / T
            need = delta / T
            tol = aT * (1.0 + 1e-12)
            if abs(need) <= vmax and abs(need - v) <= tol and abs(need - vt) <= tol:
                v = need  # one step within both limits lands on the target, and can stay
            else:
                gap = delta - vt * T
                brake = 0.5 * (math.sqrt(aT * aT + 8.0 * amax * abs(gap)) - aT)
                vd = vt + (brake if gap > 0.0 else -brake)
                vd = min(max(vd, -vmax), vmax)
                v += min(max(vd - v, -aT), aT)
                delta = v * T
            s[S.vref + c] = v
            # on target: within one step at the rate limit of it (a noisy target is smoothed);
            # the goal unwrapped (an unwind's is a turn away from the target's wrapped angle)
            slewing = abs(goal - delta) > vmax * T
            rate = v
        else:
            step = vmax * T
            slewing = abs(delta) > step
            if slewing:
                delta = step if delta > 0 else -step
            rate = ffc if w >= 0 and not slewing else delta / T
        if slewing:
            done = False
        elif c == 0:
            s[S.unwind] = 0.0  # the azimuth is on its target: an unwind is over
        s[S.tprev + c] = target[c]
        s[S.ref + c] = r0 + delta
        bus[ref + c] = s[S.ref + c]
        bus[out + c] = target[c]
        bus[out + 3 + c] = rate
    if done and s[S.acquired] == 0.0:
        s[S.acquired] = 1.0
    bus[out + 6] = s[S.acquired]
    bus[out + 7], bus[out + 8], bus[out + 9] = los[0], los[1], los[2]
    bus[out + 10] = s[S.unwind]


def _limits(cfg: Tracking, limits) -> dict:
    """The reference's limits from ``[antenna.limits]`` (the terminal's configuration): the rate
    bound (the lesser of ``slew_rate_deg_s`` and ``rate_limit_deg_s``), the acceleration bound,
    the soft limits inside the end stops and the azimuth's cable wrap [rad]."""
    vmax = np.full(3, math.radians(cfg.slew_rate_deg_s))
    amax = np.full(3, math.inf)
    lo, hi = np.full(3, -math.inf), np.full(3, math.inf)
    cable, centre = 0.0, 0.0
    for a, lim in enumerate(limits.axes() if limits is not None else (None,) * 3):
        if lim is None:
            continue
        if lim.rate_limit_deg_s is not None and lim.rate_limit_deg_s < cfg.slew_rate_deg_s:
            vmax[a] = math.radians(lim.rate_limit_deg_s)
        if lim.accel_limit_deg_s2 is not None:
            amax[a] = math.radians(lim.accel_limit_deg_s2)
        if lim.stop_deg is not None:
            lo[a] = math.radians(lim.stop_deg[0] + lim.soft_margin_deg)
            hi[a] = math.radians(lim.stop_deg[1] - lim.soft_margin_deg)
        if a == 0 and lim.cable_wrap_deg is not None:
            cable = math.radians(lim.cable_wrap_deg)
            centre = math.radians(lim.cable_wrap_centre_deg)
    return {"vmax": vmax, "amax": amax, "lo": lo, "hi": hi, "wrap": cable, "centre": centre}


@TRACKERS.register("ik", Tracking, SPEC, tracker_step,
                   "inverse kinematics of the line of sight under the vehicle attitude")
def build_tracker(cfg: Tracking, ctx) -> Model:
    """The tracker: slot ``tracker`` (diagnostics) and the loop signal ``q_ref``."""
    config = ctx.scenario.config
    params = {}
    sources: dict[str, str | None] = {}
    if cfg.attitude == "installed":
        if config.vehicle.profile != "static":
            raise WorkbenchError("tracking.attitude: 'installed' needs a static vehicle profile")
        from workbench.models import vehicle as veh

        # a surveyed installation: its attitude is known
        params["installed_rpy"] = veh.build(config.vehicle, ctx.rng("vehicle")).sample(
            np.zeros(1)).rpy[0]
        sources["attitude"] = None
    elif "." in cfg.attitude:  # an attitude estimator: its attitude and body rate
        if not ctx.has(f"{cfg.attitude}:attitude"):
            raise WorkbenchError(f"tracking.attitude: {cfg.attitude!r} gives no attitude_* "
                                 f"values (name an attitude estimator such as "
                                 f"[estimators.nav] type = \"ins-gyro\")")
        sources["attitude"] = f"{cfg.attitude}:attitude"
        sources["rate"] = f"{cfg.attitude}:rate" if ctx.has(f"{cfg.attitude}:rate") else None
        sources["quaternion"] = (f"{cfg.attitude}:quat" if ctx.has(f"{cfg.attitude}:quat")
                                 else None)
    elif ctx.sensor_config(cfg.attitude) is None:
        raise WorkbenchError(f"tracking.attitude: no sensor named {cfg.attitude!r} (add "
                             f"[sensors.{cfg.attitude}] type = \"ahrs\", or use \"installed\" on a "
                             f"static base)")
    if cfg.position is not None:
        gnss = ctx.sensor_config(cfg.position)
        if gnss is None or gnss.type != "gnss":
            raise WorkbenchError(f"tracking.position: no gnss sensor named {cfg.position!r} (add "
                                 f"[sensors.{cfg.position}] type = \"gnss\")")
    every = ctx.every(cfg.rate_hz)
    sat = config.satellite
    known = GeoSatellite.from_deg(sat.longitude_deg, sat.inclination_deg if cfg.ephemeris else 0.0,
                                  sat.raan_deg, sat.epoch_s)
    moving = cfg.position is not None or (cfg.ephemeris and sat.inclination_deg > 0)
    params.update(sat=pack_satellite(known), site=(math.radians(config.site.latitude_deg),
                                                   math.radians(config.site.longitude_deg),
                                                   config.site.altitude_m),
                  keyhole=math.radians(config.antenna.keyhole_elevation_deg),
                  slew=math.radians(cfg.slew_rate_deg_s), dt=every * ctx.dt, stow=ctx.plant.q0,
                  hold_rate=math.radians(cfg.keyhole_azimuth_rate_deg_s), h=1e-4,
                  **_limits(cfg, config.antenna.limits))
    sources.setdefault("rate", None)
    sources.setdefault("quaternion", None)
    sources["velocity"] = f"sensors.{cfg.position}" if cfg.position is not None else None
    sources["offset"] = None
    encoder = ctx.sensor_config(cfg.encoder)
    sources["angles"] = f"sensors.{cfg.encoder}" if getattr(encoder, "type", None) == "encoder" \
        else None
    params["half"] = (np.pi / np.asarray(encoder.counts_per_rev, dtype=float)
                      if sources["angles"] else np.zeros(3))
    if cfg.rf is not None:
        if not ctx.has(f"{cfg.rf}:offset"):
            raise WorkbenchError(f"tracking.rf: {cfg.rf!r} gives no offset_xel / offset_el (name "
                                 f"an RF tracking estimator, e.g. [estimators.rf])")
        sources["offset"] = f"{cfg.rf}:offset"
    geometry_every = max(1, round(cfg.geometry_period_s / (every * ctx.dt))) if moving else 0
    return Model(params=params, ints={"geometry_every": geometry_every}, every=every,
                 sources=sources, state={"tprev": [math.nan] * 3})
