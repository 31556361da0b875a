"""Compiled (numba) kinematics shared by the runner, the sensors and the estimators.

The DH chain of :mod:`workbench.models.kinematics` (the readable numpy reference these are tested
against) written for use inside compiled loops: rotations are row-major 9-vectors, the DH
parameters a flat vector of :data:`DH_SIZE` values, per joint ``[a, d, alpha, offset, cos alpha,
sin alpha]`` (:func:`pack_dh`) — the twist's cosine and sine are constants, and every chain
evaluated per step would otherwise recompute them.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.components import bus as B
from workbench.models.angles import atan2_fast, wrap

DH_STRIDE = 6
DH_SIZE = 3 * DH_STRIDE
"""Length of the packed DH vector of the compiled kinematics."""


def pack_dh(dh) -> np.ndarray:
    """The compiled kinematics' DH vector of a :class:`workbench.models.kinematics.DHParams`."""
    rows = [[dh.a[j], dh.d[j], dh.alpha[j], dh.offset[j], math.cos(dh.alpha[j]),
             math.sin(dh.alpha[j])] for j in range(3)]
    return np.ascontiguousarray(np.array(rows, dtype=float).ravel())


@nb.njit(cache=True)
def rpy_to_matrix(roll, pitch, yaw, R):
    """``R = Rz(yaw)·Ry(pitch)·Rx(roll)`` (world ← vehicle) into the row-major 9-vector ``R``."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    R[0], R[1], R[2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[3], R[4], R[5] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[6], R[7], R[8] = -sp, cp * sr, cp * cr


@nb.njit(cache=True, inline="always")
def rpy_rotation(roll, pitch, yaw):
    """:func:`rpy_to_matrix` as a 9-tuple (registers, no array)."""
    return trig_rotation(math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch),
                         math.sin(yaw), math.cos(yaw))


@nb.njit(cache=True, inline="always")
def trig_rotation(sr, cr, sp, cp, sy, cy):
    """:func:`rpy_rotation` from the sines and cosines of roll, pitch and yaw."""
    return (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,
            sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,
            -sp, cp * sr, cp * cr)


@nb.njit(cache=True)
def _identity(R):
    for n in range(9):
        R[n] = 0.0
    R[0] = R[4] = R[8] = 1.0


@nb.njit(cache=True)
def _link(dh, j, q, R):
    """``R ← R·Rz(q_j + offset_j)·Rx(alpha_j)``; returns the joint axis z_{j-1} and the new x_j."""
    th = q[j] + dh[DH_STRIDE * j + 3]
    c, s = math.cos(th), math.sin(th)
    ca, sa = dh[DH_STRIDE * j + 4], dh[DH_STRIDE * j + 5]
    zx, zy, zz = R[2], R[5], R[8]
    x0, x1, x2 = c * R[0] + s * R[1], c * R[3] + s * R[4], c * R[6] + s * R[7]
    y0, y1, y2 = -s * R[0] + c * R[1], -s * R[3] + c * R[4], -s * R[6] + c * R[7]
    R[0], R[3], R[6] = x0, x1, x2
    R[1], R[4], R[7] = ca * y0 + sa * zx, ca * y1 + sa * zy, ca * y2 + sa * zz
    R[2], R[5], R[8] = -sa * y0 + ca * zx, -sa * y1 + ca * zy, -sa * y2 + ca * zz
    return zx, zy, zz, x0, x1, x2


@nb.njit(cache=True, inline="always")
def _link_s(R, th, ca, sa):
    """:func:`_link` on a 9-tuple: ``(R·Rz(th)·Rx(alpha), z_{j-1}, x_j)``, all in registers."""
    c, s = math.cos(th), math.sin(th)
    zx, zy, zz = R[2], R[5], R[8]
    x0, x1, x2 = c * R[0] + s * R[1], c * R[3] + s * R[4], c * R[6] + s * R[7]
    y0, y1, y2 = -s * R[0] + c * R[1], -s * R[3] + c * R[4], -s * R[6] + c * R[7]
    out = (x0, ca * y0 + sa * zx, -sa * y0 + ca * zx,
           x1, ca * y1 + sa * zy, -sa * y1 + ca * zy,
           x2, ca * y2 + sa * zz, -sa * y2 + ca * zz)
    return out, (zx, zy, zz), (x0, x1, x2)


@nb.njit(cache=True, inline="always")
def boresight_error(R, roll, pitch, yaw, b0, b1, b2, l0, l1, l2):
    """The boresight in the world frame and its angle to the line of sight ``l`` (world, unit).

    ``R`` is ``R_vehicle_dish`` (9-tuple), ``(roll, pitch, yaw)`` the vehicle attitude, ``b`` the
    boresight in the dish frame. Returns ``(w0, w1, w2, angle)``: what the loop scores with the
    true state, and what a terminal computes from its estimates."""
    return boresight_error_rv(R, rpy_rotation(roll, pitch, yaw), b0, b1, b2, l0, l1, l2)


@nb.njit(cache=True, inline="always")
def boresight_error_rv(R, Rv, b0, b1, b2, l0, l1, l2):
    """:func:`boresight_error` with the vehicle's rotation ``Rv`` (world ← vehicle, 9-tuple)."""
    v0 = R[0] * b0 + R[1] * b1 + R[2] * b2
    v1 = R[3] * b0 + R[4] * b1 + R[5] * b2
    v2 = R[6] * b0 + R[7] * b1 + R[8] * b2
    w0 = Rv[0] * v0 + Rv[1] * v1 + Rv[2] * v2
    w1 = Rv[3] * v0 + Rv[4] * v1 + Rv[5] * v2
    w2 = Rv[6] * v0 + Rv[7] * v1 + Rv[8] * v2
    c0, c1, c2 = w1 * l2 - w2 * l1, w2 * l0 - w0 * l2, w0 * l1 - w1 * l0
    return w0, w1, w2, atan2_fast(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2),
                                  w0 * l0 + w1 * l1 + w2 * l2)


