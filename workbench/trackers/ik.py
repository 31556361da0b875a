"""``ik``: reference generation, from the estimated vehicle attitude to joint references (``q_ref``).

At its rate the tracker takes the satellite's line of sight in the world frame (fixed by the site
and the satellite), turns it into the vehicle frame with the *estimated* vehicle attitude (an
``ahrs`` sensor, or the installed attitude of a static base), and solves the inverse kinematics
(:func:`workbench.models.kinematics_nb.ikine`: the cross-level axis takes over in the zenith
keyhole, the azimuth being held). Truth is used only for scoring.

Acquisition: the reference starts at the stow pose (``antenna.initial_deg``) and slews towards the
target at most ``slew_rate_deg_s`` per axis; once it has reached it (``acquired = 1``) it follows
the target. The azimuth reference is unwrapped (continuous through ±180°).

Slot ``tracker``: ``target_<axis>`` (the IK solution now), ``rate_<axis>`` (the reference's rate),
``acquired`` (0/1).
"""

from __future__ import annotations

import math
from typing import Literal

import numba as nb
import numpy as np

from workbench import AXES
from workbench.components import STEP_SIGNATURE, TRACKERS, Fields, Input, Model, Output, Spec
from workbench.components.schema import Positive, Section
from workbench.errors import WorkbenchError
from workbench.models.angles import wrap
from workbench.models.kinematics_nb import ikine

COLUMNS = tuple(f"target_{a}" for a in AXES) + tuple(f"rate_{a}" for a in AXES) + ("acquired",)


class Tracking(Section):
    """Closed-loop pointing: how joint references are generated."""

    type: Literal["ik"] = "ik"
    attitude: str = "ahrs"  # a sensor giving the vehicle attitude, or "installed" (static base)
    rate_hz: Positive = 1000.0
    slew_rate_deg_s: Positive = 30.0
    keyhole_azimuth_rate_deg_s: Positive = 20.0  # how fast the held azimuth follows the target


SPEC = Spec(params=Fields(los=3, keyhole=1, slew=1, dt=1, installed_rpy=3, stow=3, hold_rate=1),
            state=Fields(ref=3, init=1, acquired=1, in_keyhole=1, hold=1, rpy=3, target=3),
            inputs=(Input("attitude", 3, "sensors.{attitude}", optional=True,
                          columns=("roll", "pitch", "yaw")),),
            outputs=(Output(columns=COLUMNS, diagnostic=True), Output("ref", signal="q_ref")))
"""Parameters: the line of sight (world), the keyhole elevation, the slew rate, the period, the
installed attitude (static base), the stow pose, the held azimuth's rate limit. State: the
reference, flags, the keyhole's held azimuth, and scratch for the attitude used and the IK
solution (no allocation per step). Input ``attitude``: absent for ``"installed"``."""
P, S, I = SPEC.P, SPEC.S, SPEC.I


@nb.njit(STEP_SIGNATURE, cache=True)
def tracker_step(f, i, s, bus, k):
    """IK of the line of sight under the estimated attitude; rate-limited during acquisition."""
    rpy = s[S.rpy:S.rpy + 3]
    for c in range(3):
        rpy[c] = bus[i[I.attitude] + c] if i[I.attitude] >= 0 else f[P.installed_rpy + c]
    if s[S.init] == 0.0:
        for c in range(3):
            s[S.ref + c] = f[P.stow + c]
        s[S.init] = 1.0
    target = s[S.target:S.target + 3]
    # Keyhole: at or above keyhole_elevation the azimuth is held and follows the target's azimuth
    # at most keyhole_azimuth_rate (near zenith that azimuth swings fast); cross-level and
    # elevation point the dish. The az-el branch resumes only once the held azimuth has caught
    # up with the target's (then cross-level is back at 0 and the switch is continuous), or when
    # the target is so low that the cross-level branch would near its own singularity.
    el = ikine(f[P.los:P.los + 3], rpy, f[P.keyhole], 0.0, False, target)
    if s[S.in_keyhole] == 0.0 and el >= f[P.keyhole]:
        s[S.in_keyhole], s[S.hold] = 1.0, s[S.ref]
    if s[S.in_keyhole] == 1.0:
        gap = wrap(target[0] - s[S.hold])  # target[0]: the target's azimuth in either branch
        limit = f[P.hold_rate] * f[P.dt]
        if abs(gap) <= limit and el < f[P.keyhole] or el < f[P.keyhole] - 0.5:
            s[S.in_keyhole] = 0.0  # caught up (or too low): back to the az-el solution just computed
        else:
            s[S.hold] += min(max(gap, -limit), limit)
            ikine(f[P.los:P.los + 3], rpy, -1.0, s[S.hold], True, target)
    out, ref = i[I.out], i[I.ref]
    step = f[P.slew] * f[P.dt]
    done = True
    for c in range(3):
        delta = wrap(target[c] - s[S.ref + c])  # continuous reference, through ±180°
        if abs(delta) > step:
            delta = step if delta > 0 else -step
            done = False
        s[S.ref + c] += delta
        bus[ref + c] = s[S.ref + c]
        bus[out + c] = target[c]
        bus[out + 3 + c] = delta / f[P.dt]
    if done and s[S.acquired] == 0.0:
        s[S.acquired] = 1.0
    bus[out + 6] = s[S.acquired]


@TRACKERS.register("ik", Tracking, SPEC, tracker_step,
                   "inverse kinematics of the line of sight under the vehicle attitude")
def build_tracker(cfg: Tracking, ctx) -> Model:
    """The tracker: slot ``tracker`` (diagnostics) and the loop signal ``q_ref``."""
    from workbench.models.antenna import line_of_sight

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
    elif ctx.sensor_config(cfg.attitude) is None:
        raise WorkbenchError(f"tracking.attitude: no sensor named {cfg.attitude!r} (add "
                             f"[sensors.{cfg.attitude}] type = \"ahrs\", or use \"installed\" on a "
                             f"static base)")
    every = ctx.every(cfg.rate_hz)
    params.update(los=line_of_sight(config), keyhole=math.radians(config.antenna.keyhole_elevation_deg),
                  slew=math.radians(cfg.slew_rate_deg_s), dt=every * ctx.dt, stow=ctx.plant.q0,
                  hold_rate=math.radians(cfg.keyhole_azimuth_rate_deg_s))
    return Model(params=params, every=every, sources=sources)
