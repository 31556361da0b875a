"""The transmission of an axis: a compliant belt or gear with backlash, and structural modes.

Without it the axis is one rigid body (:mod:`workbench.models.plant.siso`). With an
``[antenna.transmission]`` section (issue #14, item 2) each axis is a chain of masses, every angle
referred to the load side (a motor angle is the motor shaft's divided by the gear ratio):

    J_m·θ̈_m = τ − τ_s − c_m·α                                   motor side
    J_h·θ̈_l = τ_s − Σ τ_i − b·θ̇_l − T·f(θ̇_l) + τ_imb − J_h·α     load hub (friction, encoders)
    J_i·θ̈_i = τ_i − J_i·α                                        structural mode i (≤ 2)
    τ_i     = k_i·(θ_l − θ_i) + c_i·(θ̇_l − θ̇_i),   k_i = J_i·ω_i²,   c_i = 2·ζ_i·J_i·ω_i

``τ`` is the torque of the ideal source or of the drive (:mod:`workbench.models.plant.drive`, which
then reads the motor side's angle and rate), ``α`` the base's angular acceleration about the joint
axis, ``c_m`` the motor side's base reaction (``N·J_rotor`` with a drive, else ``J_m``: a motor
side turning with the axis). The load inertia ``J`` of ``[antenna]`` is split between the hub and
the modes: ``J_i = μ_i·J``, ``J_h = (1 − Σμ_i)·J``; so the rigid-body inertia ``J_m + J`` is
unchanged and a mode's ``ω_i`` is its frequency with the hub held.

The shaft torque with the deflection ``δ = θ_m − θ_l`` and the backlash half-width ``β``:

- no backlash (``β = 0``): a bilateral spring-damper, ``τ_s = k·δ + c·δ̇``;
- backlash: a dead zone whose flanks push and never pull. On the positive flank
  ``p = δ − β``, ``τ_s = max(0, k·p + c·ṗ)`` while ``p > 0``; on the negative one the mirror
  image; in the gap ``τ_s = 0``. The contact state ``s ∈ {−1, 0, +1}`` is carried: contact on the
  positive flank holds while ``g₊ = min(p, k·p + c·ṗ) > 0`` and begins when ``g₊`` turns positive
  (at ``p = 0`` the impact's ``c·ṗ`` acts at once; the torque falls continuously to zero when the
  flanks part, where a plain dead zone with damping would pull).

Integration: classical RK4 over the plant step with the mode (contact state, the load's sliding
direction or stuck) frozen, as :func:`workbench.models.plant.siso.step_axis` does for the rigid
axis. With the stick-slip law the frozen mode is an affine ODE (the friction the constant
``s·T_c``), on which RK4's step of length ``x`` is exactly the quartic Taylor polynomial
``y + x·d₁ + x²·d₂/2 + x³·d₃/6 + x⁴·d₄/24`` (``d₁ = ẏ``, ``d_{j+1} = A·d_j``): the step is
taken in that form, and any sub-step of it costs a polynomial evaluation. The events that change
the mode are checked at the step's end and located inside it, on the RK4 step length (with the
stick-slip law by Newton on the event function's quartic, kept in the bracket; with the other laws,
whose modes are not affine, Illinois regula falsi on RK4 sub-steps as the stick-slip events of
``siso``), to :data:`LOCATE_TOLERANCE` of the step: a flank meeting or
leaving contact (``g₊``, ``g₋`` crossing zero), the load's rate reaching zero (it then sticks while
the net torque on it stays within ``T_s``, or reverses), a stuck load breaking away
(``|net torque| = T_s``). The step is split there and goes on in the new mode, up to
:data:`MAX_SEGMENTS` segments per step. So a contact starts and ends at its located instant and
nothing chatters at the flanks. An event pair inside one step (a contact, or a passage through the
whole gap, shorter than a step) is seen only through its net effect at the step's end.

The packed table is ``(3, N_TRANS)`` (:func:`pack_transmission`), the state ``(3, N_TSTATE)``
(:func:`init_state`); the loop calls :func:`transmission_step` only when a transmission is
configured.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: the one cache mechanism)
from workbench.models.plant.friction import STICK_SLIP, has_stiction, kinetic_friction

# Columns of the packed per-axis table.
(T_ON, T_IJM, T_JMA, T_IJH, T_JH, T_K, T_C, T_BETA, T_K1, T_C1, T_IJ1, T_ON1, T_K2, T_C2, T_IJ2,
 T_ON2) = range(16)
N_TRANS = 16

# Columns of the per-axis state (the load hub's angle and rate are the plant's x).
S_QM, S_WM, S_Q1, S_W1, S_Q2, S_W2, S_CONTACT = range(7)
N_TSTATE = 7

MAX_SEGMENTS = 16
"""Most mode changes located in one plant step; the rest of the step then runs unchecked."""

MAX_MODES = 2

_ROOT_ITERATIONS = 80
LOCATE_TOLERANCE = 1e-9
"""An event is located to this fraction of the step (the bracket's width)."""

# Event kinds: an event has happened when its function is > 0 (the load's stop: >= 0).
E_ENTER_POS, E_ENTER_NEG, E_LEAVE_POS, E_LEAVE_NEG, E_STOP, E_BREAK = range(6)


def pack_transmission(tr, J, *, drive=None) -> np.ndarray:
    """The ``(3, N_TRANS)`` table of ``tr`` (the ``[antenna.transmission]`` section) for the load
    inertias ``J`` (without the rotor) and the ``[antenna.drive]`` section ``drive`` (or ``None``).

    With a drive the motor side is its rotor, ``N²·J_rotor``, whose base reaction is ``N·J_rotor``;
    without, ``motor_side_inertia_kg_m2``, turning with the axis (base reaction ``J_m``)."""
    J = np.asarray(J, dtype=float)
    if drive is not None:
        n = np.asarray(drive.gear_ratio, dtype=float)
        jr = np.asarray(drive.motor_inertia_kg_m2, dtype=float)
        jm, jma = n * n * jr, n * jr
    else:
        jm = np.asarray(tr.motor_side_inertia_kg_m2, dtype=float)
        jma = jm
    t = np.zeros((3, N_TRANS))
    t[:, T_ON] = 1.0
    t[:, T_IJM] = 1.0 / jm
    t[:, T_JMA] = jma
    t[:, T_K] = tr.stiffness_nm_rad
    t[:, T_C] = tr.damping_nms_rad
    t[:, T_BETA] = 0.5 * np.radians(tr.backlash_deg)
    hub = J.copy()
    for m, mode in enumerate(tr.modes):
        mu = np.asarray(mode.inertia_fraction, dtype=float)
        w = 2.0 * math.pi * np.asarray(mode.frequency_hz, dtype=float)
        zeta = np.asarray(mode.damping_ratio, dtype=float)
        ji = mu * J
        on = mu > 0
        k_col, c_col, ij_col, on_col = (T_K1, T_C1, T_IJ1, T_ON1) if m == 0 else \
            (T_K2, T_C2, T_IJ2, T_ON2)
        t[:, k_col] = np.where(on, ji * w * w, 0.0)
        t[:, c_col] = np.where(on, 2.0 * zeta * ji * w, 0.0)
        t[:, ij_col] = np.where(on, 1.0 / np.where(on, ji, 1.0), 0.0)
        t[:, on_col] = on.astype(float)
        hub = hub - ji
    t[:, T_IJH] = 1.0 / hub
    t[:, T_JH] = hub
    return t


def init_state(table: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The transmission's state at rest at the plant state ``x = [q(3), q̇(3)]``: every mass at
    the load's angle and rate, the flanks at the middle of the gap (contact ``+1`` without
    backlash: the shaft is one bilateral spring)."""
    s = np.zeros((3, N_TSTATE))
    for a in range(3):
        s[a, S_QM] = s[a, S_Q1] = s[a, S_Q2] = x[a]
        s[a, S_WM] = s[a, S_W1] = s[a, S_W2] = x[3 + a]
        s[a, S_CONTACT] = 0.0 if table[a, T_BETA] > 0.0 else 1.0
    return s


def linear_system(table: np.ndarray, a: int, b: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of axis ``a``'s chain in contact (no backlash, no Coulomb friction, viscous
    ``b`` on the hub), state ``[θ_m, θ̇_m, θ_l, θ̇_l, θ_1, θ̇_1, θ_2, θ̇_2]``, input the motor torque:
    what the build's stability check and the design read."""
    t = table[a]
    k, c = t[T_K], t[T_C]
    A = np.zeros((8, 8))
    for j in range(4):
        A[2 * j, 2 * j + 1] = 1.0
    ijm, ijh = t[T_IJM], t[T_IJH]
    A[1, [0, 1, 2, 3]] = [-k * ijm, -c * ijm, k * ijm, c * ijm]
    A[3, [0, 1, 2, 3]] = [k * ijh, c * ijh, -k * ijh, -(c + b) * ijh]
    for j, (kc, cc, ic) in enumerate(((T_K1, T_C1, T_IJ1), (T_K2, T_C2, T_IJ2))):
        r = 4 + 2 * j
        ki, ci, ii = t[kc], t[cc], t[ic]
        A[3, [2, 3, r, r + 1]] += [-ki * ijh, -ci * ijh, ki * ijh, ci * ijh]
        A[r + 1, [2, 3, r, r + 1]] = [ki * ii, ci * ii, -ki * ii, -ci * ii]
    B = np.zeros(8)
    B[1] = ijm
    return A, B


# --------------------------------------------------------------------------------------------
# Compiled step

@nb.njit(cache=True, inline="always")
def _shaft(k, c, beta, contact, d, dd):
    """The shaft torque in the contact state ``contact`` (±1 a flank, 0 the gap)."""
    if contact > 0.0:
        return k * (d - beta) + c * dd
    if contact < 0.0:
        return k * (d + beta) + c * dd
    return 0.0


@nb.njit(cache=True, inline="always")
def _mode_torque(t, a, col, ql, wl, qi, wi):
    return t[a, col] * (ql - qi) + t[a, col + 1] * (wl - wi)


@nb.njit(cache=True, inline="always")
def _hub_load(t, a, y, contact):
    """The torque on the hub from the shaft and the modes (no friction, no external torque)."""
    ts = _shaft(t[a, T_K], t[a, T_C], t[a, T_BETA], contact, y[0] - y[2], y[1] - y[3])
    return (ts - _mode_torque(t, a, T_K1, y[2], y[3], y[4], y[5])
            - _mode_torque(t, a, T_K2, y[2], y[3], y[6], y[7]))


@nb.njit(cache=True, inline="always")
def _accel(t, a, law, fr, m, u, y, modes):
    """Accelerations (motor, hub, mode 1, mode 2) in the mode ``m = (contact, sf, stuck)``;
    ``fr = (b, T_c, T_s, width)``, ``u = (motor torque, hub torque, α)`` (base reactions in);
    ``modes``: whether the axis has structural modes (else their states stand still)."""
    contact, sf, stuck = m
    ts = _shaft(t[a, T_K], t[a, T_C], t[a, T_BETA], contact, y[0] - y[2], y[1] - y[3])
    t1, t2, a1, a2 = 0.0, 0.0, 0.0, 0.0
    if modes:
        t1 = _mode_torque(t, a, T_K1, y[2], y[3], y[4], y[5])
        t2 = _mode_torque(t, a, T_K2, y[2], y[3], y[6], y[7])
        a1 = t1 * t[a, T_IJ1] - u[2] * t[a, T_ON1]
        a2 = t2 * t[a, T_IJ2] - u[2] * t[a, T_ON2]
    am = (u[0] - ts) * t[a, T_IJM]
    ah = 0.0
    if stuck == 0.0:
        ah = (ts - t1 - t2 + u[1] - fr[0] * y[3]
              - kinetic_friction(law, y[3], sf, fr[1], fr[2], fr[3])) * t[a, T_IJH]
    return am, ah, a1, a2


@nb.njit(cache=True, inline="always")
def _ahead(y, h, d, modes):
    """``y + h·ẏ`` with ``ẏ`` = (the rates of ``d``'s state, the accelerations ``d[1]``)."""
    v, acc = d
    if not modes:
        return (y[0] + h * v[1], y[1] + h * acc[0], y[2] + h * v[3], y[3] + h * acc[1],
                y[4], y[5], y[6], y[7])
    return (y[0] + h * v[1], y[1] + h * acc[0], y[2] + h * v[3], y[3] + h * acc[1],
            y[4] + h * v[5], y[5] + h * acc[2], y[6] + h * v[7], y[7] + h * acc[3])


def _rk4_py(t, a, law, fr, m, u, y, h):
    """One classical RK4 step of the chain's state ``y`` (8-tuple) over ``h`` in the mode ``m``."""
    modes = t[a, T_ON1] != 0.0 or t[a, T_ON2] != 0.0
    k1 = _accel(t, a, law, fr, m, u, y, modes)
    y2 = _ahead(y, 0.5 * h, (y, k1), modes)
    k2 = _accel(t, a, law, fr, m, u, y2, modes)
    y3 = _ahead(y, 0.5 * h, (y2, k2), modes)
    k3 = _accel(t, a, law, fr, m, u, y3, modes)
    y4 = _ahead(y, h, (y3, k3), modes)
    k4 = _accel(t, a, law, fr, m, u, y4, modes)
    g = h / 6.0
    q0 = y[0] + g * (y[1] + 2.0 * y2[1] + 2.0 * y3[1] + y4[1])
    w0 = y[1] + g * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
    q1 = y[2] + g * (y[3] + 2.0 * y2[3] + 2.0 * y3[3] + y4[3])
    w1 = y[3] + g * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    if not modes:
        return (q0, w0, q1, w1, y[4], y[5], y[6], y[7])
    return (q0, w0, q1, w1,
            y[4] + g * (y[5] + 2.0 * y2[5] + 2.0 * y3[5] + y4[5]),
            y[5] + g * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            y[6] + g * (y[7] + 2.0 * y2[7] + 2.0 * y3[7] + y4[7]),
            y[7] + g * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]))


