"""``pid``: a discrete PID per axis, compiled, with its readable Python reference.

Per axis, at the controller period ``T``, reference ``r`` (``Q_REF``), measured angle ``y``::

    e   = wrap(r − y)
    P   = K_p·(e − (1 − b_w)·wrap(r − y₀))        setpoint weight b_w (y₀: first measurement)
    D   = a·D − K_d/(T_f + T)·wrap(y − y_prev)     on the measurement, filter 1/(T_f s + 1)
    v   = P + I + D + τ_ff                         τ_ff = J·q̈_ref + b·q̇_ref (+ T_c·sign(q̇_ref))
    u   = sat(v, ±τ_max)                           the axis torque limit of the antenna
    I  += K_i·T·e + (T/T_t)·(u − v)                back-calculation (default), or
    I  += K_i·T·e  unless saturated and e pushes further (conditional integration), or plain

with ``a = T_f/(T_f + T)`` (backward Euler: stable for any ``T_f``). The setpoint weight acts on
the reference relative to the first measured angle, so an absolute azimuth of 3 rad does not bias
the P term; ``b_w = 1`` is the plain error PID. Gains are given (``kp_nm_per_rad`` …) or designed
at build time from ``design = {crossover_hz = …, phase_margin_deg = …}`` by loop shaping on the
sampled axis model (:func:`controllers.synthesis.design_pid`; Coulomb friction ignored).

Slot ``controller``: ``error_<axis>`` [rad], ``p_<axis>``, ``i_<axis>``, ``d_<axis>``,
``ff_<axis>`` [N·m] (the terms before saturation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from controllers.common import (
    ANTI_WINDUP,
    FRICTION_MODES,
    IDEAL_ANGLES,
    REFERENCE,
    TORQUE,
    ControllerBase,
    FeedforwardKeys,
    PerAxis,
    PerAxisOrZero,
    ReferenceFilter,
    angle_source,
    axis_models,
    clamp,
    design_models,
    filter_reference,
    friction_compensation,
    friction_feedforward,
    per_axis,
    reference_filter,
    timing,
    wrap,
)
from workbench import AXES
from workbench.components import CONTROLLERS, Fields, Input, Model, Output, Spec, step_kernel
from workbench.components.schema import Fraction, Positive, Section

COLUMNS = tuple(f"{g}_{a}" for g in ("error", "p", "i", "d", "ff") for a in AXES)
Margin = Annotated[float, Field(gt=0, lt=90)]


class PidDesign(Section):
    """Loop-shaping specification of the ``pid`` gains (per axis or one for all)."""

    crossover_hz: PerAxis = 8.0  # loop-gain crossover, not the closed-loop −3 dB bandwidth
    phase_margin_deg: Margin | tuple[Margin, Margin, Margin] = 50.0
    integral_ratio: Annotated[float, Field(ge=0, lt=1)] = 0.2  # ω_i/ω_c; 0: PD


class PidConfig(ControllerBase, FeedforwardKeys):
    """Discrete PID per axis (see :mod:`controllers.pid`). Give the gains, or ``design``, or
    neither (then the default ``design``)."""

    type: Literal["pid"] = "pid"
    kp_nm_per_rad: PerAxis | None = None
    ki_nm_per_rad_s: PerAxisOrZero | None = None
    kd_nms_per_rad: PerAxisOrZero | None = None
    design: PidDesign | None = None
    derivative_filter_hz: Positive | None = None  # default: 10× crossover (≤ rate/5), or 100
    b_weight: Fraction = 1.0  # setpoint weight on the P term
    anti_windup: Literal["back-calculation", "conditional", "none"] = "back-calculation"
    tracking_time_s: Positive | None = None  # back-calculation T_t; default √(T_i·T_d), or T_i

    @model_validator(mode="after")
    def _gains_or_design(self):
        given = [k for k in ("kp_nm_per_rad", "ki_nm_per_rad_s", "kd_nms_per_rad")
                 if getattr(self, k) is not None]
        if given and self.design is not None:
            raise ValueError("give either the gains or design, not both")
        if given and self.kp_nm_per_rad is None:
            raise ValueError("kp_nm_per_rad is needed with explicit gains")
        return self


@dataclass(frozen=True)
class PidLaw:
    """Everything the PID runs with (per-axis arrays of 3)."""

    T: float
    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray
    tf: np.ndarray
    b_weight: float
    tracking_time: np.ndarray
    tau_max: np.ndarray
    J: np.ndarray
    b: np.ndarray
    coulomb: np.ndarray
    anti_windup: str
    feedforward: bool
    friction: str
    friction_width: float
    reference_filter_hz: float


def pid_gains(cfg: PidConfig, models):
    """Per-axis :class:`~controllers.synthesis.PidGains`: the given ones, or designed."""
    from controllers.synthesis import PidGains, design_pid

    if cfg.kp_nm_per_rad is not None:
        kp = per_axis(cfg.kp_nm_per_rad)
        ki = per_axis(cfg.ki_nm_per_rad_s or 0.0)
        kd = per_axis(cfg.kd_nms_per_rad or 0.0)
        tf = 1.0 / (2.0 * math.pi * (cfg.derivative_filter_hz or 100.0))
        return [PidGains(kp[a], ki[a], kd[a], tf) for a in range(3)]
    spec = cfg.design or PidDesign()
    fc, pm = per_axis(spec.crossover_hz), per_axis(spec.phase_margin_deg)
    return [design_pid(m, fc[a], pm[a], spec.integral_ratio, cfg.derivative_filter_hz)
            for a, m in enumerate(models)]


def pid_law(cfg: PidConfig, params, dt: float, every: int, latency: int,
            models=None) -> PidLaw:
    """The law of ``cfg`` on the plant ``params`` (3, 6) at plant step ``dt``, designed on
    ``models`` (default: the axes with the computation delay alone; a build passes
    :func:`~controllers.common.design_models`, with the measurement chain)."""
    T = every * dt
    if models is None:
        models = axis_models(params, T, latency * dt)
    g = pid_gains(cfg, models)
    kp, ki, kd = (np.array([getattr(x, k) for x in g]) for k in ("kp", "ki", "kd"))
    tf = np.array([x.tf for x in g])
    if cfg.tracking_time_s is not None:
        tt = np.full(3, cfg.tracking_time_s)
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            ti = np.where(ki > 0, kp / ki, np.inf)
            tt = np.where(kd > 0, np.sqrt(ti * kd / kp), ti)
    p = np.asarray(params, dtype=float)
    return PidLaw(T, kp, ki, kd, tf, cfg.b_weight, tt, p[:, 5].copy(), p[:, 0].copy(),
                  p[:, 1].copy(), p[:, 2].copy(), cfg.anti_windup, cfg.feedforward,
                  cfg.friction_compensation, cfg.friction_width_rad_s, cfg.reference_filter_hz)


AXIS = Fields(kp=1, kit=1, bw=1, ad=1, bd=1, awg=1, tmax=1, J=1, b=1, coulomb=1, width=1)
"""Per-axis parameters: K_p, K_i·T, setpoint weight, derivative filter a and K_d/(T_f + T), the
back-calculation gain T/T_t, τ_max, and J, b, T_c, the tanh width of the feed-forward."""
AXIS_STATE = Fields(integ=1, deriv=1, y_prev=1, origin=1, ref1=1, ref2=1)
"""Per-axis state: integrator, derivative, previous y, origin y₀, reference filter (x1, x2)."""
SPEC = Spec(params=Fields(T=1, phi=4, wf=1, axes=3 * AXIS.size),
            state=Fields(init=1, axes=3 * AXIS_STATE.size),
            ints=Fields(anti_windup=1, feedforward=1, friction=1),
            inputs=(REFERENCE, Input("angle", 3, "estimator:angle")),
            outputs=(Output(columns=COLUMNS, unit={"error": "rad", "p": "N·m", "i": "N·m", "d": "N·m",
                                                   "ff": "N·m"}, diagnostic=True), TORQUE))
"""Parameters: T, the reference filter's Φ (4) and ω_f, then :data:`AXIS` per axis."""
P, S, I = SPEC.P, SPEC.S, SPEC.I
A, AS = AXIS.at, AXIS_STATE.at
NFA, NSA = AXIS.size, AXIS_STATE.size


