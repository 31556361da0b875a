"""Rigid-body parameter set of the 3-axis antenna, from which both plant models are generated.

A :class:`Mechanism` is a serial chain of three :class:`Body` objects — azimuth, cross-level,
elevation (the order of :data:`workbench.AXES`) — each hinged to its parent, plus the per-axis
viscous (``b``) and Coulomb (``T``) friction of the paper's eq. (2) and the gravity vector.

* :mod:`workbench.models.plant.multibody` turns it into a MuJoCo model (the full rigid-body reference);
* :func:`siso_inertias` reduces it to the three axis inertias ``J_i`` of the 3×SISO model: the paper
  (§3) lets each ``J_i`` "account for the rest of the bodies connected to it", i.e. the composite
  inertia about joint axis ``i`` of everything distal of that joint, at the home pose.

Conventions: every body frame is aligned with its parent's at the home pose (``q = 0``), which is
how the paper's SimMechanics model gives its axes (in World, at home). So a body is placed by a
translation only, and vectors given "in the body frame" equal world vectors at home.

This module needs numpy only (no MuJoCo), so it is cheap to import.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from workbench.errors import ParameterError

__all__ = ["Body", "Mechanism", "paper_tab1", "siso_inertias", "validate", "home_frames"]

_ARRAY_SHAPES = {"inertia": (3, 3), "com": (3,), "joint_axis": (3,), "joint_pos": (3,)}


def _frozen_array(value, shape) -> np.ndarray:
    # Read-only float copies: the dataclasses are frozen, and an array field that the caller can
    # still mutate behind our back would defeat that (and the hash used for model caching).
    arr = np.array(value, dtype=float)
    if shape is not None and arr.ndim == 0:
        arr = np.full(shape, float(arr))
    arr.setflags(write=False)
    return arr


def _to_array(where: str, value, shape) -> np.ndarray:
    try:
        return _frozen_array(value, shape)
    except (TypeError, ValueError):
        raise ParameterError(f"{where}: must be numeric, got {value!r}") from None


class _ArrayEq:
    """Value equality and hashing for frozen dataclasses holding numpy arrays.

    The generated ``__eq__`` would compare arrays elementwise (an ambiguous truth value) and the
    generated ``__hash__`` would fail on them; compare and hash the exact float bytes instead.
    """

    def _key(self):
        return tuple(
            (v.shape, v.tobytes()) if isinstance(v, np.ndarray) else v
            for v in (getattr(self, f.name) for f in dataclasses.fields(self))
        )

    def __eq__(self, other):
        return type(other) is type(self) and self._key() == other._key()

    def __hash__(self):
        return hash(self._key())


@dataclass(frozen=True, eq=False)
class Body(_ArrayEq):
    """One rigid body of the chain and the hinge that carries it.

    Parameters
    ----------
    name : str
        Body (and joint, and actuator) name, e.g. ``"azimuth"``.
    mass : float
        Mass [kg].
    inertia : array_like, shape (3, 3)
        Inertia tensor about the body's centre of mass, in body axes [kg·m²].
    com : array_like, shape (3,)
        Centre of mass in the body frame [m].
    joint_axis : array_like, shape (3,)
        Hinge axis in the body frame (normalised on construction).
    joint_pos : array_like, shape (3,)
        Position of this body's frame (where its hinge sits) in the parent body's frame [m].
    """

    name: str
    mass: float
    inertia: np.ndarray
    com: np.ndarray
    joint_axis: np.ndarray
    joint_pos: np.ndarray

    def __post_init__(self):
        where = f"body {self.name!r}"
        try:
            object.__setattr__(self, "mass", float(self.mass))
        except (TypeError, ValueError):
            raise ParameterError(f"{where}.mass: must be a number, got {self.mass!r}") from None
        for field in _ARRAY_SHAPES:
            # A scalar position means "that value on every axis" (0 → at the origin).
            shape = _ARRAY_SHAPES[field] if field in ("com", "joint_pos") else None
            object.__setattr__(self, field, _to_array(f"{where}.{field}", getattr(self, field),
                                                      shape))
        axis = self.joint_axis
        norm = float(np.linalg.norm(axis)) if axis.shape == (3,) else 0.0
        if math.isfinite(norm) and norm > 0.0:
            object.__setattr__(self, "joint_axis", _frozen_array(axis / norm, None))
        # Values (zero axis, bad shapes, …) are checked by the Mechanism, which can name the
        # offending body by its index in the chain.


@dataclass(frozen=True, eq=False)
class Mechanism(_ArrayEq):
    """The antenna as a serial chain of three bodies plus per-axis friction.

    Parameters
    ----------
    bodies : tuple of 3 Body
        Azimuth, cross-level, elevation — each the child of the one before.
    gravity : array_like, shape (3,)
        Gravity in the world frame [m/s²].
    damping : array_like, shape (3,) or float
        Viscous friction ``b`` per axis [N·m·s].
    coulomb : array_like, shape (3,) or float
        Coulomb friction ``T`` per axis [N·m].

    Raises
    ------
    ParameterError
        If any parameter is out of range (see :func:`validate`).
    """

    bodies: tuple
    gravity: np.ndarray
    damping: np.ndarray
    coulomb: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "bodies", tuple(self.bodies))
        object.__setattr__(self, "gravity", _to_array("mechanism.gravity", self.gravity, None))
        for field in ("damping", "coulomb"):
            object.__setattr__(self, field, _to_array(f"mechanism.{field}", getattr(self, field),
                                                      (3,)))
        validate(self)

    @property
    def names(self) -> tuple[str, ...]:
        """Body names in chain order."""
        return tuple(b.name for b in self.bodies)


def _check(ok: bool, where: str, rule: str, value) -> None:
    if not ok:
        if isinstance(value, np.ndarray):
            value = value.tolist()
        raise ParameterError(f"{where}: {rule}, got {value!r}")


def validate(mech: Mechanism) -> Mechanism:
    """Check every parameter of ``mech``; return it unchanged if valid.

    Rules: three bodies with distinct non-empty names; masses > 0 and finite; inertias 3×3,
    finite, symmetric, positive definite and physically realisable (principal moments obey the
    triangle inequality ``A + B ≥ C``, which MuJoCo also enforces); axes non-zero; positions
    finite; gravity finite; damping and Coulomb friction ≥ 0 and finite.

    Raises
    ------
    ParameterError
        Naming the offending field, e.g. ``mechanism.bodies[1].mass: must be > 0, got -1.0``.
    """
    _check(len(mech.bodies) == 3, "mechanism.bodies", "must be 3 bodies (azimuth, cross_level, "
           "elevation)", len(mech.bodies))
    names = []
    for i, body in enumerate(mech.bodies):
        where = f"mechanism.bodies[{i}]"
        _check(isinstance(body, Body), where, "must be a Body", type(body).__name__)
        _check(isinstance(body.name, str) and body.name.strip() != "", f"{where}.name",
               "must be a non-empty string", body.name)
        _check(body.name not in names, f"{where}.name", "must be unique", body.name)
        names.append(body.name)
        _check(math.isfinite(body.mass) and body.mass > 0, f"{where}.mass", "must be > 0",
               body.mass)
        for field, shape in _ARRAY_SHAPES.items():
            arr = getattr(body, field)
            _check(arr.shape == shape, f"{where}.{field}", f"must have shape {shape}", arr.shape)
            _check(bool(np.all(np.isfinite(arr))), f"{where}.{field}", "must be finite", arr)
        inertia = body.inertia
        tol = 1e-12 * np.abs(inertia).max()
        _check(bool(np.allclose(inertia, inertia.T, rtol=1e-12, atol=tol)), f"{where}.inertia",
               "must be symmetric", inertia)
        moments = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
        _check(bool(moments[0] > 0), f"{where}.inertia", "must be positive definite", inertia)
        _check(bool(moments[0] + moments[1] >= moments[2] * (1 - 1e-9)), f"{where}.inertia",
               "principal moments must satisfy A + B >= C (no rigid body violates it)", moments)
        _check(bool(np.linalg.norm(body.joint_axis) > 0), f"{where}.joint_axis",
               "must be non-zero", body.joint_axis)
    _check(mech.gravity.shape == (3,) and bool(np.all(np.isfinite(mech.gravity))),
           "mechanism.gravity", "must be 3 finite values", mech.gravity)
    for field in ("damping", "coulomb"):
        arr = getattr(mech, field)
        _check(arr.shape == (3,), f"mechanism.{field}", "must be a scalar or 3 values", arr.shape)
        _check(bool(np.all(np.isfinite(arr)) and np.all(arr >= 0)), f"mechanism.{field}",
               "must be >= 0 and finite", arr)
    return mech


def paper_tab1() -> Mechanism:
    """The antenna of the paper's Tab. 1.

    ``T = 10`` N·m and ``b = 0.2`` N·m·s on every axis, gravity ``(0, -9.81, 0)``; three unit-mass
    bodies with ``eye(3)`` inertia and their CoM at their joint. The azimuth hinge is the world
    ``y`` axis; the cross-level hinge (``x``) sits at the azimuth body's CS2 ``(0, 0.4, 0)``; the
    elevation hinge (``z``) at the cross-level body's CS2 ``(0, 0, 0)``.
    """
    eye, zero, v = np.eye(3), np.zeros(3), np.array
    return Mechanism(
        bodies=(
            Body("azimuth", 1.0, eye, zero, v([0.0, 1.0, 0.0]), zero),
            Body("cross_level", 1.0, eye, zero, v([1.0, 0.0, 0.0]), v([0.0, 0.4, 0.0])),
            Body("elevation", 1.0, eye, zero, v([0.0, 0.0, 1.0]), zero),
        ),
        gravity=v([0.0, -9.81, 0.0]),
        damping=np.full(3, 0.2),
        coulomb=np.full(3, 10.0),
    )


def home_frames(mech: Mechanism) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics at the home pose ``q = 0``.

    Returns
    -------
    origins : ndarray, shape (3, 3)
        World position of each body frame (= its joint point), row per body.
    rotations : ndarray, shape (3, 3, 3)
        World orientation of each body frame (identity at home, kept for the general formula).
    """
    origins = np.zeros((3, 3))
    rotations = np.empty((3, 3, 3))
    p, R = np.zeros(3), np.eye(3)
    for k, body in enumerate(mech.bodies):
        # Child frame = parent frame translated by joint_pos; the hinge angle is 0 at home.
        p = p + R @ body.joint_pos
        origins[k], rotations[k] = p, R
    return origins, rotations