_rk4 = nb.njit(cache=True, inline="always")(_rk4_py)
_rk4_rare = nb.njit(cache=True)(_rk4_py)


@nb.njit(cache=True, inline="always")
def _slope(t, a, b, m, v, modes):
    """The accelerations' linear part at the state increment ``v`` (``A·v`` without the inputs,
    the friction's constant and the play's offset)."""
    contact, _, stuck = m
    ts = 0.0
    if contact != 0.0:
        ts = t[a, T_K] * (v[0] - v[2]) + t[a, T_C] * (v[1] - v[3])
    t1, t2, a1, a2 = 0.0, 0.0, 0.0, 0.0
    if modes:
        t1 = _mode_torque(t, a, T_K1, v[2], v[3], v[4], v[5])
        t2 = _mode_torque(t, a, T_K2, v[2], v[3], v[6], v[7])
        a1 = t1 * t[a, T_IJ1]
        a2 = t2 * t[a, T_IJ2]
    ah = 0.0
    if stuck == 0.0:
        ah = (ts - t1 - t2 - b * v[3]) * t[a, T_IJH]
    return -ts * t[a, T_IJM], ah, a1, a2


@nb.njit(cache=True, inline="always")
def _rate(v, acc, modes):
    """``ẏ`` from the state (or increment) ``v`` and its accelerations ``acc``."""
    if not modes:
        return (v[1], acc[0], v[3], acc[1], 0.0, 0.0, 0.0, 0.0)
    return (v[1], acc[0], v[3], acc[1], v[5], acc[2], v[7], acc[3])