def law_params(law: PidLaw) -> dict:
    """The float parameters of the compiled law, by field."""
    axes = []
    for a in range(3):
        tf = law.tf[a]
        # no integral action, no integrator: back-calculation alone would leave a bias behind
        awg = law.T / law.tracking_time[a] if (law.ki[a] > 0 and
                                               np.isfinite(law.tracking_time[a])) else 0.0
        axes.append(AXIS.pack({"kp": law.kp[a], "kit": law.ki[a] * law.T, "bw": law.b_weight,
                               "ad": tf / (tf + law.T), "bd": law.kd[a] / (tf + law.T),
                               "awg": awg, "tmax": law.tau_max[a], "J": law.J[a], "b": law.b[a],
                               "coulomb": law.coulomb[a], "width": law.friction_width}))
    return {"T": law.T, "phi": reference_filter(law.reference_filter_hz, law.T),
            "wf": 2.0 * math.pi * law.reference_filter_hz, "axes": np.concatenate(axes)}


@step_kernel
def pid_step(f, i, s, bus, k):
    """Runner step of ``pid``: three independent axes."""
    first = s[S.init] == 0.0
    phi = f[P.phi:P.phi + 4]
    for a in range(3):
        p = P.axes + a * NFA
        q = S.axes + a * NSA
        r = bus[i[I.reference] + a]
        y = bus[i[I.angle] + a]
        if first:
            s[q + AS.integ], s[q + AS.deriv], s[q + AS.y_prev], s[q + AS.origin] = 0.0, 0.0, y, y
            s[q + AS.ref1], s[q + AS.ref2] = r, 0.0
        rd, rdd = filter_reference(phi, f[P.wf], s, q + AS.ref1, r)
        ff = 0.0
        if i[I.feedforward] == 1:
            ff = f[p + A.J] * rdd + f[p + A.b] * rd
        ff += friction_feedforward(i[I.friction], f[p + A.coulomb], f[p + A.width], rd)
        e = wrap(r - y)
        Pt = f[p + A.kp] * (e - (1.0 - f[p + A.bw]) * wrap(r - s[q + AS.origin]))
        D = f[p + A.ad] * s[q + AS.deriv] - f[p + A.bd] * wrap(y - s[q + AS.y_prev])
        integ = s[q + AS.integ]
        i_term = integ
        v = Pt + integ + D + ff
        u = clamp(v, f[p + A.tmax])
        if i[I.anti_windup] == 1:
            integ += f[p + A.kit] * e + f[p + A.awg] * (u - v)
        elif i[I.anti_windup] == 2:
            if u == v or e * v < 0.0:
                integ += f[p + A.kit] * e
        else:
            integ += f[p + A.kit] * e
        s[q + AS.integ], s[q + AS.deriv], s[q + AS.y_prev] = integ, D, y
        bus[i[I.torque] + a] = u
        o = i[I.out]
        bus[o + a], bus[o + 3 + a], bus[o + 6 + a] = e, Pt, i_term
        bus[o + 9 + a], bus[o + 12 + a] = D, ff
    s[S.init] = 1.0


