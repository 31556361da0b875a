"""The antenna on a moving base as a MuJoCo multibody model, and the SISO model it is checked against.

The base (the vehicle) is a body on a free joint whose motion is *prescribed*: at every RK4 stage
its pose, velocity and acceleration are set from the vehicle profile (exactly, at the stage's
time), and only the three antenna joints are integrated. MuJoCo evaluates the joint-space terms
of the chain at that state — the mass matrix ``M(q)`` (:func:`mujoco.mj_fullM`, base rows
included) and the bias ``c + g`` (:func:`mujoco.mj_rne`) — and the joint rows give

    M_jj q̈ = τ − b q̇ − f(q̇) − M_jb a_base − c_j − g_j

with ``a_base = (linear acceleration in world axes, angular acceleration in vehicle axes)``, the
free joint's own ``qacc``. This reproduces the prescribed rotation and linear acceleration
exactly, which neither alternative does: a mocap base is moved between steps only (MuJoCo sees it
at rest, so no base acceleration or rate ever reaches the joints), and a heavy base pushed by a
force only approximates the motion and drifts from it.

Switching terms (:class:`Terms`). Each body is a tensor ``I = I_iso + I_aniso + I_products``
about its centre of mass in its own DH link frame: ``I_iso = j·E`` with ``j`` the increments of
the SISO inertias (``J_0 − J_1``, ``J_1 − J_2``, ``J_2``), so that the isotropic chain has
``M_ii = J_i`` at every pose and feels exactly ``J_i·(z_i·α)`` from the base; the anisotropy
and the products of inertia are what a real assembly adds. The velocity terms (gyroscopic,
Coriolis, centrifugal: ``c``) and the cross-axis coupling (the off-diagonal ``M_ij q̈_j`` and the
base's angular acceleration acting off the joint axis, ``M_jb,ang α − M_ii z_i·α``) are switched
in the equation above, on the balanced chain. The imbalance (off-axis centres of mass with
gravity) is an imbalanced twin of the chain: everything it adds to ``M`` and to the bias is the
imbalance term, added whole. With everything off the multibody model is the SISO model's continuous-time equation
``J_i (q̈_i + z_i·α) = τ_i − b q̇_i − f_i``, computed by MuJoCo (the harness test).

Friction is the SISO model's law, with the Karnopp stick band of
:mod:`workbench.models.plant.multibody` for the stiction laws (the stuck axes are solved from
the coupled equation above).

:func:`simulate_siso` is the closed loop's own plant step outside the loop. It holds the base
coupling ``J_i·z_i(q_k)·ᾱ_k`` over the step (the axis at the step's start, the step's mean base
acceleration), which is first order in ``dt`` where the joint axes move (cross-level,
elevation): the SISO-equivalent chain, evaluated at every RK4 stage, shows it
(tests/test_moving_base_validation.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.errors import ParameterError
from workbench.models.kinematics_nb import chain_frames
from workbench.models.plant.friction import has_stiction
from workbench.models.plant.imbalance import GRAVITY_M_S2, imbalance_torques
from workbench.models.plant.multibody import _KILL_STEPS, _friction_kernel
from workbench.models.plant.siso import P_B, P_J, P_TC, P_TMAX, P_TS, P_WIDTH, net_torque, step_axis

__all__ = ["Bodies", "Terms", "bodies_from_siso", "bodies_from_tensors", "mjcf", "BaseMotion", "MovingBaseModel",
           "simulate_multibody", "simulate_siso"]

TILT_DEG = 3.0
"""Misalignment of each body's principal axes from its joint axis [deg] (the products of
inertia of the generic bodies; a balanced assembly that is not inertia-trimmed)."""

SHAPES = ((1.0, 0.55, 0.55), (1.0, 1.0, 0.3), (1.0, 1.0, 1.6))
"""Principal moments of the generic bodies per unit of their axis increment ``j``, about (own
joint axis ``u``, ``v``, ``w``): a turntable disc (azimuth), a yoke carrying the elevation
bearings along ``w`` (cross-level), a reflector whose boresight is ``w`` (elevation)."""


@dataclass(frozen=True)
class Terms:
    """Which of the terms the SISO model drops are on in the multibody model."""

    anisotropy: bool = False  # the bodies' principal moments (pose-dependent axis inertias)
    products: bool = False  # the products of inertia (principal axes off the joint axes)
    gyroscopic: bool = False  # velocity terms: gyroscopic, Coriolis, centrifugal (base rate too)
    cross_axis: bool = False  # off-diagonal M q̈ and the base acceleration off the joint axis
    imbalance: bool = False  # off-axis centres of mass, with gravity and the base acceleration

    @classmethod
    def all(cls) -> Terms:
        """Every term on: the full multibody model."""
        return cls(True, True, True, True, True)


TERM_NAMES = ("anisotropy", "products", "gyroscopic", "cross_axis", "imbalance")


@dataclass(frozen=True, eq=False)
class Bodies:
    """The three moving bodies, each in its DH link frame (``{1}``, ``{2}``, ``{3}`` = dish).

    ``isotropic``, ``anisotropy``, ``products``: (3, 3, 3) tensor parts about the centres of mass
    [kg·m²] (see the module doc); ``mass`` (3,) [kg]; ``com`` (3, 3) [m] the centres of mass of
    the imbalance (the model puts them at the joint origin when it is off).
    """

    isotropic: np.ndarray
    anisotropy: np.ndarray
    products: np.ndarray
    mass: np.ndarray
    com: np.ndarray

    def inertia(self, terms: Terms) -> np.ndarray:
        I = self.isotropic.copy()
        if terms.anisotropy:
            I = I + self.anisotropy
        if terms.products:
            I = I + self.products
        return I


def _axis_frame(alpha: float, body: int) -> np.ndarray:
    """Columns (u, v, w) in the link frame: ``u`` the body's own joint axis (the previous frame's
    z, ``(0, sin α, cos α)`` in the link frame), ``w`` the link frame's z for the elevation
    (boresight) and cross-level (elevation axis) bodies."""
    u = np.array([0.0, math.sin(alpha), math.cos(alpha)])
    w = np.array([0.0, 0.0, 1.0]) if body > 0 else np.array([0.0, math.cos(alpha),
                                                               -math.sin(alpha)])
    return np.column_stack([u, np.cross(w, u), w])


def _increments(J) -> np.ndarray:
    J = np.asarray(J, dtype=float)
    j = np.array([J[0] - J[1], J[1] - J[2], J[2]]) if J.shape == (3,) else np.zeros(3)
    if not np.all(j > 0):
        raise ParameterError(f"antenna.inertia_kg_m2: the multibody chain needs J_azimuth > "
                             f"J_cross_level > J_elevation > 0 (each axis carries the ones after "
                             f"it), got {J.tolist()}")
    return j


def bodies_from_tensors(J, dh, inertia, mass=None, com=None) -> Bodies:
    """Bodies of given (e.g. measured) tensors ``inertia`` (3, 3, 3), each about its centre of
    mass in its link frame, split against the isotropic chain of the SISO inertias ``J``: in the
    body's axis frame (its own joint axis first) the diagonal beyond ``j·E`` is the anisotropy,
    the off-diagonal the products of inertia. ``mass``, ``com``: the imbalance (antenna config);
    a massless body gets 1 kg at its joint origin, which loads no axis (MuJoCo needs a mass)."""
    j = _increments(J)
    inertia = np.asarray(inertia, dtype=float)
    if inertia.shape != (3, 3, 3) or not np.all(np.isfinite(inertia)):
        raise ParameterError(f"inertia: expected three finite 3×3 tensors, got shape "
                             f"{inertia.shape}")
    iso, aniso, prod = (np.zeros((3, 3, 3)) for _ in range(3))
    for k in range(3):
        F = _axis_frame(float(dh.alpha[k]), k)
        full = F.T @ inertia[k] @ F  # in (u, v, w)
        iso[k] = j[k] * np.eye(3)
        aniso[k] = F @ (np.diag(np.diag(full)) - j[k] * np.eye(3)) @ F.T
        prod[k] = F @ (full - np.diag(np.diag(full))) @ F.T
    m = np.ones(3) if mass is None else np.asarray(mass, dtype=float)
    r = np.zeros((3, 3)) if com is None else np.asarray(com, dtype=float).reshape(3, 3)
    r = np.where((m > 0)[:, None], r, 0.0)
    return Bodies(iso, aniso, prod, np.where(m > 0, m, 1.0), r)


def bodies_from_siso(J, dh, mass=None, com=None, tilt_deg: float = TILT_DEG) -> Bodies:
    """Generic bodies whose isotropic chain is the SISO model with inertias ``J`` (see
    :data:`SHAPES`, :data:`TILT_DEG`); ``mass``, ``com``: the imbalance (antenna config)."""
    j = _increments(J)
    c, s = math.cos(math.radians(tilt_deg)), math.sin(math.radians(tilt_deg))
    tilt = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # u towards w, about v
    inertia = np.empty((3, 3, 3))
    for k in range(3):
        F = _axis_frame(float(dh.alpha[k]), k)
        inertia[k] = F @ tilt @ np.diag(j[k] * np.asarray(SHAPES[k])) @ tilt.T @ F.T
    return bodies_from_tensors(J, dh, inertia, mass, com)


def _quat(R) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


def _num(x) -> str:
    return repr(float(x))


def _vec(v) -> str:
    return " ".join(_num(x) for x in np.ravel(v))


def _rz(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


NAMES = ("azimuth", "cross_level", "elevation")


def mjcf(dh, bodies: Bodies, terms: Terms, mount=(0.0, 0.0, 0.0)) -> str:
    """MJCF of the chain on a free-floating ``vehicle`` body (its motion is prescribed by the
    caller). Body ``k`` carries joint ``k`` about its local z at its origin (the DH frame
    ``{k}`` turned by the joint offset); its inertial sits at the link frame ``{k+1}``
    (``Tz(d)·Tx(a)·Rx(α)`` further on), where the next body and the ``dish`` site are attached."""
    I = bodies.inertia(terms)
    g = -GRAVITY_M_S2 if terms.imbalance else 0.0
    lines = ['<mujoco model="satcom_moving_base">',
             f'  <option timestep="0.001" gravity="0 0 {_num(g)}">',
             '    <flag contact="disable"/>', '  </option>', '  <worldbody>',
             '    <body name="vehicle">', '      <freejoint name="base"/>',
             '      <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>']
    indent = "      "
    pos, R_parent = np.asarray(mount, dtype=float), np.eye(3)  # where body k's frame sits
    for k in range(3):
        a, d, al, off = (float(x[k]) for x in (dh.a, dh.d, dh.alpha, dh.offset))
        R_body = _rz(off)  # relative to the parent's attachment frame
        link_pos, R_link = np.array([a, 0.0, d]), _rx(al)  # link frame {k+1} in body k
        com = link_pos + R_link @ (bodies.com[k] if terms.imbalance else np.zeros(3))
        Ik = R_link @ I[k] @ R_link.T
        lines += [f'{indent}<body name="{NAMES[k]}" pos="{_vec(pos)}" '
                  f'quat="{_vec(_quat(R_parent @ R_body))}">',
                  f'{indent}  <joint name="{NAMES[k]}" type="hinge" pos="0 0 0" axis="0 0 1" '
                  f'armature="0" damping="0"/>',
                  f'{indent}  <inertial pos="{_vec(com)}" mass="{_num(bodies.mass[k])}" '
                  f'fullinertia="{_vec((Ik[0, 0], Ik[1, 1], Ik[2, 2], Ik[0, 1], Ik[0, 2], Ik[1, 2]))}"/>']
        indent += "  "
        pos, R_parent = link_pos, R_link
    lines.append(f'{indent}<site name="dish" pos="{_vec(pos)}" quat="{_vec(_quat(R_parent))}"/>')
    for _ in range(4):
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    lines += ["  </worldbody>", "</mujoco>", ""]
    return "\n".join(lines)


def rpy_quat(rpy) -> np.ndarray:
    """Scalar-first quaternions of ``Rz(yaw)·Ry(pitch)·Rx(roll)``, shape (..., 4)."""
    h = 0.5 * np.asarray(rpy, dtype=float)
    cr, cp, cy = np.cos(h[..., 0]), np.cos(h[..., 1]), np.cos(h[..., 2])
    sr, sp, sy = np.sin(h[..., 0]), np.sin(h[..., 1]), np.sin(h[..., 2])
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=-1)


@dataclass(frozen=True, eq=False)
class BaseMotion:
    """The prescribed base on the half-step grid ``t_i = i·dt/2`` (RK4's stage times).

    ``qpos`` (n, 7): position (world) and attitude quaternion; ``qvel`` (n, 6): linear velocity
    (world) and body rate (vehicle axes); ``qacc`` (n, 6): their derivatives — the free joint's
    own coordinates. ``rpy`` (n, 3) the attitude, ``accel`` the linear acceleration.
    """

    dt: float
    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    rpy: np.ndarray

    @classmethod
    def from_vehicle(cls, motion, steps: int, dt: float) -> BaseMotion:
        """Sample a :class:`~workbench.models.vehicle.VehicleMotion` at ``i·dt/2``, i ≤ 2·steps."""
        s = motion.sample(np.arange(2 * steps + 1) * (0.5 * dt))
        return cls(dt, np.hstack([s.position_world, rpy_quat(s.rpy)]),
                   np.hstack([s.velocity_world, s.omega_body]),
                   np.hstack([s.accel_world, s.alpha_body]), np.array(s.rpy))

    @property
    def steps(self) -> int:
        return (self.qpos.shape[0] - 1) // 2

    def step_mean_alpha(self) -> np.ndarray:
        """``(ω(t_k+1) − ω(t_k))/dt`` per step in vehicle axes: the SISO loop's coupling input."""
        w = self.qvel[::2, 3:]
        return np.diff(w, axis=0) / self.dt


@nb.njit(cache=True)
def _effective(M, cg, dM, dcg, qacc_b, xaxis, xmat, gyro, cross, Mjj, h):
    """The joint rows ``Mjj q̈ + h`` of the module doc's equation with its switches.

    ``M``, ``cg``: MuJoCo's 9×9 mass matrix and bias ``c`` (base dofs first) of the balanced
    chain, the switches applied to them; ``dM``, ``dcg``: what the imbalance adds (the imbalanced
    twin minus the balanced chain, gravity in its bias), added whole; ``xaxis`` the joints' world
    axes (free joint first), ``xmat`` the vehicle's world rotation (9). Writes ``Mjj`` (3×3) and
    ``h`` (3)."""
    for i in range(3):
        h[i] = cg[6 + i] if gyro else 0.0
        for j in range(3):
            Mjj[i, j] = M[6 + i, 6 + j]
        for c in range(6):
            h[i] += M[6 + i, c] * qacc_b[c]
    if not cross:
        for i in range(3):
            ang = 0.0
            za = 0.0
            for c in range(3):
                # the joint axis in vehicle axes: xmatᵀ · (world axis)
                zc = (xmat[c] * xaxis[1 + i, 0] + xmat[3 + c] * xaxis[1 + i, 1]
                      + xmat[6 + c] * xaxis[1 + i, 2])
                ang += M[6 + i, 3 + c] * qacc_b[3 + c]
                za += zc * qacc_b[3 + c]
            h[i] += Mjj[i, i] * za - ang
            for j in range(3):
                if j != i:
                    Mjj[i, j] = 0.0
    for i in range(3):
        h[i] += dcg[6 + i]
        for c in range(6):
            h[i] += dM[6 + i, c] * qacc_b[c]
        for j in range(3):
            Mjj[i, j] += dM[6 + i, 6 + j]


@nb.njit(cache=True)
def _stage(M, cg, dM, dcg, qacc_b, xaxis, xmat, tau, v, gyro, cross, law, fr, t_kill, qdd):
    """Joint accelerations ``qdd`` of one stage; ``fr`` rows ``b, T_c, T_s, width, v_band``."""
    Mjj = np.empty((3, 3))
    h = np.empty(3)
    _effective(M, cg, dM, dcg, qacc_b, xaxis, xmat, gyro, cross, Mjj, h)
    out = np.zeros(3)
    _friction_kernel(law, v, tau, np.zeros(3), Mjj, h, fr[0], fr[1], fr[2], fr[3], fr[4], t_kill,
                     out)
    rhs = np.empty(3)
    for i in range(3):
        rhs[i] = tau[i] + out[i] - h[i]
    qdd[:] = np.linalg.solve(Mjj, rhs)


class _Chain:
    """One compiled MuJoCo model and the views of its data the evaluation uses."""

    def __init__(self, xml: str):
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = d = mujoco.MjData(self.model)
        self.M, self.cg = np.zeros((9, 9)), np.zeros(9)
        # Views into MjData's fixed buffers, fetched once (attribute access costs per call).
        self.qpos, self.qvel, self.xaxis = d.qpos, d.qvel, d.xaxis
        self.xmat = d.xmat[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "vehicle")]

    def evaluate(self, qpos_b, qvel_b, q, qd):
        m, d = self.model, self.data
        self.qpos[:7], self.qpos[7:] = qpos_b, q
        self.qvel[:6], self.qvel[6:] = qvel_b, qd
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self.cg)
        mujoco.mj_fullM(m, d, self.M)