@nb.njit(cache=True, inline="always")
def _taylor(t, a, law, fr, m, u, y, modes):
    """The derivatives ``(d₁, d₂, d₃, d₄)`` (``d₁ = ẏ(y)``, ``d_{j+1} = A·d_j``) of the RK4 step
    from ``y`` as a polynomial in its length ``x``, ``y + x·d₁ + x²·d₂/2 + x³·d₃/6 + x⁴·d₄/24``:
    RK4 on an affine ODE is exactly its fourth-order Taylor polynomial. With the stick-slip law
    the mode's dynamics are affine (the friction a constant ``s·T_c``)."""
    d1 = _rate(y, _accel(t, a, law, fr, m, u, y, modes), modes)
    d2 = _rate(d1, _slope(t, a, fr[0], m, d1, modes), modes)
    d3 = _rate(d2, _slope(t, a, fr[0], m, d2, modes), modes)
    return d1, d2, d3, _rate(d3, _slope(t, a, fr[0], m, d3, modes), modes)


@nb.njit(cache=True, inline="always")
def _quartic(g0, g1, g2, g3, g4, x):
    """``g₀ + x·g₁ + x²·g₂/2 + x³·g₃/6 + x⁴·g₄/24``."""
    return g0 + x * (g1 + 0.5 * x * (g2 + (1.0 / 3.0) * x * (g3 + 0.25 * x * g4)))


