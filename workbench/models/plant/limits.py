"""End stops of the rigid axis: a stiff spring-damper that pushes and never pulls, its contacts
located inside the step (issue #14, item 4; the rate and acceleration limits and the cable wrap
are the tracker's, :mod:`workbench.trackers.ik`).

Per axis with ``[antenna.limits.<axis>] stop_deg = [lower, upper]``::

    J·q̈ + b·q̇ + T·f(q̇) = τ + τ_stop
    τ_stop = −(k·p + c·q̇)   while in contact,   p = q − upper  (or q − lower)

``k = stop_stiffness_nm_rad``, ``c = 2·ζ·√(k·J)`` with ``ζ = stop_damping_ratio`` and ``J`` the
axis inertia of the plant. The contact state ``s ∈ {−1, 0, +1}`` (lower stop, free, upper stop)
is carried from step to step, as the backlash's flanks of
:mod:`workbench.models.plant.transmission`: contact with the upper stop begins when
``g₊ = min(p, k·p + c·q̇)`` turns positive (at ``p = 0`` the impact's ``c·q̇`` acts at once) and
ends when it turns negative (the torque has fallen continuously to zero: the bumper does not
pull the axis back). The lower stop is the mirror image.

Integration: classical RK4 over the plant step with the mode frozen (contact state, sliding
direction or stuck), as :func:`workbench.models.plant.siso.step_axis`. Away from the stops the
step *is* ``step_axis`` (bit for bit). When a step ends beyond a stop, or starts in contact, its
events are checked at its end and located inside it (Illinois regula falsi on the RK4 step
length, to :data:`LOCATE_TOLERANCE` of the step): a stop met or left (``g₊``, ``g₋`` crossing
zero, located through their two smooth pieces), and with a stiction law the rate reaching zero
(the axis then sticks while ``|τ + τ_stop| ≤ T_s``, or reverses). The step is split at the
earliest and goes on in the new mode, up to :data:`MAX_SEGMENTS` segments. A stuck axis cannot
break away inside a step: its torque is held and its stop torque does not change at rest.

The packed table is ``(3, N_LIMITS)`` (:func:`pack_limits`); the loop keeps the contact states.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: the one cache mechanism)
from workbench.models.plant.friction import has_stiction, kinetic_friction
from workbench.models.plant.siso import step_axis

# Columns of the packed per-axis table.
L_STOP, L_LO, L_HI, L_K, L_C = range(5)
N_LIMITS = 5

MAX_SEGMENTS = 16
"""Most mode changes located in one plant step; the rest of the step then runs unchecked."""

_ROOT_ITERATIONS = 80
LOCATE_TOLERANCE = 1e-9
"""An event is located to this fraction of the step (the bracket's width)."""

# Event kinds: an event has happened when its function is > 0 (the stop of the rate: >= 0).
E_ENTER_HI, E_ENTER_LO, E_LEAVE_HI, E_LEAVE_LO, E_REST = range(5)


def pack_limits(limits, J) -> np.ndarray:
    """The ``(3, N_LIMITS)`` table of the ``[antenna.limits]`` section ``limits`` for the plant's
    axis inertias ``J`` (the damping is ``2·ζ·√(k·J)``); zeros on an axis without stops."""
    J = np.asarray(J, dtype=float)
    t = np.zeros((3, N_LIMITS))
    if limits is None:
        return t
    for a, lim in enumerate(limits.axes()):
        if lim is None or lim.stop_deg is None:
            continue
        k = float(lim.stop_stiffness_nm_rad)
        t[a, L_STOP] = 1.0
        t[a, L_LO], t[a, L_HI] = math.radians(lim.stop_deg[0]), math.radians(lim.stop_deg[1])
        t[a, L_K] = k
        t[a, L_C] = 2.0 * lim.stop_damping_ratio * math.sqrt(k * J[a])
    return t


def init_contact(table: np.ndarray, q) -> np.ndarray:
    """The contact states at the start angles ``q`` (at rest): ``+1`` beyond the upper stop,
    ``−1`` below the lower one, else 0."""
    s = np.zeros(3)
    for a in range(3):
        if table[a, L_STOP] != 0.0:
            s[a] = 1.0 if q[a] > table[a, L_HI] else (-1.0 if q[a] < table[a, L_LO] else 0.0)
    return s


# --------------------------------------------------------------------------------------------
# Compiled step

@nb.njit(cache=True, inline="always")
def _stop_torque(lim, a, contact, q, v):
    """The stop's torque on the axis in the contact state ``contact``."""
    if contact > 0.0:
        return -(lim[a, L_K] * (q - lim[a, L_HI]) + lim[a, L_C] * v)
    if contact < 0.0:
        return -(lim[a, L_K] * (q - lim[a, L_LO]) + lim[a, L_C] * v)
    return 0.0


@nb.njit(cache=True, inline="always")
def stop_torque(lim, a, contact, q, v):
    """The stop torque of axis ``a`` at its state (zero off the stops): for the log."""
    return _stop_torque(lim, a, contact, q, v)


@nb.njit(cache=True, inline="always")
def _acc(lim, a, law, fr, m, u, q, v):
    """The acceleration in the mode ``m = (contact, sf, stuck)``; ``fr = (b, T_c, T_s, width,
    1/J)``."""
    contact, sf, stuck = m
    if stuck != 0.0:
        return 0.0
    return (u + _stop_torque(lim, a, contact, q, v) - fr[0] * v
            - kinetic_friction(law, v, sf, fr[1], fr[2], fr[3])) * fr[4]


@nb.njit(cache=True)
def _rk4(lim, a, law, fr, m, u, q, v, h):
    """One classical RK4 step of ``(q, v)`` over ``h`` in the mode ``m`` (the stages of
    :func:`workbench.models.plant.siso.step_axis`)."""
    k1 = _acc(lim, a, law, fr, m, u, q, v)
    v2 = v + 0.5 * h * k1
    k2 = _acc(lim, a, law, fr, m, u, q + 0.5 * h * v, v2)
    v3 = v + 0.5 * h * k2
    k3 = _acc(lim, a, law, fr, m, u, q + 0.5 * h * v2, v3)
    v4 = v + h * k3
    k4 = _acc(lim, a, law, fr, m, u, q + h * v3, v4)
    return (q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4),
            v + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4))


