"""MuJoCo multibody reference of the antenna (the paper's SimMechanics model, §2.1).

The model is generated from a :class:`~workbench.models.plant.mechanism.Mechanism`: three bodies nested
azimuth → cross_level → elevation on hinge joints, explicit inertials, no contacts, one unit-gear
motor per joint, fixed-step RK4 (the paper's ode4). Two ways to simulate it:

**Accuracy path** — :func:`simulate_multibody`. Viscous friction and the *same* friction law as the
3×SISO model (:mod:`workbench.models.plant.friction`) are added in MuJoCo's passive-force callback, so the
only difference left to the SISO model is the rigid-body coupling that the paper neglects. This is
the reference for "how good is the SISO approximation".

**Speed path** — :func:`simulate_native` / :class:`NativeSimulator`. MuJoCo's own joint
``damping`` and ``frictionloss`` (a soft dry-friction constraint), no Python in the loop, the whole
horizon in one ``mujoco.rollout`` C call: the fair figure for "how fast is a general multibody
engine on this problem".

Stiction in the accuracy path (``stick-slip``, ``stribeck``) uses a Karnopp stick band, because a
fixed-step MuJoCo run cannot locate the instant an axis stops (the SISO kernel does). Inside
``|q̇_i| < v_band`` an axis is *captured* if it is at rest or slowing towards rest anyway (its drive
opposes the motion or is below the kinetic level) and the torque that holds it is within
``±T_static``. Captured axes get the friction that makes them decelerate as ``q̈ = −q̇/t_k``
(``t_k = dt/1.5``, RK4's fastest non-oscillating decay, ×0.27 per step) so that no residual band
speed creeps on; it is solved from the coupled ``M q̈ = τ − b q̇ − c − f`` for all captured axes
at once and clipped to the kinetic level against the motion, ``T_static`` on the holding side.
Elsewhere kinetic friction applies with ``s = sign(q̇)`` (``sign(drive)`` breaking away from rest).
The band, ``2·(T_s + T_c)·dt / J_i`` (:func:`karnopp_band`), is twice the largest one-step speed
change of an axis about to stick, so no axis steps over it and chatters; a classic ``1e-4`` rad/s
band is crossed in one step here (~0.02 rad/s per 1 ms step on Tab. 1) and trails the exact
stick-slip solution by ~1e-4 rad instead of ~1e-6 rad. Its width costs little since only an axis
that would stop anyway is captured.
"""

from __future__ import annotations

import functools
import math
from xml.sax.saxutils import quoteattr

import mujoco
import numba as nb
import numpy as np

try:  # one C call for a whole horizon; absent from old or stripped-down builds
    from mujoco import rollout as _rollout
except ImportError:  # pragma: no cover - the pinned mujoco has it
    _rollout = None

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.errors import ParameterError
from workbench.models.plant.friction import (
    DEFAULT_WIDTH,
    STRIBECK,
    TANH,
    has_stiction,
    kinetic_friction,
    law_code,
)
from workbench.models.plant.mechanism import Mechanism, siso_inertias

__all__ = ["mjcf", "build_model", "mass_matrix", "karnopp_band", "simulate_multibody",
           "simulate_native", "NativeSimulator"]

_KILL_STEPS = 1.0 / 1.5
"""Braking time constant of a stuck axis in steps; RK4 is stable and non-oscillating for it."""

_REST_FRACTION = 1e-3
"""Below ``_REST_FRACTION·v_band`` a captured axis counts as at rest (static level applies)."""