class PidReference:
    """The readable reference of :func:`pid_step`: one textbook PID object per axis."""

    class Axis:
        def __init__(self, law: PidLaw, a: int):
            self.law, self.a = law, a
            self.I = self.D = 0.0
            self.y_prev = self.origin = 0.0  # the first measurement, set by the first step
            self.ref: ReferenceFilter | None = None  # made by the first step

        def step(self, r: float, y: float) -> tuple[float, dict]:
            law, a, T = self.law, self.a, self.law.T
            if self.ref is None:
                self.y_prev = self.origin = y
                self.ref = ReferenceFilter(law.reference_filter_hz, T, r)
            rate, accel = self.ref.step(r)
            ff = law.J[a] * accel + law.b[a] * rate if law.feedforward else 0.0
            ff += friction_compensation(law.friction, law.coulomb[a], law.friction_width, rate)
            e = wrap(r - y)
            P = law.kp[a] * (e - (1.0 - law.b_weight) * wrap(r - self.origin))
            tf = law.tf[a]
            self.D = (tf * self.D - law.kd[a] * wrap(y - self.y_prev)) / (tf + T)
            v = P + self.I + self.D + ff
            u = min(max(v, -law.tau_max[a]), law.tau_max[a])
            terms = {"error": e, "p": P, "i": self.I, "d": self.D, "ff": ff}
            if law.anti_windup == "back-calculation":
                tt = law.tracking_time[a]
                tracking = T / tt * (u - v) if law.ki[a] > 0 and np.isfinite(tt) else 0.0
                self.I += law.ki[a] * T * e + tracking
            elif law.anti_windup == "conditional":
                if u == v or e * v < 0.0:
                    self.I += law.ki[a] * T * e
            else:
                self.I += law.ki[a] * T * e
            self.y_prev = y
            return u, terms

    def __init__(self, law: PidLaw):
        self.axes = [self.Axis(law, a) for a in range(3)]

    def step(self, r, y) -> tuple[np.ndarray, dict]:
        """References and measured angles (3,) → torques (3,) and the slot's terms."""
        out = [ax.step(float(r[a]), float(y[a])) for a, ax in enumerate(self.axes)]
        terms = {k: np.array([o[1][k] for o in out]) for k in out[0][1]}
        return np.array([o[0] for o in out]), terms


