"""Reference generation: from the estimated vehicle attitude to joint references (``Q_REF``).

At its rate the tracker takes the satellite's line of sight in the world frame (fixed by the site
and the satellite), turns it into the vehicle frame with the *estimated* vehicle attitude (an
``ahrs`` sensor, or the installed attitude of a static base), and solves the inverse kinematics
(:func:`workbench.models.kinematics_nb.ikine`: the cross-level axis takes over in the zenith keyhole,
the azimuth being held). Truth is used only for scoring.

Acquisition: the reference starts at the stow pose (``antenna.initial_deg``) and slews towards the
target at most ``slew_rate_deg_s`` per axis; once it has reached it (``acquired = 1``) it follows
the target. The azimuth reference is unwrapped (continuous through ±180°).

Slot ``tracker``: ``target_<axis>`` (the IK solution now), ``rate_<axis>`` (the reference's rate),
``acquired`` (0/1).
"""

from __future__ import annotations

import math
from typing import Optional

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench import AXES
from workbench.sim import bus as B
from workbench.errors import WorkbenchError
from workbench.models.kinematics_nb import ikine, wrap
from workbench.scenario.schema import Positive, Section

COLUMNS = [f"target_{a}" for a in AXES] + [f"rate_{a}" for a in AXES] + ["acquired"]
I_ATT, I_OUT = 0, 1  # bus offset of the attitude source (-1: installed attitude), of the slot
F_LOS, F_KEY, F_SLEW, F_DT, F_RPY, F_STOW = 0, 3, 4, 5, 6, 9  # LOS(3) … installed rpy(3) stow(3)
S_REF, S_INIT, S_ACQ, S_KEY, S_HOLD = 0, 3, 4, 5, 6  # reference (3), flags, keyhole, held az
S_RPY, S_TARGET, N_S = 7, 10, 13  # scratch: attitude used, IK solution (no allocation per step)
F_HOLD = 12  # max rate of the held azimuth in the keyhole [rad/s]


class Tracking(Section):
    """Closed-loop pointing: how joint references are generated."""

    attitude: str = "ahrs"  # a sensor giving the vehicle attitude, or "installed" (static base)
    rate_hz: Positive = 1000.0
    slew_rate_deg_s: Positive = 30.0
    keyhole_azimuth_rate_deg_s: Positive = 20.0  # how fast the held azimuth follows the target


@nb.njit(B.STEP_SIGNATURE, cache=True)
def tracker_step(f, i, s, bus, k):
    """IK of the line of sight under the estimated attitude; rate-limited during acquisition."""
    rpy = s[S_RPY:S_RPY + 3]
    for c in range(3):
        rpy[c] = bus[i[I_ATT] + c] if i[I_ATT] >= 0 else f[F_RPY + c]
    if s[S_INIT] == 0.0:
        for c in range(3):
            s[S_REF + c] = f[F_STOW + c]
        s[S_INIT] = 1.0
    target = s[S_TARGET:S_TARGET + 3]
    # Keyhole: at or above keyhole_elevation the azimuth is held and follows the target's azimuth
    # at most keyhole_azimuth_rate (near zenith that azimuth swings fast); cross-level and
    # elevation point the dish. The az-el branch resumes only once the held azimuth has caught
    # up with the target's (then cross-level is back at 0 and the switch is continuous), or when
    # the target is so low that the cross-level branch would near its own singularity.
    el = ikine(f[F_LOS:F_LOS + 3], rpy, f[F_KEY], 0.0, False, target)
    if s[S_KEY] == 0.0 and el >= f[F_KEY]:
        s[S_KEY], s[S_HOLD] = 1.0, s[S_REF]
    if s[S_KEY] == 1.0:
        gap = wrap(target[0] - s[S_HOLD])  # target[0]: the target's azimuth in either branch
        limit = f[F_HOLD] * f[F_DT]
        if abs(gap) <= limit and el < f[F_KEY] or el < f[F_KEY] - 0.5:
            s[S_KEY] = 0.0  # caught up (or too low): back to the az-el solution just computed
        else:
            s[S_HOLD] += min(max(gap, -limit), limit)
            ikine(f[F_LOS:F_LOS + 3], rpy, -1.0, s[S_HOLD], True, target)
    out = i[I_OUT]
    step = f[F_SLEW] * f[F_DT]
    done = True
    for c in range(3):
        delta = wrap(target[c] - s[S_REF + c])  # continuous reference, through ±180°
        if abs(delta) > step:
            delta = step if delta > 0 else -step
            done = False
        s[S_REF + c] += delta
        bus[B.Q_REF + c] = s[S_REF + c]
        bus[out + c] = target[c]
        bus[out + 3 + c] = delta / f[F_DT]
    if done and s[S_ACQ] == 0.0:
        s[S_ACQ] = 1.0
    bus[out + 6] = s[S_ACQ]


def build_tracker(cfg: Tracking, ctx, los: np.ndarray, installed_rpy: Optional[np.ndarray]):
    """The tracker component (the runner's slot between estimator and controller)."""
    from workbench.sim.runner import Built

    if cfg.attitude == "installed":
        if installed_rpy is None:
            raise WorkbenchError("tracking.attitude: 'installed' needs a static vehicle profile")
        att = -1
    else:
        try:
            slot = ctx.layout.get(f"sensors.{cfg.attitude}")
        except KeyError:
            raise WorkbenchError(f"tracking.attitude: no sensor named {cfg.attitude!r} (add "
                                 f"[sensors.{cfg.attitude}] type = \"ahrs\", or use "
                                 f"\"installed\" on a static base)") from None
        if slot.columns != ["roll", "pitch", "yaw"]:
            raise WorkbenchError(f"tracking.attitude: sensor {cfg.attitude!r} does not give the "
                                 f"vehicle attitude (roll, pitch, yaw)")
        att = slot.offset
    every = ctx.every(cfg.rate_hz, "tracking.rate_hz")
    f = np.zeros(13)
    f[F_LOS:F_LOS + 3] = los
    f[F_KEY] = math.radians(ctx.scenario.config.antenna.keyhole_elevation_deg)
    f[F_SLEW], f[F_DT] = math.radians(cfg.slew_rate_deg_s), every * ctx.dt
    if installed_rpy is not None:
        f[F_RPY:F_RPY + 3] = installed_rpy
    f[F_STOW:F_STOW + 3] = ctx.plant.q0
    f[F_HOLD] = math.radians(cfg.keyhole_azimuth_rate_deg_s)
    out = ctx.layout.add("tracker", COLUMNS)
    i = np.array([att, out.offset], dtype=np.int64)
    return Built("tracker", tracker_step, f, i, np.zeros(N_S), every, [out])