class MovingBaseModel:
    """The MuJoCo chain of :func:`mjcf` with the terms ``terms``, and its stage evaluation.

    The switches act on the balanced chain (no gravity). With the imbalance on, an imbalanced
    twin (off-axis centres of mass, gravity) is evaluated too, and everything it adds — the
    masses' share of the mass matrix, of the base reaction and of the velocity terms, gravity —
    is the imbalance term, added whole whatever the other switches.
    """

    def __init__(self, dh, bodies: Bodies, terms: Terms, mount=(0.0, 0.0, 0.0)):
        self.terms = terms
        balanced = Terms(terms.anisotropy, terms.products, terms.gyroscopic, terms.cross_axis)
        self.chain = _Chain(mjcf(dh, bodies, balanced, mount))
        self.twin = _Chain(mjcf(dh, bodies, terms, mount)) if terms.imbalance else None
        self.model, self.data = self.chain.model, self.chain.data
        self.dM, self.dcg = np.zeros((9, 9)), np.zeros(9)
        self.dish = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "dish")
        self.xaxis, self.xmat = self.chain.xaxis, self.chain.xmat

    def evaluate(self, qpos_b, qvel_b, q, qd):
        """MuJoCo's ``M`` (9×9) and bias ``c`` (9) of the balanced chain, and what the imbalance
        adds to them (zeros without it) at the base state and the joint state; arrays owned by
        the model."""
        c = self.chain
        c.evaluate(qpos_b, qvel_b, q, qd)
        if self.twin is not None:
            t = self.twin
            t.evaluate(qpos_b, qvel_b, q, qd)
            np.subtract(t.M, c.M, out=self.dM)
            np.subtract(t.cg, c.cg, out=self.dcg)
        return c.M, c.cg, self.dM, self.dcg

    def torque(self, qpos_b, qvel_b, qacc_b, q, qd, qdd) -> np.ndarray:
        """Inverse dynamics with this model's terms: ``Mjj q̈ + h`` [N·m] (3), the joint torque
        that gives ``q̈`` at that state, friction aside."""
        M, cg, dM, dcg = self.evaluate(qpos_b, qvel_b, q, qd)
        Mjj, h = np.empty((3, 3)), np.empty(3)
        _effective(M, cg, dM, dcg, np.ascontiguousarray(qacc_b, dtype=float), self.xaxis,
                   self.xmat, self.terms.gyroscopic, self.terms.cross_axis, Mjj, h)
        return Mjj @ np.asarray(qdd, dtype=float) + h

    def joint_axes(self) -> np.ndarray:
        """The joint axes (rows) in vehicle axes at the last :meth:`evaluate`."""
        return self.xaxis[1:4] @ self.xmat.reshape(3, 3)

    def dish_rotation(self, qpos_b, q) -> np.ndarray:
        """``R_world_dish`` of MuJoCo's ``dish`` site at a base pose and joint angles."""
        d = self.data
        d.qpos[:7], d.qpos[7:] = qpos_b, q
        mujoco.mj_kinematics(self.model, d)
        return d.site_xmat[self.dish].reshape(3, 3).copy()