@nb.njit(cache=True)
def _smooth(f, lim, a, q, v, sf):
    """The smooth pieces of the event functions: ``p₊``, ``k·p₊ + c·q̇``, ``−p₋``,
    ``−(k·p₋ + c·q̇)`` (``g₊`` and ``g₋`` are the minima of the pairs), and the rate's ``−q̇·s``."""
    if f == 4:
        return -v * sf
    k, c = lim[a, L_K], lim[a, L_C]
    p = q - lim[a, L_HI] if f <= 1 else q - lim[a, L_LO]
    g = p if f == 0 or f == 2 else k * p + c * v
    return g if f <= 1 else -g


@nb.njit(cache=True)
def _event(kind, lim, a, q, v, sf):
    """The value of event ``kind``'s function (it has happened once > 0; the rest: >= 0)."""
    if kind == E_REST:
        return _smooth(4, lim, a, q, v, sf)
    if kind == E_ENTER_HI or kind == E_LEAVE_HI:
        g = min(_smooth(0, lim, a, q, v, sf), _smooth(1, lim, a, q, v, sf))
    else:
        g = min(_smooth(2, lim, a, q, v, sf), _smooth(3, lim, a, q, v, sf))
    return g if kind <= E_ENTER_LO else -g


@nb.njit(cache=True)
def _root(f, sign, closed, lim, a, law, fr, m, u, q, v, h, g_lo, g_hi):
    """Step length in (0, h] at which ``sign·_smooth(f)`` turns positive (``closed``: reaches
    zero) from ``g_lo ≤ 0`` at 0 to ``g_hi`` at ``h``; the returned end of the bracket is on the
    side where it has (Illinois regula falsi on the RK4 step length)."""
    lo, hi = 0.0, h
    side = 0
    tol = LOCATE_TOLERANCE * h
    sf = m[1]
    for _ in range(_ROOT_ITERATIONS):
        x = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        if not (lo < x < hi):
            x = 0.5 * (lo + hi)
        qx, vx = _rk4(lim, a, law, fr, m, u, q, v, x)
        g = sign * _smooth(f, lim, a, qx, vx, sf)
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