def _num(x) -> str:
    return repr(float(x))  # shortest round-trip repr: the XML carries the exact float


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _check_dt(dt) -> float:
    scalar = bool(np.isscalar(dt))  # (not a type guard here: dt may still be a str)
    if isinstance(dt, bool) or not (scalar and math.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt: must be a finite step > 0 s, got {dt!r}")
    return float(dt)


def mjcf(mech: Mechanism, dt: float = 1e-3, native_friction: bool = False) -> str:
    """MJCF XML of the antenna.

    Parameters
    ----------
    mech : Mechanism
        Bodies, axes, inertials, friction and gravity.
    dt : float
        Time step [s]; the integrator is RK4.
    native_friction : bool
        If True the joints carry MuJoCo's own ``damping = b`` and ``frictionloss = T`` (speed path);
        otherwise both are zero and friction is applied by the passive callback (accuracy path).

    Returns
    -------
    str
        The XML text; bodies, joints and motors are named after ``mech.bodies``.
    """
    dt = _check_dt(dt)
    lines = [
        '<mujoco model="satcom_antenna">',
        # Contacts off: the chain has no geoms, and collision detection would only cost time.
        f'  <option timestep="{_num(dt)}" integrator="RK4" gravity="{_vec(mech.gravity)}">',
        '    <flag contact="disable"/>',
        '  </option>',
        '  <worldbody>',
    ]
    indent = "    "
    for i, body in enumerate(mech.bodies):
        I = body.inertia
        damping = mech.damping[i] if native_friction else 0.0
        frictionloss = mech.coulomb[i] if native_friction else 0.0
        name = quoteattr(body.name)
        lines += [
            f'{indent}<body name={name} pos="{_vec(body.joint_pos)}">',
            f'{indent}  <joint name={name} type="hinge" pos="0 0 0" axis="{_vec(body.joint_axis)}"'
            f' damping="{_num(damping)}" frictionloss="{_num(frictionloss)}" armature="0"/>',
            # fullinertia order is Ixx Iyy Izz Ixy Ixz Iyz; explicit, so no geom is needed.
            f'{indent}  <inertial pos="{_vec(body.com)}" mass="{_num(body.mass)}" fullinertia="'
            f'{_vec((I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))}"/>',
        ]
        indent += "  "
    for _ in mech.bodies:
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    lines += ["  </worldbody>", "  <actuator>"]
    lines += [f'    <motor name={quoteattr(b.name)} joint={quoteattr(b.name)} gear="1"/>'
              for b in mech.bodies]
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)


def build_model(mech: Mechanism, dt: float = 1e-3, native_friction: bool = False) -> mujoco.MjModel:
    """Compile :func:`mjcf` into a fresh ``mujoco.MjModel`` (see :func:`mjcf` for the arguments)."""
    return mujoco.MjModel.from_xml_string(mjcf(mech, dt, native_friction))


@functools.lru_cache(maxsize=8)
def _shared_model(xml: str) -> mujoco.MjModel:
    # For the simulate_* helpers only: they never mutate the model, so one compile per XML is safe.
    return mujoco.MjModel.from_xml_string(xml)


def mass_matrix(model: mujoco.MjModel, q) -> np.ndarray:
    """Joint-space mass matrix ``M(q)`` (dense, ``nv × nv``) of ``model`` at angles ``q``.

    Computed by MuJoCo (``mj_forward`` then ``mj_fullM``) on a scratch ``MjData``.
    """
    data = mujoco.MjData(model)
    data.qpos[:] = np.asarray(q, dtype=float)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M


def _per_axis(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    arr = np.full(3, float(arr)) if arr.ndim == 0 else arr
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name}: expected a finite scalar or 3 values, got {arr.tolist()}")
    return arr


def karnopp_band(mech: Mechanism, dt: float = 1e-3, T_static=None) -> np.ndarray:
    """Default Karnopp stick band ``v_band = 2·(T_s + T_c)·dt / J_i`` per axis [rad/s].

    ``(T_s + T_c)/J_i`` bounds the deceleration of an axis that is about to stick (its drive is
    below ``T_s``), so one step changes its speed by at most half the band: it lands inside the
    band instead of jumping over it; the factor 2 covers the effective inertia of a coupled axis
    being below ``J_i``. ``J_i`` are the :func:`~workbench.models.plant.mechanism.siso_inertias`.
    """
    Ts = mech.coulomb if T_static is None else _per_axis("T_static", T_static)
    return 2.0 * (Ts + mech.coulomb) * _check_dt(dt) / siso_inertias(mech)


@nb.njit(cache=True)
def _stuck_friction(M, u, f, stuck, acc):
    """Friction on the stuck axes such that they accelerate at ``acc`` (moving axes keep ``f``).

    Solves ``M q̈ + f = u`` with ``q̈`` known (= ``acc``) on stuck axes and ``f`` known on moving
    ones: the unknown vector holds ``q̈`` of moving axes and ``f`` of stuck axes.
    """
    n = u.shape[0]
    A = np.empty((n, n))
    rhs = u.copy()
    for j in range(n):
        for i in range(n):
            A[i, j] = (1.0 if i == j else 0.0) if stuck[j] else M[i, j]
            if stuck[j]:
                rhs[i] -= M[i, j] * acc[j]
        if not stuck[j]:
            rhs[j] -= f[j]
    return np.linalg.solve(A, rhs)