def siso_inertias(mech: Mechanism) -> np.ndarray:
    """SISO axis inertias ``J_i`` [kg·m²]: composite inertia about each joint axis at home.

    ``J_i = Σ_{k≥i} a_iᵀ (R_k I_k R_kᵀ + m_k (|r|² E − r rᵀ)) a_i`` with ``a_i`` the world axis of
    joint ``i`` and ``r`` the offset of body ``k``'s CoM from joint ``i``'s point — the inertia
    each SISO axis must carry so that it "accounts for the rest of the bodies connected to it"
    (paper §3). It equals the diagonal of the multibody mass matrix at ``q = 0``. Computed from the
    mechanism with numpy, independently of MuJoCo.

    Returns
    -------
    ndarray, shape (3,)
        For the paper's Tab. 1: ``(3, 2, 1)``.
    """
    origins, rotations = home_frames(mech)
    J = np.zeros(3)
    for i in range(3):
        a = rotations[i] @ mech.bodies[i].joint_axis
        for k in range(i, 3):
            body = mech.bodies[k]
            R = rotations[k]
            r = origins[k] + R @ body.com - origins[i]
            I_world = R @ body.inertia @ R.T + body.mass * (r @ r * np.eye(3) - np.outer(r, r))
            J[i] += a @ I_world @ a
    return J
