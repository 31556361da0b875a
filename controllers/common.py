"""What the controllers share: config keys, input lookup, the axis model, small compiled helpers.

Inputs come from the bus, found at build time by name and handed to the kernels as offsets in
their int parameters (so no kernel bakes a bus offset into its machine code):

- the joint reference ``Q_REF`` (written by the tracker before the controller runs),
- the joint angles: the estimator's ``angle_<axis>`` (``angle_source = "estimator"``), an encoder
  sensor (``"encoder"``), or the plant truth ``q`` (``"truth"``: an ideal sensor, for design
  studies only); ``"auto"`` takes the estimator if one is configured, else the encoder.

Every controller writes the saturated torque to ``TAU_CMD`` and its own slot ``controller``.

The reference rates for feed-forward come from a critically damped second-order filter on
``Q_REF`` (``reference_filter_hz``), discretised exactly (ZOH): it gives ``q̇_ref`` and ``q̈_ref``
without differentiating the tracker's noise twice, at the price of a lag of ``2/ω_f``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench import AXES
from workbench.components import Input, Output
from workbench.components.schema import NonNegative, Positive, Section
from workbench.errors import WorkbenchError
from workbench.models.angles import wrap

PerAxis = Positive | tuple[Positive, Positive, Positive]
"""One value for every axis, or three (azimuth, cross-level, elevation)."""
PerAxisOrZero = NonNegative | tuple[NonNegative, NonNegative, NonNegative]


class ControllerBase(Section):
    """Keys every controller has."""

    rate_hz: Positive = 1000.0  # a whole fraction of the plant rate
    latency_s: NonNegative = 0.0  # command → plant delay, a whole number of plant steps
    angle_source: Literal["auto", "estimator", "encoder", "truth"] = "auto"
    encoder: str = "encoder"  # the encoder sensor's name (angle_source "encoder"/"auto")


def per_axis(value, n: int = 3) -> np.ndarray:
    """A scalar or a 3-tuple config value as a float array (3,)."""
    arr = np.asarray(value, dtype=float)
    return np.full(n, float(arr)) if arr.ndim == 0 else arr.copy()


@dataclass(frozen=True)
class AxisModel:
    """The linear model of one axis a controller is designed on: ``J θ̈ + b θ̇ = τ``.

    Viscous friction ``b`` is kept; Coulomb friction ``coulomb`` is left out of the linear model
    (it is a relay, not a gain: the integrator and the optional compensation deal with it).
    ``T`` is the controller period and ``delay_s`` the command latency (``Model.latency`` plant
    steps), both part of the sampled model the designs and reports use.
    """

    J: float
    b: float
    T: float
    delay_s: float = 0.0
    tau_max: float = math.inf
    coulomb: float = 0.0
    name: str = ""


def axis_models(params, T: float, delay_s: float) -> list[AxisModel]:
    """The three axis models of packed plant parameters ``params`` (3, 6) (J, b, Tc, Ts, width,
    tau_max per axis)."""
    p = np.asarray(params, dtype=float)
    return [AxisModel(float(p[a, 0]), float(p[a, 1]), T, delay_s, float(p[a, 5]), float(p[a, 2]),
                      AXES[a]) for a in range(3)]


def timing(cfg, ctx) -> tuple[int, float, int]:
    """(plant steps per update, controller period [s], latency in plant steps)."""
    every = ctx.every(cfg.rate_hz, "controller.rate_hz")
    return every, every * ctx.dt, ctx.steps(cfg.latency_s, what="controller.latency_s")


def has_estimator(ctx) -> bool:
    """Whether the scenario's estimator gives per-axis angles and rates."""
    return ctx.has("estimator:angle") and ctx.has("estimator:rate")


IDEAL_ANGLES = 'controller.angle_source = "truth": an ideal angle sensor (study mode)'


def angle_source(cfg, ctx, prefer: str = "estimator") -> str:
    """The signal of the 3 joint angles the controller feeds back (an input's source).

    ``prefer``: what ``"auto"`` takes when both an estimator and the encoder are there (a
    controller with its own Kalman filter wants the raw encoder)."""
    source = cfg.angle_source
    est = has_estimator(ctx)
    has_encoder = ctx.has(f"sensors.{cfg.encoder}")
    if source == "auto":
        if est and (prefer == "estimator" or not has_encoder):
            source = "estimator"
        elif has_encoder:
            source = "encoder"
        else:
            raise WorkbenchError("controller.angle_source: no estimator and no encoder sensor "
                                 f"{cfg.encoder!r} to feed back (add one, or set angle_source = "
                                 "\"truth\" for an ideal measurement)")
    if source == "estimator":
        if not est:
            raise WorkbenchError("controller.angle_source: \"estimator\" needs an [estimator] "
                                 "with per-axis angle estimates")
        return "estimator:angle"
    if source == "encoder":
        return f"sensors.{cfg.encoder}"
    return "q"