@nb.njit(cache=True, inline="always")
def _sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@nb.njit(cache=True, inline="always")
def _level(law, v, Tc, Ts, w, at_rest):
    """Friction magnitude available on an axis moving at ``v`` (the static level at rest)."""
    return Ts if at_rest else abs(kinetic_friction(law, v, 1.0, Tc, Ts, w))


@nb.njit(cache=True)
def _friction_kernel(law, v, ctrl, passive, M, bias, b, Tc, Ts, w, vband, t_kill, out):
    """Add ``−b·q̇ − friction`` to ``out`` (``qfrc_passive``); Karnopp band for stiction laws."""
    n = v.shape[0]
    f = np.zeros(n)
    stuck = np.zeros(n, dtype=np.bool_)
    rest = np.zeros(n, dtype=np.bool_)
    for j in range(n):
        stuck[j] = has_stiction(law) and abs(v[j]) < vband[j]
        rest[j] = abs(v[j]) < _REST_FRACTION * vband[j]
        if not stuck[j]:
            f[j] = kinetic_friction(law, v[j], _sign(v[j]), Tc[j], Ts[j], w[j])
    if stuck.any():
        u = ctrl + passive - b * v - bias  # all but friction: M q̈ = u − f
        for _ in range(n):  # each pass frees at least one axis, or ends
            hold = _stuck_friction(M, u, f, stuck, np.zeros(n))
            freed = False
            for j in range(n):
                h = hold[j]  # the drive that friction must cancel to hold axis j
                # Capture only an axis that is at rest or slowing down towards rest anyway.
                if not stuck[j] or (abs(h) <= Ts[j] and (
                        v[j] * h <= 0.0 or abs(h) <= _level(law, v[j], Tc[j], Ts[j], w[j],
                                                            rest[j]))):
                    continue
                stuck[j], freed = False, True
                # Breaking away from rest slides with the drive: the braked residual speed may
                # have either sign, and following it would flip friction between RK4 stages.
                s = _sign(h) if rest[j] or v[j] == 0.0 else _sign(v[j])
                f[j] = kinetic_friction(law, v[j], s, Tc[j], Ts[j], w[j])
            if not freed:
                break
        if stuck.any():
            # Brake the residual band speed (q̈ = −q̇/t_kill) instead of letting the axis creep.
            held = _stuck_friction(M, u, f, stuck, np.where(stuck, -v / t_kill, 0.0))
            for j in range(n):
                if stuck[j]:
                    # Against the motion friction is the kinetic level, as outside the band; only
                    # the holding side (or an axis at rest) may reach the static level.
                    level = _level(law, v[j], Tc[j], Ts[j], w[j], rest[j])
                    lo = -level if v[j] < 0.0 else -Ts[j]
                    hi = level if v[j] > 0.0 else Ts[j]
                    f[j] = min(max(held[j], lo), hi)
    for j in range(n):
        out[j] -= b[j] * v[j] + f[j]


class _PassiveFriction:
    """The ``mjcb_passive`` callback of one (model, data) pair; other data go to ``previous``."""

    def __init__(self, model, data, law, b, Tc, Ts, w, vband, t_kill, previous):
        self.data, self.previous = data, previous
        # Views into MjData's fixed buffers, fetched once: attribute access costs per call.
        self.qvel, self.ctrl, self.qfrc = data.qvel, data.ctrl, data.qfrc_passive
        self.stiction = bool(has_stiction(law))
        self.args = (law, b, Tc, Ts, w, vband, t_kill)
        self.M = np.zeros((model.nv, model.nv))
        self.bias = np.zeros(model.nv)
        self.passive = np.zeros(model.nv)

    def __call__(self, m, d):
        if d is not self.data:  # the callback is global: leave other simulations alone
            if self.previous is not None:
                self.previous(m, d)
            return
        law, b, Tc, Ts, w, vband, t_kill = self.args
        if self.stiction:
            # Called from mj_passive: the mass matrix and the body velocities (mj_comVel) of this
            # RK4 stage are ready, qfrc_bias is not yet, so evaluate the bias forces here.
            mujoco.mj_fullM(m, d, self.M)
            mujoco.mj_rne(m, d, 0, self.bias)
            self.passive[:] = self.qfrc
        _friction_kernel(law, self.qvel, self.ctrl, self.passive, self.M, self.bias, b, Tc, Ts,
                         w, vband, t_kill, self.qfrc)


