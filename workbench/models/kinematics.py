"""Kinematics of the 3-axis SOTM antenna (paper section 2.3) and of its line of sight to a GEO satellite.

Frames (see ``DESIGN.md``): ``world`` is local ENU (x East, y North, z Up); ``vehicle`` is the antenna
base, x forward, y left, z up; the DH frames 1, 2, 3 ride on the ``azimuth``, ``cross_level`` and
``elevation`` bodies, and frame 3 is the ``dish`` frame. Joint order is (azimuth q1, cross-level q2,
elevation q3). Vehicle attitude is (roll, pitch, yaw) with ``R_world_vehicle = Rz(yaw)·Ry(pitch)·Rx(roll)``,
yaw counter-clockwise from East. Every function is vectorised over leading axes; angles are radians.

With the paper's Tab. 2 and the boresight along the dish z axis, q2 = 0 gives the classic az-el
pointing ``(cos q3 cos q1, cos q3 sin q1, sin q3)`` in the vehicle frame; q2 is a cross-level axis
tilted 45° up from the azimuth direction, which the inverse kinematics uses to keep the azimuth rate
bounded in the zenith keyhole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workbench.errors import ParameterError
from workbench.models.angles import wrap_angle

FRAME_NAMES = ("vehicle", "azimuth", "cross_level", "dish")
"""Names of the frames returned by :func:`joint_frames`, in order (frame 3 is the elevation body = dish)."""

WGS84_A = 6378137.0
"""WGS-84 semi-major axis [m]."""
WGS84_F = 1.0 / 298.257223563
"""WGS-84 flattening."""
GEO_RADIUS = 42164.17e3
"""Geostationary orbit radius from the Earth's centre [m]."""

_D_Q = np.array([[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0] * 4, [0.0] * 4])
"""Differential operator of eq. (7): d/dθ Rz(θ) = D_q · Rz(θ) = Rz(θ) · D_q."""


# --------------------------------------------------------------------------------------------- input checks
def _finite(x, name: str, last: int | None = None) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if last is not None and (arr.ndim == 0 or arr.shape[-1] != last):
        raise ParameterError(f"{name}: expected shape (..., {last}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name}: must be finite (got NaN or inf)")
    return arr


def _nonzero_unit(v, name: str) -> np.ndarray:
    v = _finite(v, name, 3)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    # A zero vector has no direction; 1e-300 only rejects exact (or underflowed) zeros.
    if np.any(n < 1e-300):
        raise ParameterError(f"{name}: must be a non-zero vector")
    return v / n


# --------------------------------------------------------------------------------------------- DH chain
@dataclass(frozen=True)
class DHParams:
    """Denavit-Hartenberg parameters, one entry per joint (azimuth, cross-level, elevation).

    Attributes
    ----------
    a, d, alpha, offset : ndarray, shape (3,)
        Link length [m], link offset [m], link twist [rad] and joint-angle offset [rad] (read-only).
    """

    a: np.ndarray
    d: np.ndarray
    alpha: np.ndarray
    offset: np.ndarray

    def __post_init__(self):
        for name in ("a", "d", "alpha", "offset"):
            arr = _finite(getattr(self, name), f"dh.{name}").copy()
            if arr.shape != (3,):
                raise ParameterError(f"dh.{name}: expected 3 values, got shape {arr.shape}")
            arr.setflags(write=False)  # frozen means frozen: no one mutates a model mid-run
            object.__setattr__(self, name, arr)

    @classmethod
    def paper(cls, d1: float = 0.4) -> DHParams:
        """The paper's Tab. 2 with azimuth-to-cross-level height ``d1`` [m]."""
        if not math.isfinite(d1):
            raise ParameterError(f"d1: must be finite, got {d1!r}")
        return cls(
            a=np.zeros(3),
            d=np.array([d1, 0.0, 0.0]),
            alpha=np.array([np.pi / 4, -np.pi / 2, np.pi / 2]),
            offset=np.array([np.pi / 2, np.pi / 2, -np.pi / 4]),
        )