@nb.njit(cache=True, inline="always")
def chain_frames(dh, o, q0, q1, q2):
    """``R_vehicle_dish`` and the joint axes at joint angles ``(q0, q1, q2)``, as tuples; the
    packed DH table is ``dh[o : o + DH_SIZE]`` (a parameter vector and an offset, no view).

    Returns ``(R, z0, z1, z2)``: ``R`` row-major (9), ``z_j`` the axis of joint j in vehicle
    coordinates (3 each). The same chain as :func:`dish_rotation` / :func:`joint_axes`, computed in
    registers: the per-step callers (sensors, estimators, controllers, the runner's coupling) write
    nothing to memory, which would force every later read of their arrays to reload.
    """
    eye = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    R, z0, _ = _link_s(eye, q0 + dh[o + 3], dh[o + 4], dh[o + 5])
    o1, o2 = o + DH_STRIDE, o + 2 * DH_STRIDE
    R, z1, _ = _link_s(R, q1 + dh[o1 + 3], dh[o1 + 4], dh[o1 + 5])
    R, z2, _ = _link_s(R, q2 + dh[o2 + 3], dh[o2 + 4], dh[o2 + 5])
    return R, z0, z1, z2


@nb.njit(cache=True, inline="always")
def chain_truth(dh, q0, q1, q2, out):
    """``R_vehicle_dish`` and the joint axes at the true angles into the loop block ``out`` (the
    bus, or a truth row), at :data:`~workbench.components.bus.R_VD` and
    :data:`~workbench.components.bus.JOINT_AXES`; returned too, as tuples."""
    R, z0, z1, z2 = chain_frames(dh, 0, q0, q1, q2)
    for c in range(9):
        out[B.R_VD + c] = R[c]
    for c in range(3):
        out[B.JOINT_AXES + c] = z0[c]
        out[B.JOINT_AXES + 3 + c] = z1[c]
        out[B.JOINT_AXES + 6 + c] = z2[c]
    return R, z0, z1, z2


@nb.njit(cache=True)
def fill_chain_truth(dh, rows):
    """:func:`chain_truth` for every truth row (offline driving of sensors)."""
    for r in range(rows.shape[0]):
        chain_truth(dh, rows[r, B.Q], rows[r, B.Q + 1], rows[r, B.Q + 2], rows[r])


@nb.njit(cache=True, inline="always")
def solve_axes(z0, z1, z2, c0, c1, c2):
    """``q̇`` with ``Σ_j z_j q̇_j = c`` by Cramer's rule with triple products (cyclically
    ``q̇_0 = c·(z1×z2)/det``, ``det = z0·(z1×z2)``); singular only for coplanar axes."""
    a0, a1, a2 = _cross(z1[0], z1[1], z1[2], z2[0], z2[1], z2[2])
    b0, b1, b2 = _cross(z2[0], z2[1], z2[2], z0[0], z0[1], z0[2])
    d0, d1, d2 = _cross(z0[0], z0[1], z0[2], z1[0], z1[1], z1[2])
    det = z0[0] * a0 + z0[1] * a1 + z0[2] * a2
    return ((c0 * a0 + c1 * a1 + c2 * a2) / det, (c0 * b0 + c1 * b1 + c2 * b2) / det,
            (c0 * d0 + c1 * d1 + c2 * d2) / det)