def _friction_args(params, law, dt):
    p = np.asarray(params, dtype=float)
    Tc, Ts = p[:, P_TC], p[:, P_TS]
    vband = 2.0 * (Ts + Tc) * dt / p[:, P_J] if has_stiction(law) else np.zeros(3)
    return np.ascontiguousarray(np.stack([p[:, P_B], Tc, Ts, p[:, P_WIDTH], vband]))


def simulate_multibody(model: MovingBaseModel, base: BaseMotion, tau, params, law, q0, qd0, *,
                       resync=None):
    """RK4 (the SISO model's integrator and step ``base.dt``) of the joints on the prescribed
    base; ``tau`` (steps, 3) held over each step and saturated as the SISO plant does;
    ``params`` the packed SISO axis parameters (friction, limits). Returns ``(q, qd)``, row
    ``k`` the state at ``t = k·dt`` (row 0 the initial state).

    ``resync``: ``(every, q_ref, qd_ref)`` restarts the state from the reference rows every
    ``every`` steps (open-loop prediction over a horizon instead of over the whole run)."""
    tau = np.asarray(tau, dtype=float)
    steps, h = tau.shape[0], base.dt
    if steps > base.steps:
        raise ParameterError(f"tau: {steps} steps, the base motion has {base.steps}")
    fr, t_kill = _friction_args(params, law, h), _KILL_STEPS * h
    u_all = np.clip(tau, -np.asarray(params)[:, P_TMAX], np.asarray(params)[:, P_TMAX])
    gyro, cross = model.terms.gyroscopic, model.terms.cross_axis
    q_out, v_out = np.empty((steps + 1, 3)), np.empty((steps + 1, 3))
    q, v = np.array(q0, dtype=float), np.array(qd0, dtype=float)
    q_out[0], v_out[0] = q, v
    a1, a2, a3, a4 = (np.empty(3) for _ in range(4))
    qpos, qvel, qacc = base.qpos, base.qvel, base.qacc
    evaluate, xaxis, xmat = model.evaluate, model.xaxis, model.xmat

    every = resync[0] if resync is not None else 0
    for k in range(steps):
        if every and k % every == 0:
            q, v = np.array(resync[1][k], dtype=float), np.array(resync[2][k], dtype=float)
        u = u_all[k]
        i = 2 * k
        M, cg, dM, dcg = evaluate(qpos[i], qvel[i], q, v)
        _stage(M, cg, dM, dcg, qacc[i], xaxis, xmat, u, v, gyro, cross, law, fr, t_kill, a1)
        v2 = v + 0.5 * h * a1
        M, cg, dM, dcg = evaluate(qpos[i + 1], qvel[i + 1], q + 0.5 * h * v, v2)
        _stage(M, cg, dM, dcg, qacc[i + 1], xaxis, xmat, u, v2, gyro, cross, law, fr, t_kill, a2)
        v3 = v + 0.5 * h * a2
        M, cg, dM, dcg = evaluate(qpos[i + 1], qvel[i + 1], q + 0.5 * h * v2, v3)
        _stage(M, cg, dM, dcg, qacc[i + 1], xaxis, xmat, u, v3, gyro, cross, law, fr, t_kill, a3)
        v4 = v + h * a3
        M, cg, dM, dcg = evaluate(qpos[i + 2], qvel[i + 2], q + h * v3, v4)
        _stage(M, cg, dM, dcg, qacc[i + 2], xaxis, xmat, u, v4, gyro, cross, law, fr, t_kill, a4)
        q = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        q_out[k + 1], v_out[k + 1] = q, v
    return q_out, v_out