_PAPER = DHParams.paper()


def _rz_tz(theta: np.ndarray, d) -> np.ndarray:
    """T_{i-1,i'} of eq. (3): Rz(theta)·Tz(d), shape theta.shape + (4, 4)."""
    c, s = np.cos(theta), np.sin(theta)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 1, 0], T[..., 1, 1] = c, -s, s, c
    T[..., 2, 2], T[..., 3, 3] = 1.0, 1.0
    T[..., 2, 3] = d
    return T


def _tx_rx(a: float, alpha: float) -> np.ndarray:
    """T_{i',i} of eq. (3): Tx(a)·Rx(alpha), a constant (4, 4)."""
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[1.0, 0, 0, a], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _chain(q, dh: DHParams | None):
    """Per-joint factors: (T_{i-1,i'} list, T_{i',i} list, link transforms A_i list)."""
    dh = _PAPER if dh is None else dh
    q = _finite(q, "q", 3)
    rot = [_rz_tz(q[..., i] + dh.offset[i], dh.d[i]) for i in range(3)]
    twist = [_tx_rx(dh.a[i], dh.alpha[i]) for i in range(3)]
    return rot, twist, [rot[i] @ twist[i] for i in range(3)]


def link_transforms(q, dh: DHParams | None = None) -> list[np.ndarray]:
    """The three link transforms ``A_i = T_{i-1,i'}·T_{i',i}`` of eq. (3), each (..., 4, 4)."""
    return _chain(q, dh)[2]


def joint_frames(q, dh: DHParams | None = None) -> np.ndarray:
    """Cumulative frames ``T_vehicle_k`` for k = 0 (vehicle, identity), 1, 2, 3 (dish).

    Parameters
    ----------
    q : array_like, shape (..., 3)
        Joint angles (azimuth, cross-level, elevation) [rad].
    dh : DHParams, optional
        Defaults to ``DHParams.paper()``.

    Returns
    -------
    ndarray, shape (..., 4, 4, 4)
        ``[..., k, :, :]`` maps frame-k coordinates to vehicle coordinates; names in :data:`FRAME_NAMES`.
    """
    _, _, A = _chain(q, dh)
    frames = [np.broadcast_to(np.eye(4), A[0].shape)]
    for Ai in A:
        frames.append(frames[-1] @ Ai)
    return np.stack(frames, axis=-3)


def elevation_axis(dh: DHParams | None = None) -> np.ndarray:
    """The elevation joint's axis ``z₂`` in the dish frame: ``Rx(−α₃)·ẑ = (0, sin α₃, cos α₃)``,
    whatever the joint angles (the elevation joint turns the dish frame about it)."""
    alpha = (dh or DHParams.paper()).alpha[2]
    return np.array([0.0, np.sin(alpha), np.cos(alpha)])


SINGULAR_BORESIGHT_DEG = 1.0
"""A boresight closer than this to the elevation axis is a singular mount: the elevation joint
would spin the beam about itself instead of raising it, and the inverse kinematics has no
solution off that line."""


def fkine(q, dh: DHParams | None = None) -> np.ndarray:
    """Antenna transform ``T_A = T_vehicle_dish`` of eq. (4).

    Parameters
    ----------
    q : array_like, shape (..., 3)
        Joint angles [rad].
    dh : DHParams, optional
        Defaults to ``DHParams.paper()``.

    Returns
    -------
    ndarray, shape (..., 4, 4)
    """
    _, _, A = _chain(q, dh)
    return A[0] @ A[1] @ A[2]