@nb.njit(cache=True)
def dish_rotation(dh, q, R):
    """``R_vehicle_dish`` (row-major 9-vector) of the DH chain at joint angles ``q``."""
    _identity(R)
    for j in range(3):
        _link(dh, j, q, R)


@nb.njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@nb.njit(cache=True)
def joint_axes(dh, q, axes, R):
    """Joint axes (rows of ``axes`` (3, 3), vehicle frame) and ``R_vehicle_dish`` into ``R``."""
    _identity(R)
    for j in range(3):
        zx, zy, zz, _, _, _ = _link(dh, j, q, R)
        axes[j, 0], axes[j, 1], axes[j, 2] = zx, zy, zz


@nb.njit(cache=True)
def joint_rates(dh, q, omega_dish, omega_base, out, work):
    """Joint rates from the dish's angular velocity (dish frame) and the base's (vehicle frame).

    ``R_vd·ω_dish − ω_base = Σ_j z_j q̇_j`` (the relative angular velocity is carried by the joint
    axes z_j), solved by Cramer's rule with triple products (:func:`solve_axes`) — singular only
    when the joint axes become coplanar. ``work`` is unused (kept for callers that pass scratch).
    """
    R, z0, z1, z2 = chain_frames(dh, 0, q[0], q[1], q[2])
    w0, w1, w2 = omega_dish[0], omega_dish[1], omega_dish[2]
    r0 = R[0] * w0 + R[1] * w1 + R[2] * w2 - omega_base[0]
    r1 = R[3] * w0 + R[4] * w1 + R[5] * w2 - omega_base[1]
    r2 = R[6] * w0 + R[7] * w1 + R[8] * w2 - omega_base[2]
    out[0], out[1], out[2] = solve_axes(z0, z1, z2, r0, r1, r2)


@nb.njit(cache=True, inline="always")
def quaternion_rotation(w, x, y, z):
    """The rotation matrix (row-major 9-tuple) of the unit quaternion ``(w, x, y, z)`` (scalar
    first): for an attitude quaternion (vehicle → world) the ``R_world_vehicle`` of
    :func:`rpy_rotation`, without a sine or cosine."""
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


@nb.njit(cache=True)
def ikine(d_world, rpy, keyhole, hold, use_hold, out):
    """Joint angles pointing the dish z axis along ``d_world`` (unit, world) for vehicle ``rpy``.

    The closed form and branch of :func:`workbench.models.kinematics.ikine` (paper Tab. 2 chain): below
    the keyhole elevation ``q = (az, 0, el)``; at or above it the azimuth is ``hold`` (when
    ``use_hold``) or the target's, and cross-level + elevation point the dish. Returns the target's
    elevation in the vehicle frame; an ``out`` of 6 also gets the line of sight in vehicle axes.
    """
    return ikine_rotation(d_world, rpy_rotation(rpy[0], rpy[1], rpy[2]), keyhole, hold,
                          use_hold, out)


@nb.njit(cache=True)
def ikine_rotation(d_world, R, keyhole, hold, use_hold, out):
    """:func:`ikine` for the vehicle attitude ``R`` (``R_world_vehicle``, row-major 9-tuple)."""
    # Rᵀ·d, written out: no allocation
    dx = R[0] * d_world[0] + R[3] * d_world[1] + R[6] * d_world[2]
    dy = R[1] * d_world[0] + R[4] * d_world[1] + R[7] * d_world[2]
    dz = R[2] * d_world[0] + R[5] * d_world[1] + R[8] * d_world[2]
    if out.shape[0] >= 6:  # the line of sight in vehicle axes, for a caller that differentiates
        out[3], out[4], out[5] = dx, dy, dz
    # (a unit vector's components: no overflow, so sqrt(x² + y²) in place of hypot's 20 ns)
    h = math.sqrt(dx * dx + dy * dy)
    az = atan2_fast(dy, dx)
    el = atan2_fast(dz, h)
    if el < keyhole:
        out[0], out[1], out[2] = wrap(az), 0.0, wrap(el)
        return el
    q1 = hold if use_hold else az
    if use_hold or h == 0.0:
        c, s = math.cos(q1 + math.pi / 2), math.sin(q1 + math.pi / 2)
    else:  # cos(az + π/2) and sin(az + π/2) of the line of sight's own azimuth
        c, s = -dy / h, dx / h
    u, v = c * dx + s * dy, -s * dx + c * dy
    ca = math.cos(math.pi / 4)
    x1, y1, z1 = u, ca * v + ca * dz, -ca * v + ca * dz
    out[0] = wrap(q1)
    out[1] = wrap(atan2_fast(-x1, y1))
    out[2] = wrap(atan2_fast(math.sqrt(x1 * x1 + y1 * y1), z1) + math.pi / 4)
    return el