def estimator_rates(ctx) -> str:
    """The signal of the estimator's three ``rate_<axis>`` columns."""
    if not has_estimator(ctx):
        raise WorkbenchError("controller: rates from the estimator need an [estimator] with "
                             "per-axis rate estimates")
    return "estimator:rate"


REFERENCE = Input("reference", 3, "q_ref")
"""The joint reference every controller tracks (the tracker's ``q_ref``)."""
TORQUE = Output("torque", signal="tau_cmd")
"""The torque command every controller drives (``tau_cmd``, read by the plant after its latency)."""


# --------------------------------------------------------------------------------------------
# Reference filter: x1' = x2, x2' = ω²(r − x1) − 2ω·x2 (critically damped, unit DC gain).

def reference_filter(hz: float, T: float) -> np.ndarray:
    """ZOH transition matrix (row-major 4-vector) of the reference filter at period ``T``.

    With ``r`` held over a step the filter's equilibrium is ``x1 = r``, so in deviation
    coordinates ``d = x1 − r`` the input drops out: ``[d, x2]⁺ = Φ·[d, x2]``.
    """
    return _reference_filter(float(hz), float(T)).copy()


@functools.lru_cache(maxsize=64)
def _reference_filter(hz: float, T: float) -> np.ndarray:
    import control as ct

    w = 2.0 * math.pi * hz
    sys = ct.c2d(ct.ss([[0.0, 1.0], [-w * w, -2.0 * w]], [[0.0], [w * w]], np.eye(2),
                       np.zeros((2, 1))), T, "zoh")
    return np.ascontiguousarray(np.asarray(sys.A, dtype=float).ravel())


@nb.njit(cache=True, inline="always")
def clamp(v, limit):
    """``v`` saturated at ``±limit``."""
    return min(max(v, -limit), limit)


@nb.njit(cache=True, inline="always")
def filter_reference(phi, w, s, j, r):
    """Advance the reference filter state ``s[j:j+2]`` by one step with input ``r``.

    Returns ``(q̇_ref, q̈_ref)`` at the new state.
    """
    d = wrap(s[j] - r)
    x2 = s[j + 1]
    d1 = phi[0] * d + phi[1] * x2
    x2n = phi[2] * d + phi[3] * x2
    s[j] = r + d1
    s[j + 1] = x2n
    return x2n, -w * w * d1 - 2.0 * w * x2n


@nb.njit(cache=True, inline="always")
def friction_feedforward(mode, coulomb, width, rate):
    """Coulomb-friction compensation for the reference rate: 0 none, 1 ``sign``, 2 ``tanh``."""
    if mode == 1:
        if rate > 0.0:
            return coulomb
        if rate < 0.0:
            return -coulomb
        return 0.0
    if mode == 2:
        return coulomb * math.tanh(rate / width)
    return 0.0


FRICTION_MODES = {"none": 0, "sign": 1, "tanh": 2}
ANTI_WINDUP = {"none": 0, "back-calculation": 1, "conditional": 2}


class FeedforwardKeys(Section):
    """Reference feed-forward keys shared by ``pid`` and ``lqg``."""

    feedforward: bool = False  # τ_ff = J·q̈_ref + b·q̇_ref from the filtered reference
    friction_compensation: Literal["none", "sign", "tanh"] = "none"  # + T_c·sign(q̇_ref) …
    friction_width_rad_s: Positive = 0.01  # the tanh version's width
    reference_filter_hz: Positive = 20.0  # bandwidth of the filter that differentiates Q_REF


class ReferenceFilter:
    """Readable Python twin of :func:`filter_reference` (one axis)."""

    def __init__(self, hz: float, T: float, r0: float):
        self.phi = reference_filter(hz, T).reshape(2, 2)
        self.w = 2.0 * math.pi * hz
        self.x1, self.x2 = r0, 0.0

    def step(self, r: float) -> tuple[float, float]:
        """New reference ``r`` → ``(q̇_ref, q̈_ref)``."""
        d = wrap(self.x1 - r)
        d_new = self.phi[0, 0] * d + self.phi[0, 1] * self.x2
        self.x2 = self.phi[1, 0] * d + self.phi[1, 1] * self.x2
        self.x1 = r + d_new
        return self.x2, -self.w**2 * d_new - 2.0 * self.w * self.x2


def friction_compensation(mode: str, coulomb: float, width: float, rate: float) -> float:
    """Python twin of :func:`friction_feedforward`."""
    if mode == "sign":
        return coulomb * float(np.sign(rate))
    if mode == "tanh":
        return coulomb * math.tanh(rate / width)
    return 0.0


@dataclass
class DesignContext:
    """What a design report needs of a :class:`~workbench.sim.build.BuildContext` (no bus)."""

    plant: object  # workbench.sim.build.Plant
    dt: float
    plant_hz: float

    def every(self, rate_hz: float, what: str) -> int:
        from workbench.components.timebase import every

        return every(rate_hz, self.plant_hz, what)

    def steps(self, seconds: float, what: str) -> int:
        from workbench.components.timebase import whole_periods

        return whole_periods(seconds, self.dt, what, "plant steps")
