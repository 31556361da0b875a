"""Friction laws of the axis model ``J q̈ + b q̇ + T·f(q̇) = τ`` (paper eq. 2).

Four laws, each a name and an integer code (the code is what compiled kernels branch on):

``sign``
    eq. (2) literally: ``T·sign(q̇)`` with ``sign(0) = 0``. With a fixed-step solver an axis whose
    torque is below ``T`` cannot stick: its velocity hovers within about ``T·dt/J`` of zero and
    the axis creeps — what the paper's ode4 model does too.
``stick-slip``
    exact stiction: moving, the friction is ``T_c·sign(q̇)``; at rest, the axis stays at rest while
    ``|net torque| ≤ T_s`` (``T_s`` defaults to ``T_c``). Velocity zero crossings are located inside
    the step, so there is no chattering.
``tanh``
    smooth: ``T_c·tanh(q̇ / width)``.
``stribeck``
    static level above the Coulomb level: moving, ``sign(q̇)·(T_c + (T_s - T_c)·exp(-(q̇/v_s)²))``
    with Stribeck velocity ``v_s = width``; at rest it sticks like ``stick-slip`` up to ``T_s``.

The viscous term ``b·q̇`` is not part of the law; every law adds it.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.errors import ParameterError

SIGN = 0
TANH = 1
STICK_SLIP = 2
STRIBECK = 3

LAWS = {"sign": SIGN, "tanh": TANH, "stick-slip": STICK_SLIP, "stribeck": STRIBECK}
"""Name → code of every friction law."""

DEFAULT_LAW = "stick-slip"

DEFAULT_WIDTH = 1e-3
"""Default ``tanh`` width and Stribeck velocity [rad/s]."""


def law_code(name: str) -> int:
    """Integer code of the friction law called ``name``; a clear error for an unknown name."""
    try:
        return LAWS[name]
    except KeyError:
        raise ParameterError(
            f"friction: unknown law {name!r} (choose one of {', '.join(LAWS)})"
        ) from None


@nb.njit(cache=True, inline="always")
def has_stiction(law: int) -> bool:
    """True for the laws whose axes stick at rest (stick-slip events are located)."""
    return law == STICK_SLIP or law == STRIBECK


@nb.njit(cache=True, inline="always")
def kinetic_friction(law: int, v: float, s: float, Tc: float, Ts: float, width: float) -> float:
    """Friction torque (without the viscous part) on an axis moving at ``v``.

    ``s`` is the direction of motion (±1) that stiction laws keep fixed for a whole sliding
    segment, so that the RK4 stages of a step that crosses ``v = 0`` do not flip it; ``sign`` and
    ``tanh`` ignore it and use ``v`` itself.
    """
    if law == SIGN:
        # Branch-free: while an axis chatters the sign of v flips every step.
        return Tc * (np.float64(v > 0.0) - np.float64(v < 0.0))
    if law == TANH:
        return Tc * math.tanh(v / width)
    if law == STICK_SLIP:
        return s * Tc
    # STRIBECK
    r = v / width
    return s * (Tc + (Ts - Tc) * math.exp(-r * r))
