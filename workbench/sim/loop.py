"""The compiled loop: plant steps, the stages in order, the record.

Time base: an integer step counter at the plant rate; a stage runs when ``k % every == 0`` (its
rate is a whole fraction of the plant rate) and its outputs are held on the bus until its next
update (zero-order hold). The command on ``tau_cmd`` reaches the plant ``latency`` steps later.

Per step ``k`` (time ``t_k = k·dt``, state ``x_k``) the loop

1. writes the loop block of the bus (:mod:`workbench.components.bus`): ``x_k``, the vehicle motion at
   ``t_k`` and the chain at the true angles,
2. runs the due stages in their order — sensors, fault stages, estimators, trackers, controllers
   (each a compiled ``step(f, i, s, bus, k)`` called through :mod:`workbench.sim.dispatch`),
3. applies the delayed, saturated torque (plus the scenario's open-loop input) for one RK4 step
   — or, with a drive (:mod:`workbench.models.plant.drive`), takes it as the drive's torque
   demand and applies the load torque the drive delivers,
4. on log ticks scores the true pointing and the declared estimates, and copies the bus into the
   record — so row ``j`` is the whole signal state at ``t_k``.

No Python runs per step, and the loop's type does not depend on the components: it is compiled
once and cached (the stages arrive as integer tables).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: the one cache mechanism)
from workbench.components import bus as B
from workbench.models.angles import wrap
from workbench.models.kinematics_nb import boresight_error_rv, chain_truth, trig_rotation
from workbench.models.plant.drive import D_JC, drive_step
from workbench.models.plant.imbalance import imbalance_torques
from workbench.models.plant.limits import L_STOP, stop_step, stop_torque
from workbench.models.plant.siso import net_torque, step_axis
from workbench.models.plant.transmission import (
    S_CONTACT,
    S_QM,
    S_WM,
    shaft_torque,
    transmission_step,
)
from workbench.sim import exo as X
from workbench.sim.dispatch import floats, ints, step_at


@nb.njit(cache=True, inline="always")
def _score_pointing(bus, R, boresight, row):
    """True boresight (world) and its angle to the true line of sight, into the loop block.

    ``R`` is ``R_vehicle_dish`` (9-tuple) at the step's joint angles, ``boresight`` the boresight
    in the dish frame (3), ``row`` the step's exogenous row (the vehicle attitude's sines and
    cosines)."""
    t = X.TRIG
    Rv = trig_rotation(row[t], row[t + 1], row[t + 2], row[t + 3], row[t + 4], row[t + 5])
    w0, w1, w2, angle = boresight_error_rv(R, Rv, boresight[0], boresight[1], boresight[2],
                                           bus[B.LOS], bus[B.LOS + 1], bus[B.LOS + 2])
    bus[B.BORESIGHT], bus[B.BORESIGHT + 1], bus[B.BORESIGHT + 2] = w0, w1, w2
    bus[B.POINTING_ERROR] = angle


@nb.njit(cache=True, inline="always")
def due(k0, every):
    """The first step ``k ≥ k0`` with ``k % every == 0``."""
    return (k0 + every - 1) // every * every


_F1, _F2, _I1, _I2 = (nb.types.float64[::1], nb.types.float64[:, ::1], nb.types.int64[::1],
                      nb.types.int64[:, ::1])
_I64 = nb.types.int64
_CHUNK_SIGNATURE = _I64(_I64, _I64, nb.types.float64, _I64, _F2, _F1, nb.types.boolean, _F1, _F2,
                        _I2, _I2, _I1, _F2, _I64, _F1, _I64, _F2, _F1, _F1, _I1, _I1, _I1, _I1,
                        _F2, _I1, nb.types.boolean, _F2, _F1, nb.types.boolean, _F2, _F1,
                        nb.types.boolean, _F2, _F2, nb.types.boolean, _F2, _F1,
                        nb.types.boolean)


@nb.njit(_CHUNK_SIGNATURE, cache=True)
def run_chunk(k0, n, dt, law, pp, x, coupling, dh, exo, steps, views, every, ring, latency, bus,
              rec_every, rec, pointing, rate_limit, status, est_cols, truth_cols, angle, sums,
              rec_cols, imbalanced, bodies, mount, driven, drive, dstate, transmitted, trans,
              tstate, stopped, stops, sstate, disturbed):
    """Advance ``n`` plant steps from global step ``k0``; returns the number of record rows.

    Plant: ``law``, ``pp`` (packed axis parameters, :mod:`workbench.models.plant.siso`), ``x =
    [q(3), qd(3)]`` (updated in place), ``coupling`` (base motion along the joint axes), ``dh``
    (packed DH table). ``exo[i]``: the exogenous inputs of step ``k0 + i``
    (:mod:`workbench.sim.exo`: vehicle motion, open-loop torque).

    Stages: ``steps`` / ``views`` (:mod:`workbench.sim.dispatch`) and ``every`` (plant steps per
    update), in running order. ``ring`` is the delay line of ``tau_cmd`` (``latency`` steps).

    Divergence: when a step leaves an axis with a non-finite state or a rate beyond
    ``rate_limit[axis]``, the loop stops after recording that step (if it is a log tick) and sets
    ``status = [k, axis]`` (``status[0] = -1`` otherwise).

    Scoring on log ticks: the true boresight and its pointing error against the true line of sight
    of the loop block (``pointing``: the boresight in the dish frame, 3), and for the declared
    estimates ``sums[j] += (e, e², —, 1)``, ``sums[j, 2] = max |e|`` with ``e = bus[est_cols[j]]
    − bus[truth_cols[j]]`` (wrapped when ``angle[j] == 1``) — the estimate KPIs without keeping
    per-sample errors.

    ``rec_cols``: the bus entries copied into a record row (``rec`` has that many columns); empty:
    the whole bus. A run that is neither logged nor kept records only what its KPIs read.

    Imbalance (``imbalanced``): the torques of gravity and of the base's accelerations on the
    bodies' off-axis masses (``bodies``, the pedestal at ``mount``;
    :mod:`workbench.models.plant.imbalance`), at the step's state and held over the step like
    the base coupling.

    Drive (``driven``): the saturated command is the load-side torque demand of each axis's BLDC
    drive (``drive``, :mod:`workbench.models.plant.drive`), whose state ``dstate = [i(3),
    q̇_prev(3)]`` (motor currents and the previous step's rates) is updated in place; the axis
    then gets the drive's load torque (logged as ``tau``, the current at ``t_k`` as
    ``motor_current``) and the base reaction of its load and rotor, ``(J + N·J_m)·α``. The
    back-EMF is taken at the step's midpoint, extrapolated from the last two rates.

    Transmission (``transmitted``): each axis is the chain of
    :mod:`workbench.models.plant.transmission` (table ``trans``, state ``tstate``, updated in
    place; ``x`` is then the load hub's): the torque (the ideal source's or the drive's, which
    then reads the motor side's angle and rate) drives the motor side, the friction, the
    imbalance and the base reaction act on the hub and the modes.

    End stops (``stopped``): the axes with a stop in ``stops``
    (:mod:`workbench.models.plant.limits`) step through
    :func:`~workbench.models.plant.limits.stop_step`, their contact states in ``sstate``
    (updated in place); the stop torque at ``t_k`` is logged as ``stop_torque``.

    Disturbances (``disturbed``): the external torque of ``exo`` (the wind's) acts on each axis
    beside the imbalance (after the motor's saturation; on the hub with a transmission), logged
    as ``disturbance_torque``.
    """
    nring = ring.shape[0]
    m = steps.shape[0]
    row = 0
    # The next step each stage is due at: one comparison per stage and step, where a modulo
    # would cost an integer division (tens of cycles) per stage and step.
    nxt = np.empty(m, dtype=np.int64)
    for j in range(m):
        nxt[j] = due(k0, every[j])
    nr = due(k0, rec_every)
    slot = k0 % nring  # the ring entry written at step k; the one read is `latency` behind
    for i in range(n):
        k = k0 + i
        bus[B.TIME] = k * dt
        for a in range(3):
            bus[B.Q + a] = x[a]
            bus[B.QD + a] = x[3 + a]
            bus[B.VEH_RPY + a] = exo[i, X.RPY + a]
            bus[B.VEH_OMEGA + a] = exo[i, X.OMEGA + a]
            bus[B.VEH_ALPHA + a] = exo[i, X.ALPHA + a]
            bus[B.VEH_ACCEL + a] = exo[i, X.ACCEL + a]
            bus[B.VEH_VEL + a] = exo[i, X.VELOCITY + a]
            bus[B.LOS + a] = exo[i, X.LOS + a]
            bus[B.MOTOR_CURRENT + a] = dstate[a]  # zero without a drive
        if transmitted:
            for a in range(3):
                bus[B.MOTOR_Q + a] = tstate[a, S_QM]
                bus[B.MOTOR_QD + a] = tstate[a, S_WM]
                bus[B.SHAFT_TORQUE + a] = shaft_torque(trans, a, tstate, x)
                bus[B.CONTACT + a] = tstate[a, S_CONTACT]
        if stopped:
            for a in range(3):
                bus[B.STOP_TORQUE + a] = stop_torque(stops, a, sstate[a], x[a], x[3 + a])
        bus[B.SLANT_RANGE] = exo[i, X.RANGE]
        # The chain at the step's true angles, once for everyone: the sensors read it from the
        # loop block, the coupling and the scoring use it here.
        R, z0, z1, z2 = chain_truth(dh, x[0], x[1], x[2], bus)
        for j in range(m):
            if k == nxt[j]:
                step = step_at(steps, j)
                step(floats(views, j, 0), ints(views, j), floats(views, j, 2), bus, k)
                nxt[j] += every[j]
        for a in range(3):
            ring[slot, a] = bus[B.TAU_CMD + a]
        delayed = slot - latency
        if delayed < 0:
            delayed += nring
        slot += 1
        if slot == nring:
            slot = 0
        scoring = k == nr
        if scoring:  # score before the step changes x (the record row is the state at t_k)
            nr += rec_every
            _score_pointing(bus, R, pointing, exo[i])
        t_imb = (0.0, 0.0, 0.0)
        if imbalanced:
            t_imb = imbalance_torques(dh, x[0], x[1], x[2], exo[i, X.RPY:X.RPY + 3],
                                      exo[i, X.ACCEL:X.ACCEL + 3], exo[i, X.OMEGA:X.OMEGA + 3],
                                      exo[i, X.ALPHA:X.ALPHA + 3], mount, bodies)
        if disturbed:
            for a in range(3):
                bus[B.DISTURBANCE_TORQUE + a] = exo[i, X.EXT_TORQUE + a]
        for a in range(3):
            J = pp[a, 0]
            t_ext = t_imb[a]
            if disturbed:
                t_ext += exo[i, X.EXT_TORQUE + a]
            alpha = 0.0
            if coupling:  # the base's angular acceleration about the joint axis
                z = z0 if a == 0 else (z1 if a == 1 else z2)
                alpha = (z[0] * exo[i, X.MEAN_ALPHA] + z[1] * exo[i, X.MEAN_ALPHA + 1]
                         + z[2] * exo[i, X.MEAN_ALPHA + 2])
            cmd = ring[delayed, a] if k >= latency else 0.0
            u_raw = cmd + exo[i, X.TORQUE + a]
            tmax = pp[a, 5]
            if transmitted:  # the chain: the torque drives the motor side
                tau = min(max(u_raw, -tmax), tmax)
                if driven:
                    w = tstate[a, S_WM]
                    tau, dstate[a] = drive_step(drive, a, tau, dstate[a], tstate[a, S_QM],
                                                1.5 * w - 0.5 * dstate[3 + a], dt)
                    dstate[3 + a] = w
                bus[B.TAU + a] = tau
                transmission_step(trans, a, tstate, x, law, pp[a, 1], pp[a, 2], pp[a, 3],
                                  pp[a, 4], tau, alpha, t_ext, dt)
                continue
            if driven:
                w = x[3 + a]
                tau, dstate[a] = drive_step(drive, a, min(max(u_raw, -tmax), tmax), dstate[a],
                                            x[a], 1.5 * w - 0.5 * dstate[3 + a], dt)
                dstate[3 + a] = w
                bus[B.TAU + a] = tau
                u = tau - drive[a, D_JC] * alpha + t_ext
            else:
                bus[B.TAU + a] = min(max(u_raw, -tmax), tmax)
                u = net_torque(u_raw, tmax, J, alpha) + t_ext
            if stopped and stops[a, L_STOP] != 0.0:
                x[a], x[3 + a], sstate[a] = stop_step(stops, a, law, x[a], x[3 + a], sstate[a], u,
                                                      J, pp[a, 1], pp[a, 2], pp[a, 3], pp[a, 4],
                                                      dt)
            else:
                x[a], x[3 + a] = step_axis(law, x[a], x[3 + a], u, J, pp[a, 1], pp[a, 2],
                                           pp[a, 3], pp[a, 4], dt)
        if scoring:
            if rec_cols.size == 0:
                for c in range(bus.shape[0]):
                    rec[row, c] = bus[c]
            else:
                for c in range(rec_cols.size):
                    rec[row, c] = bus[rec_cols[c]]
            row += 1
            for c in range(est_cols.size):
                e = bus[est_cols[c]] - bus[truth_cols[c]]
                if angle[c] == 1:
                    e = wrap(e)
                sums[c, 0] += e
                sums[c, 1] += e * e
                if not abs(e) <= sums[c, 2]:  # a NaN error makes the max NaN too
                    sums[c, 2] = abs(e)
                sums[c, 3] += 1.0
        for a in range(3):  # NaN fails both comparisons
            if not (abs(x[3 + a]) <= rate_limit[a] and abs(x[a]) < math.inf):
                status[0], status[1] = k, a
                return row
    return row
