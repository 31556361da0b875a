"""The compiled side of the sensor models: kinematics, the error chain and the step functions.

Every compiled function of :mod:`workbench.sensors` lives in this one file, so that numba's disk
cache (which does not track calls into other files) can never serve a step compiled against an
older helper. The array layouts below are the contract with the Python builders of
:mod:`~workbench.sensors.inertial` and :mod:`~workbench.sensors.aiding`.

Kinematics (frames as in :mod:`workbench.kinematics`): the inertial motion of the vehicle — angular
velocity ``ω``, angular acceleration ``α`` and specific acceleration ``a − g`` of its reference
point, all in vehicle coordinates — is carried out along the DH chain link by link, the way the
forward pass of recursive Newton–Euler does it. Link ``j`` turns about ``z_{j-1}`` through
``o_{j-1}``, and ``d_j = o_j − o_{j-1} = d_j·z_{j-1} + a_j·x_j`` is fixed in link j:

    α_j = α_{j-1} + q̈_j·z_{j-1} + ω_{j-1} × (q̇_j·z_{j-1})
    ω_j = ω_{j-1} + q̇_j·z_{j-1}
    a_j = a_{j-1} + α_j × d_j + ω_j × (ω_j × d_j)

and a point ``r`` fixed in the last body adds ``α × r + ω × (ω × r)``. The vehicle reference point
(where ``bus[VEH_ACCEL]`` is given) is the DH base origin.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.sim import bus as B
from workbench.models.kinematics_nb import DH_SIZE, DH_STRIDE

# A literal copy of the bus truth layout this file's compiled kernels were built with (see
# workbench.sim.bus.check_layout): editing it is what makes numba recompile them.
B.check_layout("workbench.sensors._kernels", (0, 1, 4, 7, 10, 13, 16, 19, 22, 25, 28, 31, 32, 41, 50))

G0 = 9.80665
"""Standard gravity [m/s²]; ``g_world = (0, 0, −G0)`` in ENU."""

# ----------------------------------------------------------------------------------------- layouts
# Header of the state of every sensor with pre-drawn noise (read by common.make_prepare).
S_J0 = 0  # global sensor-sample index of noise row 0 of the current chunk
S_COUNT = 1  # samples taken so far
S_NEXT = 2  # first sample index the next chunk must start at (Python side only)

# Inertial sensors (gyro, accelerometer).
F_A = 0  # 9: diag(1 + scale factor) · misalignment, row-major
F_LPF = 9  # exp(−2π·bandwidth·Δt); 0 without a filter
F_RES = 10  # quantisation step; 0: none
F_RANGE = 11  # saturation; inf: none
F_LEVER = 12  # 3: sensor position (base: vehicle frame; dish: dish frame, from the dish origin)
F_DH = 15  # DH_SIZE: packed DH table (workbench.models.kinematics_nb.pack_dh)
F_DT = F_DH + DH_SIZE  # sensor period [s]
F_EARTH = F_DT + 1  # 3: Earth rate in world coordinates (zeros when not modelled)
F_IMU_SIZE = F_EARTH + 3

I_OUT = 0  # bus offset of the output slot
I_EVERY = 1  # plant steps per sample
I_MOUNT = 2  # 0 base, 1 dish
I_NLAT = 3  # latency in samples
I_RING = 4  # state offset of the delay line (3 per sample of latency)
I_NOISE = 5  # state offset of the pre-drawn noise rows (3 per sample)
I_NOISY = 6  # 1 when prepare fills noise rows
I_IMU_SIZE = 7

S_LPF = 3  # 3: low-pass filter state
S_QD = 6  # 3: joint rates at the previous sample (q̈ by difference; holds q̈ during the chain)
S_GM = 9  # 3: Gauss–Markov bias carried between chunks (Python side)
S_RW = 12  # 3: random-walk bias carried between chunks (Python side)
S_R = 15  # 9: scratch rotation
S_W = 24  # 3: scratch ω
S_AL = 27  # 3: scratch α
S_AC = 30  # 3: scratch specific acceleration
S_IMU_HEADER = 33

# Compass.
FC_SIGMA, FC_BIAS, FC_PVI, FC_PIV, FC_P = 0, 1, 2, 3, 4
FC_BS = 5  # 3: boresight in the dish frame
FC_DH = 8  # DH_SIZE
FC_WIN = FC_DH + DH_SIZE  # 2 per dropout window: start, end [s]
IC_OUT, IC_EVERY, IC_MOUNT, IC_NOISE, IC_NOISY, IC_NWIN = 0, 1, 2, 3, 4, 5
SC_UP = 3  # Markov link state: 1 up, 0 dropped
SC_LAST = 4  # last valid reading
SC_R = 5  # 9: scratch rotation
SC_HEADER = 14  # noise rows: (normal, uniform) per sample

# Encoder.
FE_CPR = 0  # 3: counts per radian
FE_RES = 3  # 3: radians per count
FE_OFF = 6  # 3: offset [rad]
IE_OUT, IE_EVERY, IE_KIND = 0, 1, 2  # kind: 0 absolute, 1 incremental
SE_INIT = 0
SE_C0 = 1  # 3: counts at the first sample (incremental)


# -------------------------------------------------------------------------------------- kinematics
# The compiled DH kinematics are shared with the runner and the estimators.
from workbench.models.kinematics_nb import (  # noqa: E402,F401
    _cross, _identity, _link, dish_rotation, rpy_to_matrix)


@nb.njit(cache=True, inline="always")
def _rigid(w, al, acc, r0, r1, r2):
    """``acc += α × r + ω × (ω × r)``: a point ``r`` of a rigid body."""
    t0, t1, t2 = _cross(al[0], al[1], al[2], r0, r1, r2)
    u0, u1, u2 = _cross(w[0], w[1], w[2], r0, r1, r2)
    v0, v1, v2 = _cross(w[0], w[1], w[2], u0, u1, u2)
    acc[0] += t0 + v0
    acc[1] += t1 + v1
    acc[2] += t2 + v2


@nb.njit(cache=True, inline="always")
def chain(dh, q, qd, qdd, accel, R, w, al, acc):
    """Carry ω (and, with ``accel``, α and the acceleration) through the links; see module doc.

    ``R`` must hold the identity on entry and holds ``R_vehicle_dish`` on return; all vectors are in
    vehicle coordinates.
    """
    for j in range(3):
        zx, zy, zz, x0, x1, x2 = _link(dh, j, q, R)
        if accel:
            c0, c1, c2 = _cross(w[0], w[1], w[2], zx, zy, zz)
            al[0] += qdd[j] * zx + qd[j] * c0
            al[1] += qdd[j] * zy + qd[j] * c1
            al[2] += qdd[j] * zz + qd[j] * c2
        w[0] += qd[j] * zx
        w[1] += qd[j] * zy
        w[2] += qd[j] * zz
        if accel:
            a, d = dh[DH_STRIDE * j], dh[DH_STRIDE * j + 1]
            _rigid(w, al, acc, d * zx + a * x0, d * zy + a * x1, d * zz + a * x2)


@nb.njit(cache=True, inline="always")
def _imu_motion(f, i, s, bus, accel):
    """Inertial ω and specific force of the sensor into s[S_W], s[S_AC] (vehicle coords) and
    ``R_vehicle_sensor`` into s[S_R]."""
    R, w, al, acc = s[S_R:S_R + 9], s[S_W:S_W + 3], s[S_AL:S_AL + 3], s[S_AC:S_AC + 3]
    earth = f[F_EARTH] != 0.0 or f[F_EARTH + 1] != 0.0 or f[F_EARTH + 2] != 0.0
    if accel or earth:  # the vehicle attitude matters only for world-frame vectors
        rpy_to_matrix(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2], R)
    for c in range(3):  # R is world ← vehicle here: rotate world vectors into the vehicle
        w[c] = bus[B.VEH_OMEGA + c]
        if earth:
            w[c] += R[c] * f[F_EARTH] + R[3 + c] * f[F_EARTH + 1] + R[6 + c] * f[F_EARTH + 2]
        al[c] = bus[B.VEH_ALPHA + c]
        if accel:
            acc[c] = R[c] * bus[B.VEH_ACCEL] + R[3 + c] * bus[B.VEH_ACCEL + 1] \
                + R[6 + c] * (bus[B.VEH_ACCEL + 2] + G0)
    _identity(R)
    if i[I_MOUNT] == 1:
        q, qd = bus[B.Q:B.Q + 3], bus[B.QD:B.QD + 3]
        prev = s[S_QD:S_QD + 3]
        if s[S_COUNT] == 0:
            for c in range(3):
                prev[c] = qd[c]
        for c in range(3):  # q̈ by backward difference over the sensor period, in place
            prev[c] = (qd[c] - prev[c]) / f[F_DT]
        chain(f[F_DH:F_DH + DH_SIZE], q, qd, prev, accel, R, w, al, acc)
        for c in range(3):
            prev[c] = qd[c]
    if accel:
        L = f[F_LEVER:F_LEVER + 3]
        _rigid(w, al, acc, R[0] * L[0] + R[1] * L[1] + R[2] * L[2],
               R[3] * L[0] + R[4] * L[1] + R[5] * L[2], R[6] * L[0] + R[7] * L[1] + R[8] * L[2])


@nb.njit(cache=True, inline="always")
def _measure(f, i, s, bus, k, v):
    """:func:`_measure_axes` of the true vector ``v`` (vehicle coords) in the sensor axes
    ``R^T·v`` (``R = R_vehicle_sensor`` in s[S_R])."""
    R = s[S_R:S_R + 9]
    _measure_axes(f, i, s, bus, k, R[0] * v[0] + R[3] * v[1] + R[6] * v[2],
                  R[1] * v[0] + R[4] * v[1] + R[7] * v[2], R[2] * v[0] + R[5] * v[1] + R[8] * v[2])


@nb.njit(cache=True, inline="always")
def _measure_axes(f, i, s, bus, k, x0, x1, x2):
    """The error chain on the true vector ``x`` in sensor axes: scale/misalignment → low-pass →
    + noise and biases → quantisation → saturation → delay."""
    first = s[S_COUNT] == 0
    a = f[F_LPF]
    row = i[I_NOISE] + 3 * (k // i[I_EVERY] - np.int64(s[S_J0]))
    res, lim = f[F_RES], f[F_RANGE]
    n = i[I_NLAT]
    slot = i[I_RING] + 3 * (np.int64(s[S_COUNT]) % n) if n > 0 else 0
    for c in range(3):
        u = f[F_A + 3 * c] * x0 + f[F_A + 3 * c + 1] * x1 + f[F_A + 3 * c + 2] * x2
        if a != 0.0:
            u = u if first else a * s[S_LPF + c] + (1.0 - a) * u
            s[S_LPF + c] = u
        out = u
        if i[I_NOISY] == 1:
            out += s[row + c]
        if res > 0.0:
            out = math.floor(out / res + 0.5) * res
        out = min(max(out, -lim), lim)
        if n > 0:
            if first:
                for m in range(n):
                    s[i[I_RING] + 3 * m + c] = out
            held = s[slot + c]
            s[slot + c] = out
            out = held
        bus[i[I_OUT] + c] = out
    s[S_COUNT] += 1.0


@nb.njit(B.STEP_SIGNATURE, cache=True)
def gyro_step(f, i, s, bus, k):
    """3-axis gyro: inertial angular rate of its mount, in the sensor frame, through the errors.

    ``ω = ω_vehicle (+ Earth's rate) + Σ_j z_j q̇_j`` (dish mount), seen in the mount's axes; the
    joint axes and ``R_vehicle_dish`` at the true angles come from the truth block, where the
    runner's loop writes them once per step."""
    w0, w1, w2 = bus[B.VEH_OMEGA], bus[B.VEH_OMEGA + 1], bus[B.VEH_OMEGA + 2]
    if f[F_EARTH] != 0.0 or f[F_EARTH + 1] != 0.0 or f[F_EARTH + 2] != 0.0:
        Rw = s[S_R:S_R + 9]  # world ← vehicle: rotate the world-frame Earth rate into the vehicle
        rpy_to_matrix(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2], Rw)
        e0, e1, e2 = f[F_EARTH], f[F_EARTH + 1], f[F_EARTH + 2]
        w0 += Rw[0] * e0 + Rw[3] * e1 + Rw[6] * e2
        w1 += Rw[1] * e0 + Rw[4] * e1 + Rw[7] * e2
        w2 += Rw[2] * e0 + Rw[5] * e1 + Rw[8] * e2
    if i[I_MOUNT] == 1:  # the chain at the true angles, from the truth block
        d0, d1, d2 = bus[B.QD], bus[B.QD + 1], bus[B.QD + 2]
        z = B.JOINT_AXES
        w0 += bus[z] * d0 + bus[z + 3] * d1 + bus[z + 6] * d2
        w1 += bus[z + 1] * d0 + bus[z + 4] * d1 + bus[z + 7] * d2
        w2 += bus[z + 2] * d0 + bus[z + 5] * d1 + bus[z + 8] * d2
        R = B.R_VD
        _measure_axes(f, i, s, bus, k, bus[R] * w0 + bus[R + 3] * w1 + bus[R + 6] * w2,
                      bus[R + 1] * w0 + bus[R + 4] * w1 + bus[R + 7] * w2,
                      bus[R + 2] * w0 + bus[R + 5] * w1 + bus[R + 8] * w2)
    else:
        _measure_axes(f, i, s, bus, k, w0, w1, w2)


