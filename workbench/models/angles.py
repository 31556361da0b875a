"""The one angle wrap of the project: into (−π, π], the shorter way round.

Every error and increment of an angle (an estimate against the truth, a reference against a
measurement, a heading) goes through :func:`wrap` (compiled, scalars) or :func:`wrap_angle`
(numpy, arrays): one convention, so the loop's running error sums, the logged errors and the
controllers agree at ±π (π stays π, −π becomes π). An angle already in range is returned as it is,
bit for bit: ``π − ((π − x) mod 2π)`` would round away the low bits of a small error.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: the one cache mechanism)


@nb.njit(cache=True, inline="always")
def atan2_fast(y, x):
    """``math.atan2(y, x)`` to within an ulp or two, at half its cost or less on the loop's
    arguments: ``atan(y/x)``, shifted by ±π when ``x < 0``, while the ratio is finite; libm's
    ``atan2`` otherwise (``x = 0``, infinities, NaN). The signs of zeros are ``atan2``'s. The
    per-step kinematics (inverse kinematics, pointing error, Euler angles of an estimate) call it
    several times a step, where glibc's ``atan2`` costs 20–25 ns and ``atan`` 9–15 ns."""
    if x > 0.0:
        r = y / x
        if abs(r) < math.inf:
            return math.atan(r)
    elif x < 0.0:
        r = y / x
        if abs(r) < math.inf:
            return math.atan(r) + math.copysign(math.pi, y)
    return math.atan2(y, x)


@nb.njit(cache=True, inline="always")
def wrap(x):
    """``x`` shifted by whole turns into (−π, π] (``x`` itself when already there)."""
    if -math.pi < x <= math.pi:
        return x
    m = math.pi - x
    return math.pi - (m - 2.0 * math.pi * math.floor(m / (2.0 * math.pi)))


def wrap_angle(x):
    """:func:`wrap` of an array.

    Parameters
    ----------
    x : array_like
        Angles [rad].

    Returns
    -------
    ndarray
        ``x`` shifted by whole turns into (−π, π]; π stays π and −π becomes π.
    """
    x = np.asarray(x, dtype=float)
    inside = (x > -np.pi) & (x <= np.pi)
    return np.where(inside, x, np.pi - np.mod(np.pi - x, 2.0 * np.pi))