@nb.njit(cache=True, inline="always")
def _poly(y, c, x, modes):
    """The RK4 step of length ``x`` from ``y`` with the derivatives ``c`` of :func:`_taylor`."""
    d1, d2, d3, d4 = c
    q0, w0 = _quartic(y[0], d1[0], d2[0], d3[0], d4[0], x), \
        _quartic(y[1], d1[1], d2[1], d3[1], d4[1], x)
    q1, w1 = _quartic(y[2], d1[2], d2[2], d3[2], d4[2], x), \
        _quartic(y[3], d1[3], d2[3], d3[3], d4[3], x)
    if not modes:
        return (q0, w0, q1, w1, y[4], y[5], y[6], y[7])
    return (q0, w0, q1, w1, _quartic(y[4], d1[4], d2[4], d3[4], d4[4], x),
            _quartic(y[5], d1[5], d2[5], d3[5], d4[5], x),
            _quartic(y[6], d1[6], d2[6], d3[6], d4[6], x),
            _quartic(y[7], d1[7], d2[7], d3[7], d4[7], x))


@nb.njit(cache=True, inline="always")
def _advance(lin, t, a, law, fr, m, u, y, c, x):
    """The RK4 step of length ``x`` from ``y``: through the Taylor coefficients ``c`` when the
    mode is affine (``lin``), else by its stages."""
    modes = t[a, T_ON1] != 0.0 or t[a, T_ON2] != 0.0
    if lin:
        return _poly(y, c, x, modes)
    return _rk4_rare(t, a, law, fr, m, u, y, x)


