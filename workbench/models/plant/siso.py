"""The fast 3×SISO axis model of the paper (eq. 2), integrated with fixed-step RK4.

Per axis ``i`` (azimuth, cross-level, elevation)::

    J_i q̈_i + b_i q̇_i + T_i·f(q̇_i) = sat(τ_i) − J_i·α_i

``f`` is one of the laws of :mod:`workbench.models.plant.friction`, ``sat`` the axis torque limit and ``α_i``
the optional base (vehicle) angular acceleration along the axis (base-motion coupling). The input
torque is held constant over each step (zero-order hold, as a controller output or MuJoCo's
``ctrl``); RK4 is the paper's ode4.

For the stiction laws the sliding direction is frozen for a sliding segment; when a step would carry
the velocity through zero, the crossing instant is located inside the step (Illinois regula falsi
on the RK4 step length), the axis stops exactly, and it either sticks (``|net torque| ≤ T_s``) or
slides on in the other direction for the rest of the step. So a stuck axis is exactly at rest and
nothing chatters around ``q̇ = 0``.

Everything per time step runs in numba-compiled kernels (``nopython``, ``cache=True``);
:func:`step_axis` is the single-axis step that the closed-loop runner will call from its own
compiled loop.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.errors import ParameterError
from workbench.models.plant.friction import (
    DEFAULT_LAW,
    DEFAULT_WIDTH,
    STICK_SLIP,
    STRIBECK,
    TANH,
    has_stiction,
    kinetic_friction,
    law_code,
)

# Column layout of the packed per-axis parameter array ``params[..., axis, :]``.
P_J, P_B, P_TC, P_TS, P_WIDTH, P_TMAX = range(6)
N_PARAMS = 6

_ROOT_ITERATIONS = 60


@nb.njit(cache=True, inline="always")
def _accel(law, v, s, u, iJ, b, Tc, Ts, w):
    # iJ = 1/J: a division would sit on the latency chain of every RK4 stage.
    return (u - b * v - kinetic_friction(law, v, s, Tc, Ts, w)) * iJ


def _rk4_py(law, q, v, s, u, iJ, b, Tc, Ts, w, h):
    """One classical RK4 step of (q, v) with the sliding direction ``s`` frozen."""
    k1 = _accel(law, v, s, u, iJ, b, Tc, Ts, w)
    v2 = v + 0.5 * h * k1
    k2 = _accel(law, v2, s, u, iJ, b, Tc, Ts, w)
    v3 = v + 0.5 * h * k2
    k3 = _accel(law, v3, s, u, iJ, b, Tc, Ts, w)
    v4 = v + h * k3
    k4 = _accel(law, v4, s, u, iJ, b, Tc, Ts, w)
    q_new = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
    v_new = v + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return q_new, v_new


# The common path inlines the step; the rare ones (a located stop, a restart, the root search)
# call a separately compiled copy, which keeps the first-call compile time down.
_rk4 = nb.njit(cache=True, inline="always")(_rk4_py)
_rk4_rare = nb.njit(cache=True)(_rk4_py)


@nb.njit(cache=True)
def _zero_crossing(law, q, v, s, u, iJ, b, Tc, Ts, w, h, v_end):
    """Step length in (0, h] at which the RK4 velocity reaches zero (Illinois regula falsi).

    ``v`` has the sign ``s`` and ``v_end`` (the velocity after the full step) does not.
    """
    lo, g_lo = 0.0, v
    hi, g_hi = h, v_end
    side = 0
    tol = 1e-15 * h
    x = hi
    for _ in range(_ROOT_ITERATIONS):
        x = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        _, g = _rk4_rare(law, q, v, s, u, iJ, b, Tc, Ts, w, x)
        if g * s > 0.0:  # still sliding the same way: the crossing lies later
            lo, g_lo = x, g
            if side == -1:
                g_hi *= 0.5
            side = -1
        else:
            hi, g_hi = x, g
            if side == 1:
                g_lo *= 0.5
            side = 1
        if hi - lo <= tol or g == 0.0:
            break
    return x


@nb.njit(cache=True, inline="always")
def _zero_crossing_linear(v, g, lam, h):
    """Zero of the RK4 velocity for ``v' = g - lam·(v - v0)`` (constant Coulomb level).

    RK4 on this linear ODE gives ``v(x) = v0 + g·x·(1 - y/2 + y²/6 - y³/24)`` with ``y = lam·x``;
    Newton from ``x = -v0/g`` converges in two or three iterations since ``lam·h`` is tiny.
    """
    target = -v / g
    x = target
    for _ in range(6):
        y = lam * x
        f = x * (1.0 - y / 2.0 + y * y / 6.0 - y * y * y / 24.0) - target
        df = 1.0 - y + y * y / 2.0 - y * y * y / 6.0
        dx = f / df
        x -= dx
        if abs(dx) <= 1e-16 * h:
            break
    return min(max(x, 0.0), h)


@nb.njit(cache=True, inline="always")
def step_axis(law, q, v, u, J, b, Tc, Ts, w, h):
    """Advance one axis by one step ``h`` under the net torque ``u``; returns ``(q, v)``.

    ``u`` is the applied torque after saturation and base-motion coupling. For stiction laws an
    axis is at rest exactly when ``v == 0.0``.
    """
    iJ = 1.0 / J
    if not has_stiction(law):
        return _rk4(law, q, v, 0.0, u, iJ, b, Tc, Ts, w, h)
    if v == 0.0:
        if abs(u) <= Ts:
            return q, 0.0  # stuck: static friction balances the net torque
        s = 1.0 if u > 0.0 else -1.0
        q1, v1 = _rk4_rare(law, q, 0.0, s, u, iJ, b, Tc, Ts, w, h)
        if v1 * s < 0.0:  # cannot happen for |u| > Ts; guard against round-off
            v1 = 0.0
        return q1, v1
    s = 1.0 if v > 0.0 else -1.0
    q1, v1 = _rk4(law, q, v, s, u, iJ, b, Tc, Ts, w, h)
    if v1 * s > 0.0:
        return q1, v1
    # The velocity reaches zero inside this step: stop there, then stick or reverse.
    if law == STRIBECK:
        hc = _zero_crossing(law, q, v, s, u, iJ, b, Tc, Ts, w, h, v1)
    else:  # stick-slip: the sliding ODE is linear, its RK4 polynomial has a direct root
        hc = _zero_crossing_linear(v, (u - b * v - s * Tc) * iJ, b * iJ, h)
    qc, _ = _rk4_rare(law, q, v, s, u, iJ, b, Tc, Ts, w, hc)
    rest = h - hc
    if abs(u) <= Ts or rest <= 0.0:
        return qc, 0.0
    s = 1.0 if u > 0.0 else -1.0
    q2, v2 = _rk4_rare(law, qc, 0.0, s, u, iJ, b, Tc, Ts, w, rest)
    if v2 * s < 0.0:
        v2 = 0.0
    return q2, v2


@nb.njit(cache=True, inline="always")
def net_torque(tau, tmax, J, alpha):
    """Applied torque after saturation at ``±tmax``, minus the base-motion reaction ``J·α``."""
    if tau > tmax:
        tau = tmax
    elif tau < -tmax:
        tau = -tmax
    return tau - J * alpha


@nb.njit(cache=True)
def _run_one(tau, alpha, has_alpha, p, q0, v0, dt, law, decimate, q_out, v_out):
    # Time outer, axes inner: the three axes are independent dependency chains that the CPU
    # overlaps, where one axis at a time would wait on the latency of every RK4 stage.
    q = q0.copy()
    v = v0.copy()
    row = 0
    for k in range(tau.shape[0]):
        for ax in range(3):
            a = alpha[k, ax] if has_alpha else 0.0
            u = net_torque(tau[k, ax], p[ax, P_TMAX], p[ax, P_J], a)
            q[ax], v[ax] = step_axis(law, q[ax], v[ax], u, p[ax, P_J], p[ax, P_B], p[ax, P_TC],
                                     p[ax, P_TS], p[ax, P_WIDTH], dt)
        if (k + 1) % decimate == 0:
            for ax in range(3):
                q_out[row, ax] = q[ax]
                v_out[row, ax] = v[ax]
            row += 1


@nb.njit(cache=True, inline="always")
def _lane_pass(law, stiction, L, q, v, u, iJ, b, Tc, Ts, w, h, q1, v1, fix):
    """One step of ``L`` independent axes (lanes) on :func:`step_axis`'s common paths, without a
    branch: the sliding RK4 step (or the stuck axis held) into ``q1``, ``v1``, and ``fix`` set
    where the step needs :func:`step_axis` itself (a start from rest, a stop inside the step).
    The same arithmetic as :func:`step_axis` on those paths: the same bits."""
    for j in range(L):
        vj, uj = v[j], u[j]
        s = (1.0 if vj > 0.0 else -1.0) if stiction else 0.0
        qn, vn = _rk4(law, q[j], vj, s, uj, iJ[j], b[j], Tc[j], Ts[j], w[j], h)
        stuck = stiction & (vj == 0.0) & (abs(uj) <= Ts[j])
        q1[j] = q[j] if stuck else qn
        v1[j] = 0.0 if stuck else vn
        fix[j] = stiction & (not stuck) & ((vj == 0.0) | (vn * s <= 0.0))


@nb.njit(cache=True, parallel=True)
def _run_lanes(tau, alpha, has_alpha, params, q0, v0, dt, law, decimate, block, q_out, v_out):
    """A batch of independent runs (every input's leading axis the batch size or 1, broadcast) as
    lanes: blocks of ``block`` runs, each block's 3·block axes advanced together step by step —
    structure of arrays (lane ``a·m + r``: axis ``a`` of the block's run ``r``), the common path in
    one branch-free pass the compiler vectorises, the rare events (a breakaway, a stop inside the
    step) by :func:`step_axis` lane by lane. The results are :func:`_run_one`'s, bit for bit; the
    blocks run in parallel."""
    n = q_out.shape[0]
    stiction = has_stiction(law)
    shared = tau.shape[0] == 1 and not has_alpha  # one torque history for all: clamped per lane
    for bi in nb.prange((n + block - 1) // block):
        b0 = np.int64(bi) * block  # the parfor index is unsigned
        m = min(block, n - b0)
        L = 3 * m
        q, v, u, q1, v1 = np.empty(L), np.empty(L), np.empty(L), np.empty(L), np.empty(L)
        J, iJ, b, Tc, Ts = np.empty(L), np.empty(L), np.empty(L), np.empty(L), np.empty(L)
        w, tmax = np.empty(L), np.empty(L)
        fix = np.zeros(L, dtype=np.bool_)
        for a in range(3):
            for r in range(m):
                i = b0 + r
                pi = i if params.shape[0] > 1 else 0
                si = i if q0.shape[0] > 1 else 0
                j = a * m + r
                J[j], b[j] = params[pi, a, P_J], params[pi, a, P_B]
                iJ[j] = 1.0 / J[j]
                Tc[j], Ts[j] = params[pi, a, P_TC], params[pi, a, P_TS]
                w[j], tmax[j] = params[pi, a, P_WIDTH], params[pi, a, P_TMAX]
                q[j], v[j] = q0[si, a], v0[si, a]
        row = 0
        for k in range(tau.shape[1]):
            for a in range(3):
                if shared:  # net_torque without a base acceleration: the clamp alone, same bits
                    x = tau[0, k, a]
                    for r in range(m):
                        j = a * m + r
                        u[j] = min(max(x, -tmax[j]), tmax[j])
                else:
                    for r in range(m):
                        i = b0 + r
                        ti = i if tau.shape[0] > 1 else 0
                        ai = i if alpha.shape[0] > 1 else 0
                        j = a * m + r
                        u[j] = net_torque(tau[ti, k, a], tmax[j], J[j],
                                          alpha[ai, k, a] if has_alpha else 0.0)
            if law == STICK_SLIP:  # the default law: its friction a constant, the pass vectorises
                _lane_pass(STICK_SLIP, True, L, q, v, u, iJ, b, Tc, Ts, w, dt, q1, v1, fix)
            else:
                _lane_pass(law, stiction, L, q, v, u, iJ, b, Tc, Ts, w, dt, q1, v1, fix)
            for j in range(L):
                if fix[j]:
                    q1[j], v1[j] = step_axis(law, q[j], v[j], u[j], J[j], b[j], Tc[j], Ts[j],
                                             w[j], dt)
            q, q1 = q1, q  # the new state becomes the current one: no copy
            v, v1 = v1, v
            if (k + 1) % decimate == 0:
                for r in range(m):
                    for a in range(3):
                        q_out[b0 + r, row, a] = q[a * m + r]
                        v_out[b0 + r, row, a] = v[a * m + r]
                row += 1


LANE_BLOCK = 64
"""Runs per block of :func:`_run_lanes` (fewer for a small batch, so that every thread gets
blocks): 192 lanes, whose 13 arrays (20 kB) stay in the core's first-level cache."""


def _per_axis(name, value, batch_ok=True):
    """``value`` as a float array of shape (3,) or (batch, 3); clear error otherwise."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape[-1:] != (3,) or arr.ndim > (2 if batch_ok else 1):
        raise ParameterError(f"{name}: expected a scalar, 3 values per axis or (batch, 3), "
                             f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name}: must be finite, got {arr.tolist()}")
    return arr


def pack_params(J, b, T, *, T_static=None, width=DEFAULT_WIDTH, tau_max=np.inf, law=DEFAULT_LAW):
    """Validate the axis parameters and pack them as ``(batch or 1, 3, N_PARAMS)``.

    Each parameter is a scalar (all axes), three values (one per axis) or ``(batch, 3)``.
    """
    code = law_code(law)
    J = _per_axis("J", J)
    b = _per_axis("b", b)
    T = _per_axis("T", T)
    Ts = T if T_static is None else _per_axis("T_static", T_static)
    w = _per_axis("width", width)
    tmax = np.asarray(tau_max, dtype=float)
    tmax = np.full(3, float(tmax)) if tmax.ndim == 0 else tmax
    if tmax.shape[-1:] != (3,) or np.any(np.isnan(tmax)) or tmax.ndim > 2:
        raise ParameterError(f"tau_max: expected a positive value per axis, got {tmax.tolist()}")
    for name, arr, ok, rule in (
        ("J", J, J > 0, "> 0"), ("b", b, b >= 0, ">= 0"), ("T", T, T >= 0, ">= 0"),
        ("T_static", Ts, Ts >= T, ">= T (static friction is at least the Coulomb level)"),
        ("width", w, w > 0, "> 0"), ("tau_max", tmax, tmax > 0, "> 0"),
    ):
        if not np.all(ok):
            raise ParameterError(f"{name}: must be {rule}, got {np.asarray(arr).tolist()}")
    if code == STRIBECK and T_static is None:
        raise ParameterError("T_static: the stribeck law needs a static friction level above T")
    arrays = np.broadcast_arrays(*(np.atleast_2d(x) for x in (J, b, T, Ts, w, tmax)))
    return np.ascontiguousarray(np.stack(arrays, axis=-1)), code


def simulate_siso(tau, dt, J, b, T, friction=DEFAULT_LAW, q0=0.0, qd0=0.0, *, T_static=None,
                  width=DEFAULT_WIDTH, tau_max=np.inf, base_accel=None, decimate=1, out=None):
    """Simulate the 3×SISO antenna axes for a torque history.

    Parameters
    ----------
    tau : array_like, shape (steps, 3) or (batch, steps, 3)
        Motor torque per axis [N·m], held constant over each step.
    dt : float
        Step [s] (the paper uses 1 ms).
    J, b, T : array_like
        Inertia [kg·m²], viscous [N·m·s] and Coulomb [N·m] friction; scalar, per axis ``(3,)`` or
        per run ``(batch, 3)``.
    friction : {'stick-slip', 'sign', 'tanh', 'stribeck'}
        Friction law (see :mod:`workbench.models.plant.friction`).
    q0, qd0 : array_like
        Initial angle [rad] and rate [rad/s]; scalar, ``(3,)`` or ``(batch, 3)``.
    T_static : array_like, optional
        Static friction level for ``stick-slip`` (default ``T``) and ``stribeck`` (required).
    width : array_like
        ``tanh`` width / Stribeck velocity [rad/s].
    tau_max : array_like
        Torque saturation per axis [N·m] (default: none).
    base_accel : array_like, optional
        Base angular acceleration along each axis [rad/s²], same shapes as ``tau``; each axis then
        feels ``−J·α`` (base-motion coupling). ``None``: the disturbance enters through kinematics only.
    decimate : int
        Keep every ``decimate``-th state only (row ``k`` is then the state at
        ``t = (k+1)·decimate·dt``); the integration step is unchanged.
    out : tuple of two ndarrays, optional
        Preallocated C-contiguous float64 ``(q, qd)`` buffers of the output shape, reused across calls
        (large batches otherwise spend much of their time faulting in fresh pages).

    Returns
    -------
    q, qd : ndarray
        Angle and rate per axis after each step (row ``k`` is the state at ``t = (k+1)·dt``), shape
        ``(steps, 3)`` for a single run, else ``(batch, steps, 3)``.
    """
    if not (np.isscalar(dt) and math.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt: must be a finite step > 0 s, got {dt!r}")
    # A (batch, 3) parameter or a 3-D input asks for batched output, even for a batch of one.
    batched = (np.ndim(tau) == 3 or np.ndim(base_accel) == 3
               or any(np.ndim(x) == 2 for x in (J, b, T, T_static, width, tau_max, q0, qd0)))
    params, code = pack_params(J, b, T, T_static=T_static, width=width, tau_max=tau_max,
                               law=friction)
    tau = np.asarray(tau, dtype=float)
    if tau.ndim not in (2, 3) or tau.shape[-1] != 3:
        raise ParameterError(f"tau: expected shape (steps, 3) or (batch, steps, 3), got {tau.shape}")
    if not np.all(np.isfinite(tau)):
        raise ParameterError("tau: contains NaN or infinite values")
    alpha = np.zeros((1, 1, 3)) if base_accel is None else np.asarray(base_accel, dtype=float)
    if base_accel is not None:
        if alpha.shape[-2:] != tau.shape[-2:] or alpha.ndim not in (2, 3):
            raise ParameterError(f"base_accel: expected the shape of tau {tau.shape}, "
                                 f"got {alpha.shape}")
        if not np.all(np.isfinite(alpha)):
            raise ParameterError("base_accel: contains NaN or infinite values")
    q0 = np.atleast_2d(_per_axis("q0", q0))
    v0 = np.atleast_2d(_per_axis("qd0", qd0))
    q0, v0 = np.broadcast_arrays(q0, v0)

    tau3 = tau if tau.ndim == 3 else tau[None]
    alpha3 = alpha if alpha.ndim == 3 else alpha[None]
    sizes = {x.shape[0] for x in (tau3, alpha3, params, q0) if x.shape[0] > 1}
    if len(sizes) > 1:
        raise ParameterError(f"batch sizes disagree between tau, base_accel, parameters and "
                             f"initial state: {sorted(sizes)}")
    n = sizes.pop() if sizes else 1
    if not (isinstance(decimate, (int, np.integer)) and decimate >= 1):
        raise ParameterError(f"decimate: must be an integer >= 1, got {decimate!r}")
    rows = tau3.shape[1] // decimate
    shape = (n, rows, 3)
    if out is None:
        q_out, v_out = np.empty(shape), np.empty(shape)
    else:
        want = shape if batched else shape[1:]
        for o in out:
            if not (isinstance(o, np.ndarray) and o.shape == want and o.dtype == np.float64
                    and o.flags.c_contiguous):
                raise ParameterError(f"out: expected two C-contiguous float64 arrays of shape "
                                     f"{want}, got {getattr(o, 'shape', type(o).__name__)}")
        q_out, v_out = (o.reshape(shape) for o in out)  # views: the kernel writes into `out`
    args = (np.ascontiguousarray(tau3), np.ascontiguousarray(alpha3), base_accel is not None,
            params, np.ascontiguousarray(q0), np.ascontiguousarray(v0), float(dt), code,
            int(decimate))
    if n == 1:
        _run_one(args[0][0], args[1][0], args[2], params[0], args[4][0], args[5][0], *args[6:],
                 q_out[0], v_out[0])
    else:
        block = max(1, min(LANE_BLOCK, -(-n // (4 * nb.get_num_threads()))))
        _run_lanes(*args, block, q_out, v_out)
    if not batched:
        return q_out[0], v_out[0]
    return q_out, v_out


RK4_REAL_STABILITY = 2.785293563405282
"""Where the classical RK4's stability region crosses the negative real axis: ``|λ·dt|`` at
which ``|1 + z + z²/2 + z³/6 + z⁴/24| = 1`` for real ``z = λ·dt < 0``."""


def stiffness(params: np.ndarray, law: int) -> np.ndarray:
    """Per axis, the largest ``|λ|`` [1/s] of the axis ODE's linearisation in velocity.

    ``J·v̇ = τ − b·v − T·f(v)``: the viscous term gives ``b/J``; ``tanh`` adds its slope at rest,
    ``T_c/width``; ``stribeck`` adds the steepest slope of its decay from ``T_s`` to ``T_c``,
    ``√2·e^{-1/2}·(T_s − T_c)/v_s``. ``sign`` and ``stick-slip`` add nothing while sliding (their
    switch is an event, located or not, never a stiff term).
    """
    p = np.asarray(params, dtype=float).reshape(-1, N_PARAMS)
    slope = np.zeros(p.shape[0])
    if law == TANH:
        slope = p[:, P_TC] / p[:, P_WIDTH]
    elif law == STRIBECK:
        slope = math.sqrt(2.0) * math.exp(-0.5) * (p[:, P_TS] - p[:, P_TC]) / p[:, P_WIDTH]
    return (p[:, P_B] + slope) / p[:, P_J]


def stable_step(params: np.ndarray, law: int) -> np.ndarray:
    """Per axis, the largest step [s] for which RK4 is stable on :func:`stiffness` (``inf``: no
    bound)."""
    lam = stiffness(params, law)
    with np.errstate(divide="ignore"):
        return np.where(lam > 0, RK4_REAL_STABILITY / np.where(lam > 0, lam, 1.0), np.inf)