@nb.njit(B.STEP_SIGNATURE, cache=True)
def accelerometer_step(f, i, s, bus, k):
    """3-axis accelerometer: specific force ``a − g`` at its position, in the sensor frame."""
    _imu_motion(f, i, s, bus, True)
    _measure(f, i, s, bus, k, s[S_AC:S_AC + 3])


@nb.njit(B.STEP_SIGNATURE, cache=True)
def encoder_step(f, i, s, bus, k):
    """Joint encoders: the angle quantised to whole counts (floor, as a counter reads)."""
    out = i[IE_OUT]
    for c in range(3):
        q = bus[B.Q + c]
        if i[IE_KIND] == 0:
            bus[out + c] = math.floor((q + f[FE_OFF + c]) * f[FE_CPR + c]) * f[FE_RES + c]
        else:
            n = math.floor(q * f[FE_CPR + c])
            if s[SE_INIT] == 0.0:
                s[SE_C0 + c] = n
            bus[out + c] = f[FE_OFF + c] + (n - s[SE_C0 + c]) * f[FE_RES + c]
    s[SE_INIT] = 1.0


from workbench.models.kinematics_nb import wrap  # noqa: E402  (shared with the tracker)


@nb.njit(B.STEP_SIGNATURE, cache=True)
def compass_step(f, i, s, bus, k):
    """Heading aid: ENU yaw of the vehicle x axis (base) or of the boresight (dish) and a validity
    flag; a dropped sample holds the last valid reading with flag 0."""
    R = s[SC_R:SC_R + 9]
    if i[IC_MOUNT] == 0:
        rpy_to_matrix(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2], R)
        bx, by = R[0], R[3]
    else:
        dish_rotation(f[FC_DH:FC_DH + DH_SIZE], bus[B.Q:B.Q + 3], R)
        b0 = R[0] * f[FC_BS] + R[1] * f[FC_BS + 1] + R[2] * f[FC_BS + 2]
        b1 = R[3] * f[FC_BS] + R[4] * f[FC_BS + 1] + R[5] * f[FC_BS + 2]
        b2 = R[6] * f[FC_BS] + R[7] * f[FC_BS + 1] + R[8] * f[FC_BS + 2]
        rpy_to_matrix(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2], R)
        bx = R[0] * b0 + R[1] * b1 + R[2] * b2
        by = R[3] * b0 + R[4] * b1 + R[5] * b2
    normal, uniform = 0.0, 1.0
    if i[IC_NOISY] == 1:
        row = i[IC_NOISE] + 2 * (k // i[IC_EVERY] - np.int64(s[S_J0]))
        normal, uniform = s[row], s[row + 1]
    # Two-state Markov link: stationary dropped fraction FC_P, mean outage set by FC_PIV.
    if s[S_COUNT] == 0:
        up = uniform >= f[FC_P]
    elif s[SC_UP] == 1.0:
        up = not uniform < f[FC_PVI]
    else:
        up = uniform < f[FC_PIV]
    s[SC_UP] = 1.0 if up else 0.0
    valid = up and math.hypot(bx, by) > 1e-9  # heading undefined when looking straight up
    t = bus[B.TIME]
    for n in range(i[IC_NWIN]):
        if f[FC_WIN + 2 * n] <= t < f[FC_WIN + 2 * n + 1]:
            valid = False
    if valid:
        s[SC_LAST] = wrap(math.atan2(by, bx) + f[FC_BIAS] + f[FC_SIGMA] * normal)
    bus[i[IC_OUT]] = s[SC_LAST]
    bus[i[IC_OUT] + 1] = 1.0 if valid else 0.0
    s[S_COUNT] += 1.0


# ------------------------------------------------------------------------------------------- noise
@nb.njit(cache=True)
def add_gauss_markov(w, phi, c, sigma, first, state, rows):
    """``rows += b`` with ``b_j = φ·b_{j-1} + c·w_j``; ``b_0 = σ·w_0`` (stationary start) when
    ``first``. ``state`` carries ``b`` between chunks."""
    for c_ in range(w.shape[1]):
        b = state[c_]
        for j in range(w.shape[0]):
            b = sigma * w[j, c_] if (first and j == 0) else phi * b + c * w[j, c_]
            rows[j, c_] += b
        state[c_] = b


@nb.njit(cache=True)
def scale_add(rows, c, offset):
    """``rows = c·rows + offset`` (per column), in place: white noise on a constant bias."""
    for j in range(rows.shape[0]):
        for c_ in range(rows.shape[1]):
            rows[j, c_] = c * rows[j, c_] + offset[c_]


@nb.njit(cache=True)
def add_random_walk(w, c, state, rows):
    """``rows += b`` with ``b_j = b_{j-1} + c·w_j`` from the carried ``state`` (0 at the start)."""
    for c_ in range(w.shape[1]):
        b = state[c_]
        for j in range(w.shape[0]):
            b = b + c * w[j, c_]
            rows[j, c_] += b
        state[c_] = b


_F1, _F2, _I1 = nb.types.float64[::1], nb.types.float64[:, ::1], nb.types.int64[::1]


@nb.njit(nb.types.int64(B.STEP_FUNCTION, _F1, _I1, _F1, nb.types.int64, _F2, _F1,
                        nb.types.int64, nb.types.int64, nb.types.float64, nb.types.int64,
                        nb.types.int64, _F2), cache=True)
def drive_loop(step, f, i, s, every, truth, bus, k0, n, dt, out_offset, row0, out):
    """Plant steps ``k0 … k0+n-1`` offline: truth block from ``truth`` (one row per step, or one
    row held), ``bus[TIME] = k·dt``, the step on ``k % every == 0``, its slot into ``out``."""
    width = out.shape[1]
    row = row0
    for r in range(n):
        k = k0 + r
        src = 0 if truth.shape[0] == 1 else r
        for c in range(truth.shape[1]):
            bus[c] = truth[src, c]
        bus[B.TIME] = k * dt
        if k % every == 0:
            step(f, i, s, bus, k)
            for c in range(width):
                out[row, c] = bus[out_offset + c]
            row += 1
    return row