@nb.njit(cache=True, inline="always")
def _event(kind, t, a, y, m, u, Ts):
    """The value of event ``kind``'s function at ``y`` (it has happened once > 0; the stop: ≥ 0)."""
    if kind <= E_LEAVE_NEG:
        k, c, beta = t[a, T_K], t[a, T_C], t[a, T_BETA]
        d, dd = y[0] - y[2], y[1] - y[3]
        if kind == E_ENTER_POS or kind == E_LEAVE_POS:
            p = d - beta
            g = min(p, k * p + c * dd)
            return g if kind == E_ENTER_POS else -g
        p = d + beta
        g = min(-p, -(k * p + c * dd))
        return g if kind == E_ENTER_NEG else -g
    if kind == E_STOP:
        return -y[3] * m[1]
    return abs(_hub_load(t, a, y, m[0]) + u[1]) - Ts


@nb.njit(cache=True, inline="always")
def _happened(kind, g):
    return g > 0.0 or (kind == E_STOP and g == 0.0)


@nb.njit(cache=True, inline="always")
def _smooth(f, t, a, y, m, u, Ts):
    """The smooth pieces of the event functions: ``p₊``, ``k·p₊ + c·ṗ₊``, ``−p₋``,
    ``−(k·p₋ + c·ṗ₋)`` (``g₊`` and ``g₋`` are the minima of the pairs), the stop's and the
    breakaway's."""
    if f <= 3:
        k, c, beta = t[a, T_K], t[a, T_C], t[a, T_BETA]
        d, dd = y[0] - y[2], y[1] - y[3]
        p = d - beta if f <= 1 else d + beta
        v = p if f == 0 or f == 2 else k * p + c * dd
        return v if f <= 1 else -v
    return _event(E_STOP if f == 4 else E_BREAK, t, a, y, m, u, Ts)