def fkine_dot(q, qd, dh: DHParams | None = None) -> np.ndarray:
    """Time derivative of ``T_A`` by eqs. (6)-(7): ``sum_i A_1..A_{i-1} T_{i-1,i'} D_q T_{i',i} A_{i+1}..A_3 q̇_i``.

    Returns
    -------
    ndarray, shape (..., 4, 4)
    """
    rot, twist, A = _chain(q, dh)
    qd = _finite(qd, "qd", 3)
    # Joint i only differentiates its own Rz factor; prefix and suffix products stay as they are.
    terms = [rot[0] @ _D_Q @ twist[0] @ A[1] @ A[2],
             A[0] @ rot[1] @ _D_Q @ twist[1] @ A[2],
             A[0] @ A[1] @ rot[2] @ _D_Q @ twist[2]]
    return np.sum([t * qd[..., i, None, None] for i, t in enumerate(terms)], axis=0)


# --------------------------------------------------------------------------------------------- roll-pitch-yaw
def rpy(T) -> np.ndarray:
    """Roll, pitch, yaw of a rotation (eq. 5), ZYX convention ``R = Rz(yaw)·Ry(pitch)·Rx(roll)``.

    With 1-based entries t_ij: roll = atan2(t32, t33), pitch = atan2(-t31, sqrt(t32² + t33²)),
    yaw = atan2(t21, t11). Eq. (5) as printed calls the t21/t11 angle φ and the t32/t33 angle ψ, while
    the text calls φ "roll": the t21/t11 angle is in fact the rotation about z (yaw) and the t32/t33
    one the rotation about x (roll). We name them by their axes. Pitch is in [-π/2, π/2]; at ±π/2
    roll and yaw are not separable (gimbal lock) and the split returned is arbitrary.

    Note that the DH dish frame has x up and z along the boresight, so ``rpy(fkine(q))`` sits at
    pitch = -(π/2 - elevation): it is in gimbal lock when the dish points at the horizon.

    Parameters
    ----------
    T : array_like, shape (..., 3, 3) or (..., 4, 4)

    Returns
    -------
    ndarray, shape (..., 3)
        (roll, pitch, yaw) [rad].
    """
    T = _finite(T, "T")
    if T.ndim < 2 or T.shape[-2:] not in ((3, 3), (4, 4)):
        raise ParameterError(f"T: expected shape (..., 3, 3) or (..., 4, 4), got {T.shape}")
    roll = np.arctan2(T[..., 2, 1], T[..., 2, 2])
    pitch = np.arctan2(-T[..., 2, 0], np.hypot(T[..., 2, 1], T[..., 2, 2]))
    yaw = np.arctan2(T[..., 1, 0], T[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


def rpy_matrix(angles) -> np.ndarray:
    """Rotation matrix ``Rz(yaw)·Ry(pitch)·Rx(roll)`` of (roll, pitch, yaw), shape (..., 3, 3);
    inverse of :func:`rpy`."""
    angles = _finite(angles, "rpy", 3)
    cr, cp, cy = (np.cos(angles[..., i]) for i in range(3))
    sr, sp, sy = (np.sin(angles[..., i]) for i in range(3))
    R = np.empty(angles.shape[:-1] + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -sp, cp * sr, cp * cr
    return R


def euler_rates_to_body(angles, rates) -> np.ndarray:
    """Body angular velocity of a ZYX (roll, pitch, yaw) attitude from its angle rates, shape (..., 3)."""
    angles, rates = _finite(angles, "rpy", 3), _finite(rates, "rpy_rate", 3)
    r, p = angles[..., 0], angles[..., 1]
    rd, pd, yd = rates[..., 0], rates[..., 1], rates[..., 2]
    return np.stack([rd - yd * np.sin(p),
                     pd * np.cos(r) + yd * np.sin(r) * np.cos(p),
                     -pd * np.sin(r) + yd * np.cos(r) * np.cos(p)], axis=-1)


def body_to_euler_rates(angles, omega_body) -> np.ndarray:
    """(roll, pitch, yaw) rates from the body angular velocity; singular (inf) at pitch = ±π/2."""
    angles, w = _finite(angles, "rpy", 3), _finite(omega_body, "omega_body", 3)
    r, p = angles[..., 0], angles[..., 1]
    # The y-z body rates projected on the yaw axis: shared by roll and yaw rates.
    s = w[..., 1] * np.sin(r) + w[..., 2] * np.cos(r)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack([w[..., 0] + s * np.tan(p),
                         w[..., 1] * np.cos(r) - w[..., 2] * np.sin(r),
                         s / np.cos(p)], axis=-1)


def _vee(S: np.ndarray) -> np.ndarray:
    # Antisymmetric part only: rounding leaves a tiny symmetric residue in R^T·Ṙ.
    return 0.5 * np.stack([S[..., 2, 1] - S[..., 1, 2], S[..., 0, 2] - S[..., 2, 0],
                           S[..., 1, 0] - S[..., 0, 1]], axis=-1)


def velocity(q, qd, dh: DHParams | None = None):
    """Dish angular velocity from joint rates, eqs. (6)-(8).

    ``V_A = T_A^{-1}·Ṫ_A``; its rotation block is ``skew(omega_body)``.

    Parameters
    ----------
    q, qd : array_like, shape (..., 3)
        Joint angles [rad] and rates [rad/s].
    dh : DHParams, optional

    Returns
    -------
    omega_body : ndarray, shape (..., 3)
        Angular velocity of the dish relative to the vehicle, in dish coordinates [rad/s]
        (``R_A @ omega_body`` gives it in vehicle coordinates).
    rpy_rates : ndarray, shape (..., 3)
        Rates of ``rpy(fkine(q))`` [rad/s]; inf/NaN where that attitude is in gimbal lock.
    """
    omega, R = _omega_body(q, qd, dh)
    return omega, body_to_euler_rates(rpy(R), omega)


def _omega_body(q, qd, dh):
    R = fkine(q, dh)[..., :3, :3]
    # T_A^{-1} Ṫ_A: only the rotation block is needed, and R^{-1} = R^T.
    return _vee(np.swapaxes(R, -1, -2) @ fkine_dot(q, qd, dh)[..., :3, :3]), R


# --------------------------------------------------------------------------------------------- vehicle
def vehicle_transform(vehicle_rpy) -> np.ndarray:
    """``T_w = T_world_vehicle`` (eq. 11) from the vehicle's (roll, pitch, yaw): rotation only, shape (..., 4, 4)."""
    R = rpy_matrix(_finite(vehicle_rpy, "vehicle_rpy", 3))
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3], T[..., 3, 3] = R, 1.0
    return T


def total_transform(q, vehicle_rpy, dh: DHParams | None = None) -> np.ndarray:
    """``T = T_w·T_A = T_world_dish`` of eq. (13), shape (..., 4, 4)."""
    return vehicle_transform(vehicle_rpy) @ fkine(q, dh)


def angular_velocity_world(q, qd, vehicle_rpy, vehicle_rpy_rate, dh: DHParams | None = None) -> np.ndarray:
    """Angular velocity of the dish in world coordinates, vehicle motion included, shape (..., 3)."""
    Rw = rpy_matrix(_finite(vehicle_rpy, "vehicle_rpy", 3))
    w_vehicle = euler_rates_to_body(vehicle_rpy, vehicle_rpy_rate)
    omega_dish, R_A = _omega_body(q, qd, dh)
    return (Rw @ (w_vehicle + (R_A @ omega_dish[..., None])[..., 0])[..., None])[..., 0]


# --------------------------------------------------------------------------------------------- satellite geometry
def _site(lat, lon, alt):
    lat, lon, alt = _finite(lat, "lat"), _finite(lon, "lon"), _finite(alt, "alt")
    if np.any(np.abs(lat) > np.pi / 2):
        raise ParameterError("lat: must be within [-pi/2, pi/2] rad")
    e2 = WGS84_F * (2.0 - WGS84_F)
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    N = WGS84_A / np.sqrt(1.0 - e2 * sl**2)  # prime-vertical radius of curvature
    ecef = np.stack([(N + alt) * cl * co, (N + alt) * cl * so, (N * (1.0 - e2) + alt) * sl], axis=-1)
    east = np.stack([-so, co, np.zeros_like(co)], axis=-1)
    north = np.stack([-sl * co, -sl * so, cl], axis=-1)
    up = np.stack([cl * co, cl * so, sl], axis=-1)
    return ecef, east, north, up


def _enu_to_sat(lat, lon, alt, sat_lon) -> np.ndarray:
    ecef, east, north, up = _site(lat, lon, alt)
    sat_lon = _finite(sat_lon, "sat_lon")
    sat = np.stack([GEO_RADIUS * np.cos(sat_lon), GEO_RADIUS * np.sin(sat_lon),
                    np.zeros_like(sat_lon)], axis=-1)
    r = sat - ecef
    return np.stack([np.sum(r * east, -1), np.sum(r * north, -1), np.sum(r * up, -1)], axis=-1)


def look_angles(lat, lon, alt, sat_lon):
    """Azimuth and elevation of a geostationary satellite from a WGS-84 site.

    Parameters
    ----------
    lat, lon : array_like
        Geodetic latitude and longitude of the site [rad], east positive.
    alt : array_like
        Height above the ellipsoid [m].
    sat_lon : array_like
        Longitude of the satellite [rad]; it sits on the equator at :data:`GEO_RADIUS`.

    Returns
    -------
    azimuth : ndarray
        From North, clockwise, in [0, 2π) [rad]; arbitrary where the satellite is at the zenith.
    elevation : ndarray
        Above the local horizon (the ellipsoid's tangent plane) [rad]; negative if below it.
    """
    e, n, u = np.moveaxis(_enu_to_sat(lat, lon, alt, sat_lon), -1, 0)
    az = np.mod(np.arctan2(e, n), 2.0 * np.pi)
    az = np.where(az >= 2.0 * np.pi, 0.0, az)  # mod of a tiny negative rounds up to 2π
    return az, np.arctan2(u, np.hypot(e, n))


def line_of_sight_world(lat, lon, alt, sat_lon) -> np.ndarray:
    """Unit vector from the site to a geostationary satellite in world (ENU) coordinates, shape (..., 3)."""
    r = _enu_to_sat(lat, lon, alt, sat_lon)
    return r / np.linalg.norm(r, axis=-1, keepdims=True)


def boresight(q, vehicle_rpy, dh: DHParams | None = None, boresight=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Unit boresight vector in world coordinates; ``boresight`` is given in the dish frame, shape (..., 3)."""
    b = _nonzero_unit(boresight, "boresight")
    R = total_transform(q, vehicle_rpy, dh)[..., :3, :3]
    return (R @ b[..., None])[..., 0]


def pointing_error(boresight_vec, los_vec) -> np.ndarray:
    """Angle between two vectors [rad] in [0, π], accurate for tiny angles.

    ``atan2(|a × b|, a · b)`` keeps full relative precision near 0 and π where ``acos`` of the dot
    product loses half the digits (1e-9 rad would read as 0). The vectors need not be unit length.
    """
    a, b = _nonzero_unit(boresight_vec, "boresight_vec"), _nonzero_unit(los_vec, "los_vec")
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


# --------------------------------------------------------------------------------------------- inverse kinematics
def ikine(direction, vehicle_rpy, dh: DHParams | None = None, *,
          keyhole_elevation: float = math.radians(80.0), azimuth_hold=None) -> np.ndarray:
    """Joint angles that point the dish z axis along a world direction (closed form).

    The branch. Let ``el`` be the target's elevation above the vehicle x-y plane.

    * ``el < keyhole_elevation``: cross-level centred, ``q2 = 0``, ``q1 = atan2(d_y, d_x)``,
      ``q3 = el`` (the classic az-el solution).
    * ``el >= keyhole_elevation`` (zenith keyhole, where an az-el gimbal's azimuth rate grows like
      1/cos(el)): ``q1 = azimuth_hold`` if given, else ``atan2(d_y, d_x)`` (0 at the exact zenith);
      then, with the target in frame-1 coordinates ``d1 = Rx(-π/4)·Rz(-(q1 + π/2))·d_vehicle``, the
      boresight before joint 2 is ``(-sin θ sin q2, sin θ cos q2, cos θ)`` with ``θ = q3 - π/4``, so
      ``θ = atan2(hypot(d1_x, d1_y), d1_z)`` (the sin θ > 0 branch, the one that contains the
      q2 = 0 solution for el > 45°) and ``q2 = atan2(-d1_x, d1_y)``.

    θ is the angle between the target and the joint-2 axis (45° up, at azimuth q1); it is singular at
    θ = 0. In the keyhole θ is at least ``keyhole_elevation - π/4`` (35° by default) for any
    ``azimuth_hold``, which is why ``keyhole_elevation`` must exceed π/4.

    Parameters
    ----------
    direction : array_like, shape (..., 3)
        Target direction in world coordinates (normalised here; must be non-zero).
    vehicle_rpy : array_like, shape (..., 3)
        Vehicle (roll, pitch, yaw) [rad].
    dh : DHParams, optional
        Must have the paper's Tab. 2 twists and offsets (lengths do not matter for directions).
    keyhole_elevation : float
        Elevation [rad] in (π/4, π/2] from which the keyhole branch is used.
    azimuth_hold : array_like, optional
        Azimuth [rad] to keep in the keyhole (e.g. the previous one); broadcast with the batch.

    Returns
    -------
    ndarray, shape (..., 3)
        (q1, q2, q3) wrapped to (-π, π].
    """
    dh = _PAPER if dh is None else dh
    if not (np.allclose(dh.alpha, _PAPER.alpha, rtol=0, atol=1e-12)
            and np.allclose(dh.offset, _PAPER.offset, rtol=0, atol=1e-12)):
        raise ParameterError("dh: ikine's closed form needs the paper's Tab. 2 alpha and offset")
    if not (math.isfinite(keyhole_elevation) and np.pi / 4 < keyhole_elevation <= np.pi / 2):
        raise ParameterError(f"keyhole_elevation: must be in (pi/4, pi/2] rad, got {keyhole_elevation!r}")
    d_world = _nonzero_unit(direction, "direction")
    Rw = rpy_matrix(_finite(vehicle_rpy, "vehicle_rpy", 3))
    d = (np.swapaxes(Rw, -1, -2) @ d_world[..., None])[..., 0]  # world -> vehicle
    dx, dy, dz = d[..., 0], d[..., 1], d[..., 2]
    az = np.arctan2(dy, dx)
    el = np.arctan2(dz, np.hypot(dx, dy))

    q1k = az if azimuth_hold is None else np.broadcast_to(_finite(azimuth_hold, "azimuth_hold"), az.shape)
    # Rz(-(q1 + π/2)) then Rx(-π/4), written out on the components.
    c, s = np.cos(q1k + np.pi / 2), np.sin(q1k + np.pi / 2)
    u, v = c * dx + s * dy, -s * dx + c * dy
    ca = math.cos(np.pi / 4)
    x1, y1, z1 = u, ca * v + ca * dz, -ca * v + ca * dz
    q2k = np.arctan2(-x1, y1)
    q3k = np.arctan2(np.hypot(x1, y1), z1) + np.pi / 4

    keyhole = el >= keyhole_elevation
    q = np.stack([np.where(keyhole, q1k, az), np.where(keyhole, q2k, 0.0),
                  np.where(keyhole, q3k, el)], axis=-1)
    return wrap_angle(q)
