"""``lqg``: LQR with integral action and a Kalman filter per axis, designed with python-control.

Design model (per axis): ``J θ̈ + b θ̇ = τ`` — viscous friction kept, Coulomb friction ignored
(its compensation is the optional feed-forward) — with the integral state ``d∫e/dt = θ − r``:
states ``[∫e, θ, ω]``. It is sampled exactly at the controller period (``control.c2d``, ZOH),
the command latency appended as delay states, and the integrator discretised as the law runs it
(forward Euler). ``method = "dlqr"`` (default): ``control.dlqr`` on that discrete model with
weights ``Q·T``, ``R·T``; ``"lqr"``: ``control.lqr`` on the continuous model, the gain applied at
the sample rate. Weights: ``q = [q_∫e, q_θ, q_ω]`` (per axis rows allowed), ``r`` per axis;
defaults by Bryson's rule (0.03°·s, 0.3°, 30°/s; ``r = 1/τ_max²``).

Estimator (``observer``): ``"dlqe"`` — the stationary Kalman filter of ``control.dlqe`` on the
angle measurement (``angle_source = "auto"`` takes the encoder then, even with an estimator;
white torque disturbance ``torque_noise_nm`` per sample, angle noise ``angle_noise_deg``), run
as measurement update ``x̂ = x̂⁻ + M·(y − θ̂⁻)`` then prediction ``x̂⁻ ← Φx̂ + Γu`` with the
saturated command (``L = Φ·M`` is dlqe's predictor gain); or
``"estimator"`` — the estimator package's ``angle_<axis>``/``rate_<axis>``.

Law: ``u = sat(−K·[∫e, wrap(θ̂ − r), ω̂ − q̇_ref, delays…] + τ_ff, ±τ_max)``; the integrator
integrates the measured angle error and stops while the output saturates (``anti_windup =
"conditional"``). Slot ``controller``: ``angle_<axis>``, ``rate_<axis>`` (the state estimates, which
the runner scores against the truth with ``dlqe``), ``error_<axis>``, ``integral_<axis>``
[rad·s], ``ff_<axis>`` [N·m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from controllers.common import (
    FRICTION_MODES,
    IDEAL_ANGLES,
    REFERENCE,
    TORQUE,
    ControllerBase,
    FeedforwardKeys,
    PerAxis,
    ReferenceFilter,
    angle_source,
    axis_models,
    clamp,
    design_models,
    estimator_rates,
    filter_reference,
    friction_compensation,
    friction_feedforward,
    per_axis,
    reference_filter,
    timing,
    wrap,
)
from workbench import AXES
from workbench.components import (
    CONTROLLERS,
    Fields,
    Input,
    Model,
    Output,
    Scored,
    Spec,
    step_kernel,
)
from workbench.components.schema import NonNegative, Positive, rad

COLUMNS = tuple(f"{g}_{a}" for g in ("angle", "rate", "error", "integral", "ff") for a in AXES)
Weights = tuple[NonNegative, NonNegative, NonNegative]
BRYSON_Q = (1.0 / rad(0.03) ** 2, 1.0 / rad(0.3) ** 2, 1.0 / rad(30.0) ** 2)


class LqgConfig(ControllerBase, FeedforwardKeys):
    """LQR + Kalman filter per axis (see :mod:`controllers.lqg`)."""

    type: Literal["lqg"] = "lqg"
    q: Weights | tuple[Weights, Weights, Weights] = BRYSON_Q  # diag weights [∫e, θ, ω]
    r: PerAxis | None = None  # torque weight [1/(N·m)²]; default 1/τ_max² (1/100 unlimited)
    method: Literal["dlqr", "lqr"] = "dlqr"
    observer: Literal["dlqe", "estimator"] = "dlqe"
    angle_noise_deg: Positive = 0.002  # σ of the angle measurement (16-bit encoder ≈ 0.0016°)
    torque_noise_nm: Positive = 1.0  # σ of the white disturbance torque per controller sample
    anti_windup: Literal["conditional", "none"] = "conditional"


@dataclass(frozen=True)
class LqgLaw:
    T: float
    designs: list  # LqgDesign per axis
    tau_max: np.ndarray
    J: np.ndarray
    b: np.ndarray
    coulomb: np.ndarray
    observer: str
    anti_windup: str
    feedforward: bool
    friction: str
    friction_width: float
    reference_filter_hz: float

    @property
    def n(self) -> int:
        """Plant-model states per axis (θ, ω and the latency's delay states)."""
        return self.designs[0].phi.shape[0]


def weights(cfg: LqgConfig, params) -> tuple[np.ndarray, np.ndarray]:
    """``q`` (3 axes × 3) and ``r`` (3) of the config, defaults filled in."""
    q = np.asarray(cfg.q, dtype=float)
    q = np.tile(q, (3, 1)) if q.ndim == 1 else q
    if cfg.r is not None:
        r = per_axis(cfg.r)
    else:
        tmax = np.asarray(params, dtype=float)[:, 5]
        r = np.where(np.isfinite(tmax), 1.0 / np.where(np.isfinite(tmax), tmax, 1.0) ** 2, 0.01)
    return q, r


def lqg_law(cfg: LqgConfig, params, dt: float, every: int, latency: int,
            models=None) -> LqgLaw:
    """The law of ``cfg``: LQR on the axis with its computation delay (the regulator's model;
    the sensor chain of ``models`` is not a state of it), Kalman filter on the angle."""
    from controllers.synthesis import design_lqg

    T = every * dt
    q, r = weights(cfg, params)
    if models is None:
        models = axis_models(params, T, latency * dt)
    designs = [design_lqg(m, q[a], r[a], rad(cfg.angle_noise_deg), cfg.torque_noise_nm,
                          cfg.method) for a, m in enumerate(models)]
    p = np.asarray(params, dtype=float)
    return LqgLaw(T, designs, p[:, 5].copy(), p[:, 0].copy(), p[:, 1].copy(), p[:, 2].copy(),
                  cfg.observer, cfg.anti_windup, cfg.feedforward, cfg.friction_compensation,
                  cfg.friction_width_rad_s, cfg.reference_filter_hz)


SPEC = Spec(params=Fields(T=1, phi=4, wf=1), state=Fields(init=1),
            ints=Fields(n=1, observer=1, anti_windup=1, feedforward=1, friction=1),
            inputs=(REFERENCE, Input("angle", 3, "sensors.{encoder}"),
                    Input("rate", 3, "estimator:rate", optional=True)),
            outputs=(Output(columns=COLUMNS, unit={"angle": "rad", "rate": "rad/s", "error": "rad",
                                                   "integral": "rad·s", "ff": "N·m"}, diagnostic=True),
                     TORQUE),
            scored=(Scored("angle", "q", angle=True), Scored("rate", "qd")))
"""Parameters: T, the reference filter's Φ (4) and ω_f, then per axis a block of
:func:`axis_floats` ``(n)``: K (n+1), M (n), Φ (n×n), Γ (n), τ_max, J, b, T_c, width — ``n`` the
plant-model states (θ, ω and the latency's delay states), known only once designed. State: an
initialised flag, then per axis ∫e, the reference filter (x1, x2), x̂⁻ (n), x̂ (n). ``observer``:
0 ``dlqe``, 1 the estimator's rates. Scored: the state estimates, with ``dlqe``."""
P, S, I = SPEC.P, SPEC.S, SPEC.I
AXES0, S0 = SPEC.params.size, SPEC.state.size


def axis_floats(n: int) -> int:
    return (n + 1) + n + n * n + n + 5


def pack(law: LqgLaw) -> tuple[dict, np.ndarray]:
    """The declared float parameters and the per-axis blocks after them."""
    blocks = []
    for a, d in enumerate(law.designs):
        blocks.append(np.concatenate([d.K, d.M, d.phi.ravel(), d.gamma,
                                      [law.tau_max[a], law.J[a], law.b[a], law.coulomb[a],
                                       law.friction_width]]))
    return ({"T": law.T, "phi": reference_filter(law.reference_filter_hz, law.T),
             "wf": 2.0 * math.pi * law.reference_filter_hz}, np.concatenate(blocks))


@step_kernel
def lqg_step(f, i, s, bus, k):
    """Runner step of ``lqg``: Kalman update, LQR law, saturation, prediction; per axis."""
    n = i[I.n]
    nf = (n + 1) + n + n * n + n + 5
    ns = 3 + 2 * n
    first = s[S.init] == 0.0
    phi_r = f[P.phi:P.phi + 4]
    for a in range(3):
        p = AXES0 + a * nf
        K = f[p:p + n + 1]
        M = f[p + n + 1:p + 2 * n + 1]
        Phi = f[p + 2 * n + 1:p + 2 * n + 1 + n * n]
        Gam = f[p + 2 * n + 1 + n * n:p + 3 * n + 1 + n * n]
        c = p + 3 * n + 1 + n * n
        tmax, J, b, Tc, width = f[c], f[c + 1], f[c + 2], f[c + 3], f[c + 4]
        q = S0 + a * ns
        xp = s[q + 3:q + 3 + n]
        xf = s[q + 3 + n:q + 3 + 2 * n]
        r = bus[i[I.reference] + a]
        y = bus[i[I.angle] + a]
        if first:
            s[q], s[q + 1], s[q + 2] = 0.0, r, 0.0
            for j in range(n):
                xp[j] = 0.0
            xp[0] = y
        rd, rdd = filter_reference(phi_r, f[P.wf], s, q + 1, r)
        if i[I.observer] == 0:
            nu = wrap(y - xp[0])
            for j in range(n):
                xf[j] = xp[j] + M[j] * nu
        else:
            for j in range(n):
                xf[j] = xp[j]
            xf[0] = y
            xf[1] = bus[i[I.rate] + a]
        e = wrap(xf[0] - r)
        v = -K[0] * s[q] - K[1] * e - K[2] * (xf[1] - rd)
        for j in range(2, n):
            v -= K[j + 1] * xf[j]
        ff = 0.0
        if i[I.feedforward] == 1:
            ff = J * rdd + b * rd
        ff += friction_feedforward(i[I.friction], Tc, width, rd)
        v += ff
        u = clamp(v, tmax)
        integral = s[q]
        e_meas = wrap(y - r)
        if i[I.anti_windup] == 0 or u == v or e_meas * v > 0.0:
            s[q] = integral + f[P.T] * e_meas
        for j in range(n):  # prediction x̂⁻ = Φ x̂ + Γ u
            acc = Gam[j] * u
            for m in range(n):
                acc += Phi[j * n + m] * xf[m]
            xp[j] = acc
        bus[i[I.torque] + a] = u
        o = i[I.out]
        bus[o + a], bus[o + 3 + a], bus[o + 6 + a] = xf[0], xf[1], -e
        bus[o + 9 + a], bus[o + 12 + a] = integral, ff
    s[S.init] = 1.0


def state_size(n: int) -> int:
    return S0 + 3 * (3 + 2 * n)


class LqgReference:
    """Readable reference of :func:`lqg_step`, in matrix notation per axis."""

    def __init__(self, law: LqgLaw):
        self.law = law
        self.x_I = np.zeros(3)
        self.x_pred = None
        self.ref = None

    def step(self, r, y, rate=None):
        """References, measured angles (and the estimator's rates with ``observer =
        "estimator"``) → torques (3,) and the slot's terms."""
        law, T, n = self.law, self.law.T, self.law.n
        if self.x_pred is None:
            self.x_pred = [np.r_[y[a], np.zeros(n - 1)] for a in range(3)]
            self.ref = [ReferenceFilter(law.reference_filter_hz, T, r[a]) for a in range(3)]
        u = np.zeros(3)
        terms = {k: np.zeros(3) for k in ("angle", "rate", "error", "integral", "ff")}
        for a, d in enumerate(law.designs):
            rd, rdd = self.ref[a].step(r[a])
            if law.observer == "dlqe":
                x_hat = self.x_pred[a] + d.M * wrap(y[a] - self.x_pred[a][0])
            else:
                x_hat = self.x_pred[a].copy()
                x_hat[0], x_hat[1] = y[a], rate[a]
            err = x_hat.copy()
            err[0] = wrap(x_hat[0] - r[a])
            err[1] = x_hat[1] - rd
            ff = law.J[a] * rdd + law.b[a] * rd if law.feedforward else 0.0
            ff += friction_compensation(law.friction, law.coulomb[a], law.friction_width, rd)
            v = -(d.K @ np.r_[self.x_I[a], err]) + ff
            u[a] = min(max(v, -law.tau_max[a]), law.tau_max[a])
            for key, val in (("angle", x_hat[0]), ("rate", x_hat[1]), ("error", -err[0]),
                             ("integral", self.x_I[a]), ("ff", ff)):
                terms[key][a] = val
            e_meas = wrap(y[a] - r[a])
            if law.anti_windup == "none" or u[a] == v or e_meas * v > 0.0:
                self.x_I[a] += T * e_meas
            self.x_pred[a] = d.phi @ x_hat + d.gamma * u[a]
        return u, terms


def _sources(cfg: LqgConfig, ctx) -> tuple[str, str | None]:
    """The angle (and, with the estimator as observer, the rate) the law reads."""
    dlqe = cfg.observer == "dlqe"
    angle = angle_source(cfg, ctx, prefer="encoder" if dlqe else "estimator")
    return angle, None if dlqe else estimator_rates(ctx)


@CONTROLLERS.register("lqg", LqgConfig, SPEC, lqg_step,
                      "LQR with integral action + Kalman filter (python-control)")
def build_lqg(cfg: LqgConfig, ctx) -> Model:
    every, _, latency = timing(cfg, ctx)
    dlqe = cfg.observer == "dlqe"
    angle, rate = _sources(cfg, ctx)
    law = lqg_law(cfg, ctx.plant.params, ctx.dt, every, latency,
                  design_models(cfg, ctx, angle, rate))
    params, blocks = pack(law)
    return Model(params=params, params_tail=blocks,
                 ints={"n": law.n, "observer": 0 if dlqe else 1,
                       "anti_windup": 0 if cfg.anti_windup == "none" else 1,
                       "feedforward": int(cfg.feedforward),
                       "friction": FRICTION_MODES[cfg.friction_compensation]},
                 state_tail=np.zeros(state_size(law.n) - S0), every=every, latency=latency,
                 sources={"angle": angle, "rate": rate},
                 ideal=IDEAL_ANGLES if angle == "q" else None, scored=None if dlqe else ())


def report(cfg: LqgConfig, ctx):
    """Per-axis ``(gains dict, [LoopReport …], extra)`` for ``workbench design``."""
    from controllers.report import lqg_reports

    every, T, latency = timing(cfg, ctx)
    models = design_models(cfg, ctx, *_sources(cfg, ctx))
    law = lqg_law(cfg, ctx.plant.params, ctx.dt, every, latency, models)
    out = []
    for a, m in enumerate(models):
        d = law.designs[a]
        gains = {"K": d.K.tolist(), "kalman_M": d.M.tolist(), "method": d.method,
                 "regulator_poles_hz": _hz(d.poles, T),
                 "observer_poles_hz": _hz(d.observer_poles, T)}
        loops = lqg_reports(m, d, cfg.observer == "dlqe", cfg.reference_filter_hz,
                            cfg.feedforward)
        out.append((gains, loops, {"model": m, "input": loops[-1]}))
    return out


def _hz(z, T) -> list[float]:
    return [float(abs(np.log(complex(p))) / (2 * math.pi * T)) if p != 0 else float("inf")
            for p in np.asarray(z)]