@nb.njit(cache=True, inline="always")
def _root(f, sign, closed, lin, t, a, law, fr, m, u, y, c, h, g_lo, g_hi):
    """Step length in (0, h] at which ``sign·_smooth(f)`` turns positive (``closed``: reaches
    zero) from ``g_lo ≤ 0`` at 0 to ``g_hi`` at ``h`` (Illinois regula falsi on the RK4 step
    length); the returned end of the bracket is on the side where it has."""
    lo, hi = 0.0, h
    side = 0
    # 1e-12 s at a 1 ms step: an impact's torque jump c·ṗ misplaced by that moves the rates by
    # (c·ṗ/J_m)·1e-12 s, far below RK4's own error
    tol = LOCATE_TOLERANCE * h
    for _ in range(_ROOT_ITERATIONS):
        x = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        if not (lo < x < hi):
            x = 0.5 * (lo + hi)
        g = sign * _smooth(f, t, a, _advance(lin, t, a, law, fr, m, u, y, c, x), m, u, fr[2])
        if g > 0.0 or (closed and g == 0.0):
            hi, g_hi = x, g
            if side == 1:
                g_lo *= 0.5
            side = 1
        else:
            lo, g_lo = x, g
            if side == -1:
                g_hi *= 0.5
            side = -1
        if hi - lo <= tol:
            break
    return hi


@nb.njit(cache=True, inline="always")
def _dsmooth(f, t, a, dy, m):
    """The linear part of :func:`_smooth` ``f`` (``f ≤ 4``: those affine in the state) at the
    increment ``dy``."""
    if f <= 3:
        dp = dy[0] - dy[2]
        v = dp if f == 0 or f == 2 else t[a, T_K] * dp + t[a, T_C] * (dy[1] - dy[3])
        return v if f <= 1 else -v
    return -dy[3] * m[1]


@nb.njit(cache=True, inline="always")
def _newton(f, sign, closed, t, a, m, u, Ts, y, c, h, g_lo, g_hi):
    """:func:`_root` for an affine mode (the RK4 step a quartic in its length, :func:`_taylor`)
    and a piece linear in the state (``f ≤ 4``): Newton steps from the secant, kept inside the
    bracket (else bisection), the bracket closed across the root once a step is below the
    tolerance. The same answer: the bracket's end on the side where it has happened, its width at
    most the tolerance."""
    # the piece along the step: sign·(γ₀ + x·γ₁ + x²·γ₂/2 + x³·γ₃/6 + x⁴·γ₄/24)
    d1, d2, d3, d4 = c
    g0 = sign * _smooth(f, t, a, y, m, u, Ts)  # the same linear pieces as _smooth's, at d_j
    g1, g2 = sign * _dsmooth(f, t, a, d1, m), sign * _dsmooth(f, t, a, d2, m)
    g3, g4 = sign * _dsmooth(f, t, a, d3, m), sign * _dsmooth(f, t, a, d4, m)
    lo, hi = 0.0, h
    tol = LOCATE_TOLERANCE * h
    x = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
    if not (lo < x < hi):
        x = 0.5 * (lo + hi)
    for _ in range(_ROOT_ITERATIONS):
        g = _quartic(g0, g1, g2, g3, g4, x)
        happened = g > 0.0 or (closed and g == 0.0)
        if happened:
            hi = x
        else:
            lo = x
        if hi - lo <= tol:
            break
        xn = x - g / (g1 + x * (g2 + 0.5 * x * (g3 + (1.0 / 3.0) * x * g4)))
        if abs(xn - x) < 0.5 * tol:  # converged: the next point just across the root
            xn = x - 0.5 * tol if happened else x + 0.5 * tol
        if not (lo < xn < hi):
            xn = 0.5 * (lo + hi)
        x = xn
    return hi