def _torques(tau, nu) -> np.ndarray:
    tau = np.asarray(tau, dtype=float)
    if tau.ndim != 2 or tau.shape[1] != nu:
        raise ParameterError(f"tau: expected shape (steps, {nu}), got {tau.shape}")
    if not np.all(np.isfinite(tau)):
        raise ParameterError("tau: contains NaN or infinite values")
    return tau


def simulate_multibody(mech: Mechanism, tau, dt: float = 1e-3, friction: str = "sign", q0=0.0,
                       qd0=0.0, *, T_static=None, width=DEFAULT_WIDTH, v_band=None):
    """Accuracy path: the full rigid-body model with the SISO model's own friction law.

    MuJoCo (RK4) integrates the coupled dynamics ``M(q) q̈ + c(q, q̇) = τ − b q̇ − f(q̇)``; the
    viscous term and the friction law ``f`` of :mod:`workbench.models.plant.friction` (same formulas as
    the SISO kernel) are added in the passive-force callback, installed for the run only. For
    ``stick-slip`` and ``stribeck`` the SISO kernel's exact stick event becomes a Karnopp stick band
    (module notes): inside ``|q̇_i| < v_band`` an axis that is stopping or at rest, and can be held
    by ``±T_static``, is held; elsewhere kinetic friction with ``s = sign(q̇)`` applies. On a
    decoupled axis this tracks the exact SISO stick-slip solution to ~1e-6 rad (Tab. 1, 20 s).

    Parameters
    ----------
    mech : Mechanism
        The antenna; the model is built with ``native_friction=False``.
    tau : array_like, shape (steps, 3)
        Motor torque per axis [N·m], held over each step (zero-order hold, MuJoCo's ``ctrl``).
    dt : float
        Step [s].
    friction : {'sign', 'tanh', 'stick-slip', 'stribeck'}
        Friction law with Coulomb level ``mech.coulomb``.
    q0, qd0 : array_like
        Initial angles [rad] and rates [rad/s]; scalar or ``(3,)``.
    T_static : array_like, optional
        Static friction level (default ``mech.coulomb``; required for ``stribeck``).
    width : array_like
        ``tanh`` width / Stribeck velocity [rad/s].
    v_band : array_like, optional
        Karnopp band [rad/s]; default :func:`karnopp_band`.

    Returns
    -------
    q, qd : ndarray, shape (steps, 3)
        Angles and rates; row ``k`` is the state after step ``k`` (``t = (k+1)·dt``).
    """
    law, dt, Tc = law_code(friction), _check_dt(dt), mech.coulomb
    if law == STRIBECK and T_static is None:
        raise ParameterError("T_static: the stribeck law needs a static friction level above T")
    Ts = Tc if T_static is None else _per_axis("T_static", T_static)
    w = _per_axis("width", width)
    vband = karnopp_band(mech, dt, Ts) if v_band is None else _per_axis("v_band", v_band)
    for name, arr, ok, rule in (("T_static", Ts, Ts >= Tc, ">= T (the Coulomb level)"),
                                ("width", w, (w > 0) | (law not in (TANH, STRIBECK)), "> 0"),
                                ("v_band", vband, vband >= 0, ">= 0")):
        if not np.all(ok):
            raise ParameterError(f"{name}: must be {rule}, got {arr.tolist()}")
    model = _shared_model(mjcf(mech, dt, native_friction=False))
    tau = _torques(tau, model.nu)
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = _per_axis("q0", q0), _per_axis("qd0", qd0)
    steps = tau.shape[0]
    q, qd = np.empty((steps, model.nq)), np.empty((steps, model.nv))
    previous = mujoco.get_mjcb_passive()
    callback = _PassiveFriction(model, data, law, mech.damping.copy(), Tc.copy(), Ts.copy(), w,
                                vband, _KILL_STEPS * dt, previous)
    step, ctrl, qpos, qvel = mujoco.mj_step, data.ctrl, data.qpos, data.qvel
    mujoco.set_mjcb_passive(callback)
    try:
        for k in range(steps):
            ctrl[:] = tau[k]
            step(model, data)
            q[k] = qpos
            qd[k] = qvel
    finally:
        mujoco.set_mjcb_passive(previous)
    return q, qd