@nb.njit(cache=True)
def _locate(kind, lim, a, law, fr, m, u, q, v, h, q1, v1):
    """Step length in (0, h] at which event ``kind`` happens from ``(q, v)`` (``(q1, v1)``: the
    state after ``h``). A stop's ``g = min(p, k·p + c·q̇)`` is located through its smooth pieces:
    contact begins at the later of their upward crossings, ends at the earlier of their downward
    ones."""
    sf = m[1]
    if kind == E_REST:
        return _root(4, 1.0, True, lim, a, law, fr, m, u, q, v, h,
                     _smooth(4, lim, a, q, v, sf), _smooth(4, lim, a, q1, v1, sf))
    f0 = 0 if kind == E_ENTER_HI or kind == E_LEAVE_HI else 2
    entering = kind <= E_ENTER_LO
    sign = 1.0 if entering else -1.0
    x = 0.0 if entering else h
    for f in (f0, f0 + 1):
        g0 = sign * _smooth(f, lim, a, q, v, sf)
        g1 = sign * _smooth(f, lim, a, q1, v1, sf)
        if g1 > 0.0 and g0 <= 0.0:  # this piece crosses in the step
            r = _root(f, sign, False, lim, a, law, fr, m, u, q, v, h, g0, g1)
            x = max(x, r) if entering else min(x, r)
    return x if x > 0.0 else h


@nb.njit(cache=True)
def _friction_mode(lim, a, contact, q, v, u, Ts, stiction):
    """``(sf, stuck)`` at ``(q, v)``: stuck at rest while the net torque is within ``T_s``, else
    sliding the way it moves (or is pushed)."""
    if v > 0.0:
        return 1.0, 0.0
    if v < 0.0:
        return -1.0, 0.0
    f = u + _stop_torque(lim, a, contact, q, 0.0)
    if not stiction:
        return (1.0 if f >= 0.0 else -1.0), 0.0
    if abs(f) <= Ts:
        return 1.0, 1.0
    return (1.0 if f > 0.0 else -1.0), 0.0


@nb.njit(cache=True)
def _segmented(lim, a, law, u, J, b, Tc, Ts, w, h, q, v, contact):
    """The step from ``(q, v)`` in the contact state ``contact``, split at its located events;
    returns ``(q, v, contact)`` at its end."""
    stiction = has_stiction(law)
    fr = (b, Tc, Ts, w, 1.0 / J)
    sf, stuck = _friction_mode(lim, a, contact, q, v, u, Ts, stiction)
    rest = h
    for _ in range(MAX_SEGMENTS):
        if stuck != 0.0:  # held torque, no motion: nothing changes for the rest of the step
            return q, 0.0, contact
        m = (contact, sf, stuck)
        q1, v1 = _rk4(lim, a, law, fr, m, u, q, v, rest)
        first, x_first = -1, rest
        for kind in (E_ENTER_HI, E_ENTER_LO, E_LEAVE_HI, E_LEAVE_LO, E_REST):
            if contact == 0.0 and (kind == E_LEAVE_HI or kind == E_LEAVE_LO):
                continue
            if contact > 0.0 and kind != E_LEAVE_HI and kind != E_REST:
                continue
            if contact < 0.0 and kind != E_LEAVE_LO and kind != E_REST:
                continue
            if kind == E_REST and not stiction:
                continue
            g = _event(kind, lim, a, q1, v1, sf)
            if g > 0.0 or (kind == E_REST and g == 0.0):
                x = _locate(kind, lim, a, law, fr, m, u, q, v, rest, q1, v1)
                if first < 0 or x < x_first:
                    first, x_first = kind, x
        if first < 0:
            return q1, v1, contact
        q, v = _rk4(lim, a, law, fr, m, u, q, v, x_first)
        rest -= x_first
        if first == E_ENTER_HI:
            contact = 1.0
        elif first == E_ENTER_LO:
            contact = -1.0
        elif first == E_LEAVE_HI or first == E_LEAVE_LO:
            contact = 0.0
        else:  # the rate reaches zero exactly: it sticks or reverses
            v = 0.0
            sf, stuck = _friction_mode(lim, a, contact, q, v, u, Ts, stiction)
        if rest <= 0.0:
            return q, (0.0 if stuck != 0.0 else v), contact
    q, v = _rk4(lim, a, law, fr, (contact, sf, stuck), u, q, v, rest)
    return q, v, contact


@nb.njit(cache=True, inline="always")
def stop_step(lim, a, law, q, v, contact, u, J, b, Tc, Ts, w, h):
    """Advance axis ``a`` with end stops by one step ``h`` under the net torque ``u``; returns
    ``(q, v, contact)``. Off the stops (free at the start, within them at the end) it is
    :func:`~workbench.models.plant.siso.step_axis`, bit for bit."""
    if contact == 0.0:
        q1, v1 = step_axis(law, q, v, u, J, b, Tc, Ts, w, h)
        if lim[a, L_LO] <= q1 <= lim[a, L_HI]:
            return q1, v1, 0.0
    return _segmented(lim, a, law, u, J, b, Tc, Ts, w, h, q, v, contact)