@nb.njit(cache=True, inline="always")
def _locate(kind, lin, t, a, law, fr, m, u, y, c, h, y_end):
    """Step length in (0, h] at which event ``kind`` happens from ``y`` (``y_end``: the state after
    ``h``), on the side where it has. A flank's ``g = min(p, k·p + c·ṗ)`` is located through its
    smooth pieces (a root finder converges slowly across the kink of the minimum): contact begins
    at the later of their upward crossings, ends at the earlier of their downward ones."""
    Ts = fr[2]
    if kind >= E_STOP:
        f = 4 if kind == E_STOP else 5
        if lin and f == 4:
            return _newton(f, 1.0, True, t, a, m, u, Ts, y, c, h,
                           _smooth(f, t, a, y, m, u, Ts), _smooth(f, t, a, y_end, m, u, Ts))
        return _root(f, 1.0, kind == E_STOP, lin, t, a, law, fr, m, u, y, c, h,
                     _smooth(f, t, a, y, m, u, Ts), _smooth(f, t, a, y_end, m, u, Ts))
    f0 = 0 if kind == E_ENTER_POS or kind == E_LEAVE_POS else 2
    entering = kind <= E_ENTER_NEG
    sign = 1.0 if entering else -1.0
    x = 0.0 if entering else h
    found = False
    # entering: p (the flanks meet) usually crosses last; leaving: k·p + c·ṗ (the torque)
    # usually first. That piece first: the other's root is needed only if it is later (entering)
    # or earlier (leaving) than the first's.
    for f in ((f0, f0 + 1) if entering else (f0 + 1, f0)):
        g0 = sign * _smooth(f, t, a, y, m, u, Ts)
        g1 = sign * _smooth(f, t, a, y_end, m, u, Ts)
        if g1 > 0.0 and g0 <= 0.0:  # this piece crosses in the step
            if found:
                gx = sign * _smooth(f, t, a, _advance(lin, t, a, law, fr, m, u, y, c, x), m, u, Ts)
                if (gx > 0.0) == entering:  # it crossed before x (entering), after x (leaving)
                    continue
            if lin:
                r = _newton(f, sign, False, t, a, m, u, Ts, y, c, h, g0, g1)
            else:
                r = _root(f, sign, False, lin, t, a, law, fr, m, u, y, c, h, g0, g1)
            x = max(x, r) if entering else min(x, r)
            found = True
    return x if x > 0.0 else h


@nb.njit(cache=True, inline="always")
def _kinds(t, a, stiction, contact, stuck):
    """The (up to two) contact events to watch and the friction event, ``-1``: none."""
    e1, e2, e3 = -1, -1, -1
    if t[a, T_BETA] > 0.0:
        if contact == 0.0:
            e1, e2 = E_ENTER_POS, E_ENTER_NEG
        elif contact > 0.0:
            e1 = E_LEAVE_POS
        else:
            e1 = E_LEAVE_NEG
    if stiction:
        e3 = E_BREAK if stuck != 0.0 else E_STOP
    return e1, e2, e3


@nb.njit(cache=True, inline="always")
def _friction_mode(t, a, y, contact, ul, Ts, stiction):
    """``(sf, stuck)`` of the hub at ``y``: stuck at rest while the net torque is within
    ``T_s``, else sliding the way it moves (or is pushed)."""
    w = y[3]
    if w > 0.0:
        return 1.0, 0.0
    if w < 0.0:
        return -1.0, 0.0
    if not stiction:
        return 1.0, 0.0
    f = _hub_load(t, a, y, contact) + ul
    if abs(f) <= Ts:
        return 1.0, 1.0
    return (1.0 if f > 0.0 else -1.0), 0.0