def _flags(law: PidLaw) -> tuple[int, int, int]:
    return ANTI_WINDUP[law.anti_windup], int(law.feedforward), FRICTION_MODES[law.friction]


@CONTROLLERS.register("pid", PidConfig, SPEC, pid_step,
                      "discrete PID per axis (anti-windup, feed-forward)")
def build_pid(cfg: PidConfig, ctx) -> Model:
    every, _, latency = timing(cfg, ctx)
    source = angle_source(cfg, ctx)
    law = pid_law(cfg, ctx.plant.params, ctx.dt, every, latency, design_models(cfg, ctx, source))
    aw, ff, fric = _flags(law)
    return Model(params=law_params(law),
                 ints={"anti_windup": aw, "feedforward": ff, "friction": fric},
                 every=every, latency=latency, sources={"angle": source},
                 ideal=IDEAL_ANGLES if source == "q" else None)


def report(cfg: PidConfig, ctx):
    """Per-axis ``(gains dict, [LoopReport], extra)`` for ``workbench design``: the loop on the
    measured angle (its sensors and estimator), broken at the plant input."""
    from controllers.report import pid_report
    from controllers.synthesis import PidGains

    every, T, latency = timing(cfg, ctx)
    models = design_models(cfg, ctx, angle_source(cfg, ctx))
    law = pid_law(cfg, ctx.plant.params, ctx.dt, every, latency, models)
    ref_hz = cfg.reference_filter_hz if cfg.feedforward else None
    out = []
    for a, m in enumerate(models):
        g = PidGains(law.kp[a], law.ki[a], law.kd[a], law.tf[a])
        gains = {"kp_nm_per_rad": g.kp, "ki_nm_per_rad_s": g.ki, "kd_nms_per_rad": g.kd,
                 "derivative_filter_hz": 1.0 / (2 * math.pi * g.tf),
                 "tracking_time_s": float(law.tracking_time[a])}
        loop = pid_report(m, g, law.b_weight, ref_hz)
        out.append((gains, [loop], {"model": m, "input": loop}))
    return out