class NativeSimulator:
    """Speed path with reusable buffers: MuJoCo's own damping and frictionloss, one C call per run.

    Holds one ``MjData`` and a single-threaded ``mujoco.rollout.Rollout`` so that repeated runs
    (a benchmark after its warm-up) time only the rollout itself.

    Parameters
    ----------
    model : mujoco.MjModel
        Built with ``native_friction=True`` (otherwise it runs without friction).
    """

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.data = mujoco.MjData(model)
        # nthread=0: run on the calling thread, no pool to start or to time.
        self._runner = _rollout.Rollout(nthread=0) if _rollout is not None else None
        full = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
        self._nstate = mujoco.mj_stateSize(model, full)
        # State layout of mjSTATE_FULLPHYSICS: time, then qpos, then qvel (then act, …).
        self._iq = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME.value)
        self._iv = self._iq + model.nq
        self._full = full

    def initial_state(self, q0=0.0, qd0=0.0) -> np.ndarray:
        """``(1, nstate)`` full physics state at ``t = 0`` with angles ``q0`` and rates ``qd0``."""
        q0, qd0 = _per_axis("q0", q0), _per_axis("qd0", qd0)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:], self.data.qvel[:] = q0, qd0
        state = np.empty((1, self._nstate))
        mujoco.mj_getState(self.model, self.data, state[0], self._full)
        return state

    def __call__(self, tau, q0=0.0, qd0=0.0):
        """Run the torque history ``tau`` ``(steps, 3)``; returns ``(q, qd)`` like
        :func:`simulate_native`."""
        tau = _torques(tau, self.model.nu)
        steps = tau.shape[0]
        state0 = self.initial_state(q0, qd0)
        states = np.empty((1, steps, self._nstate))
        if self._runner is not None:
            # Inputs are already contiguous float64 of the right shapes, so skip the wrapper's
            # checks (and a zero warm start makes every run independent of the previous one).
            self._runner.rollout(
                [self.model], [self.data], state0, np.ascontiguousarray(tau[None]),
                skip_checks=True, nstep=steps, initial_warmstart=np.zeros((1, self.model.nv)),
                state=states, sensordata=np.empty((1, steps, self.model.nsensordata)),
                chunk_size=1)
        else:  # pragma: no cover - fallback without mujoco.rollout
            self._loop(tau, state0[0], states[0])
        q = np.ascontiguousarray(states[0, :, self._iq:self._iq + self.model.nq])
        qd = np.ascontiguousarray(states[0, :, self._iv:self._iv + self.model.nv])
        return q, qd

    def _loop(self, tau, state0, states):
        m, d = self.model, self.data
        mujoco.mj_setState(m, d, state0, self._full)
        d.qacc_warmstart[:] = 0.0
        for k in range(tau.shape[0]):
            d.ctrl[:] = tau[k]
            mujoco.mj_step(m, d)
            mujoco.mj_getState(m, d, states[k], self._full)


def simulate_native(model: mujoco.MjModel, tau, q0=0.0, qd0=0.0, *, simulator=None):
    """Speed path: MuJoCo stepping natively, fair to MuJoCo.

    No Python callbacks: friction is MuJoCo's own joint ``damping`` (viscous ``b``) and
    ``frictionloss`` (dry friction ``T`` as a soft constraint, so a stuck axis may creep slightly),
    and the whole horizon is one ``mujoco.rollout`` call.

    Parameters
    ----------
    model : mujoco.MjModel
        From ``build_model(mech, dt, native_friction=True)``.
    tau : array_like, shape (steps, 3)
        Motor torque per axis [N·m], held over each step.
    q0, qd0 : array_like
        Initial angles [rad] and rates [rad/s]; scalar or ``(3,)``.
    simulator : NativeSimulator, optional
        Reuse its ``MjData`` and rollout object across calls (for timing); made fresh if omitted.

    Returns
    -------
    q, qd : ndarray, shape (steps, 3)
        Row ``k`` is the state after step ``k`` (``t = (k+1)·dt``), as :func:`simulate_multibody`.
    """
    if simulator is None:
        simulator = NativeSimulator(model)
    elif simulator.model is not model:
        raise ParameterError("simulator: was built for a different model")
    return simulator(tau, q0, qd0)