@nb.njit(cache=True)  # not inlined: its located events inlined into the loop's every axis
def _segmented(t, a, law, fr, contact, sf, stuck, u, y, h, y1, c):  # took 15 min to compile
    """The step from ``y`` split at its located events (``y1``: the unsplit step's end); returns
    ``(y(h), contact)``."""
    stiction = has_stiction(law)
    lin = law == STICK_SLIP
    modes = t[a, T_ON1] != 0.0 or t[a, T_ON2] != 0.0
    rest = h
    for seg in range(MAX_SEGMENTS):
        m = (contact, sf, stuck)
        if lin and seg > 0:
            c = _taylor(t, a, law, fr, m, u, y, modes)
            y1 = _poly(y, c, rest, modes)
        elif seg > 0:
            y1 = _rk4_rare(t, a, law, fr, m, u, y, rest)
        e1, e2, e3 = _kinds(t, a, stiction, contact, stuck)
        first, x_first = -1, rest
        for kind in (e1, e2, e3):
            if kind < 0:
                continue
            g = _event(kind, t, a, y1, m, u, fr[2])
            if _happened(kind, g):
                x = _locate(kind, lin, t, a, law, fr, m, u, y, c, rest, y1)
                if first < 0 or x < x_first:
                    first, x_first = kind, x
        if first < 0:
            return y1, contact
        y = _advance(lin, t, a, law, fr, m, u, y, c, x_first)
        rest -= x_first
        if first == E_ENTER_POS:
            contact = 1.0
        elif first == E_ENTER_NEG:
            contact = -1.0
        elif first == E_LEAVE_POS or first == E_LEAVE_NEG:
            contact = 0.0
        elif first == E_STOP:  # the hub stops exactly: it sticks or reverses
            y = (y[0], y[1], y[2], 0.0, y[4], y[5], y[6], y[7])
            sf, stuck = _friction_mode(t, a, y, contact, u[1], fr[2], stiction)
        else:  # breakaway: the hub starts to slide the way the net torque pushes it
            stuck = 0.0
            sf = 1.0 if _hub_load(t, a, y, contact) + u[1] > 0.0 else -1.0
        if first <= E_LEAVE_NEG and stuck != 0.0:
            # an impact on a stuck hub: the torque on it jumps; it sticks or slides from here
            sf, stuck = _friction_mode(t, a, y, contact, u[1], fr[2], stiction)
        if rest <= 0.0:
            return y, contact
    y = _rk4_rare(t, a, law, fr, (contact, sf, stuck), u, y, rest)
    return y, contact


@nb.njit(cache=True, inline="always")
def shaft_torque(t, a, s, x):
    """The shaft torque of axis ``a`` at the state (``s`` the transmission's, ``x`` the plant's)."""
    return _shaft(t[a, T_K], t[a, T_C], t[a, T_BETA], s[a, S_CONTACT], s[a, S_QM] - x[a],
                  s[a, S_WM] - x[3 + a])


@nb.njit(cache=True, inline="always")
def transmission_step(t, a, s, x, law, b, Tc, Ts, width, tau, alpha, t_ext, h):
    """Advance axis ``a``'s chain by one step ``h``: ``tau`` the motor torque, ``alpha`` the base's
    angular acceleration about the joint, ``t_ext`` further torque on the hub (imbalance);
    friction ``law`` with ``b, Tc, Ts, width`` on the hub. Updates ``s[a]`` and ``x[a], x[3+a]``
    (the hub's angle and rate) in place."""
    u = (tau - t[a, T_JMA] * alpha, t_ext - t[a, T_JH] * alpha, alpha)
    fr = (b, Tc, Ts, width)
    y = (s[a, S_QM], s[a, S_WM], x[a], x[3 + a], s[a, S_Q1], s[a, S_W1], s[a, S_Q2], s[a, S_W2])
    contact = s[a, S_CONTACT]
    stiction = has_stiction(law)
    sf, stuck = _friction_mode(t, a, y, contact, u[1], Ts, stiction)
    m = (contact, sf, stuck)
    modes = t[a, T_ON1] != 0.0 or t[a, T_ON2] != 0.0
    if law == STICK_SLIP:
        c = _taylor(t, a, law, fr, m, u, y, modes)
        y1 = _poly(y, c, h, modes)
    else:
        z = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        c = (z, z, z, z)
        y1 = _rk4(t, a, law, fr, m, u, y, h)
    e1, e2, e3 = _kinds(t, a, stiction, contact, stuck)
    hit = ((e1 >= 0 and _happened(e1, _event(e1, t, a, y1, m, u, Ts)))
           or (e2 >= 0 and _happened(e2, _event(e2, t, a, y1, m, u, Ts)))
           or (e3 >= 0 and _happened(e3, _event(e3, t, a, y1, m, u, Ts))))
    if hit:
        y1, contact = _segmented(t, a, law, fr, contact, sf, stuck, u, y, h, y1, c)
        s[a, S_CONTACT] = contact
    s[a, S_QM], s[a, S_WM] = y1[0], y1[1]
    x[a], x[3 + a] = y1[2], y1[3]
    s[a, S_Q1], s[a, S_W1], s[a, S_Q2], s[a, S_W2] = y1[4], y1[5], y1[6], y1[7]