@nb.njit(cache=True)
def _siso_run(law, pp, dt, dh, coupling, mean_alpha, tau, imbalanced, bodies, mount, rpy, accel,
              omega, alpha, x, q_out, v_out):
    """The closed loop's plant step (:mod:`workbench.sim.loop`, rigid axes) without the loop."""
    for k in range(tau.shape[0]):
        _, z0, z1, z2 = chain_frames(dh, 0, x[0], x[1], x[2])
        t_imb = (0.0, 0.0, 0.0)
        if imbalanced:
            t_imb = imbalance_torques(dh, x[0], x[1], x[2], rpy[k], accel[k], omega[k],
                                      alpha[k], mount, bodies)
        for a in range(3):
            al = 0.0
            if coupling:
                z = z0 if a == 0 else (z1 if a == 1 else z2)
                al = z[0] * mean_alpha[k, 0] + z[1] * mean_alpha[k, 1] + z[2] * mean_alpha[k, 2]
            u = net_torque(tau[k, a], pp[a, P_TMAX], pp[a, P_J], al) + t_imb[a]
            x[a], x[3 + a] = step_axis(law, x[a], x[3 + a], u, pp[a, P_J], pp[a, P_B],
                                       pp[a, P_TC], pp[a, P_TS], pp[a, P_WIDTH], dt)
        for a in range(3):
            q_out[k + 1, a] = x[a]
            v_out[k + 1, a] = x[3 + a]


def simulate_siso(plant, base: BaseMotion, tau, q0, qd0):
    """The scenario's SISO plant (a built :class:`~workbench.models.antenna.Plant`, rigid axes)
    driven by ``tau`` (steps, 3) on the base: the same step as the closed loop's, the base
    coupling ``J_i·z_i(q_k)·ᾱ_k`` with the step's mean acceleration ``ᾱ_k`` held over the step
    and the imbalance torques at the step's start. Returns ``(q, qd)`` as
    :func:`simulate_multibody`."""
    tau = np.ascontiguousarray(tau, dtype=float)
    steps = tau.shape[0]
    if steps > base.steps:
        raise ParameterError(f"tau: {steps} steps, the base motion has {base.steps}")
    x = np.concatenate([np.asarray(q0, dtype=float), np.asarray(qd0, dtype=float)])
    q_out, v_out = np.empty((steps + 1, 3)), np.empty((steps + 1, 3))
    q_out[0], v_out[0] = x[:3], x[3:]
    even = slice(0, 2 * steps, 2)
    c = np.ascontiguousarray
    _siso_run(plant.law, c(plant.params), base.dt, plant.dh_array, bool(plant.coupling),
              c(base.step_mean_alpha()[:steps]), tau, plant.has_imbalance, c(plant.imbalance),
              c(plant.mount), c(base.rpy[even]), c(base.qacc[even, :3]), c(base.qvel[even, 3:]),
              c(base.qacc[even, 3:]), x, q_out, v_out)
    return q_out, v_out
