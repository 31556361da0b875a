"""``cascade``: inertial rate loop inside, pointing loop outside — the usual SOTM architecture.

Per axis, at the controller period ``T``::

    e      = wrap(r − θ̂)                                position error on the estimated angles
    ω_ref  = sat(K_p·e + I_p + ω_ff, ±rate_limit)        outer P (or PI) → rate reference
    e_ω    = ω_ref − ω_m                                 ω_m: measured joint rate
    v      = K_v·e_ω + I_v ;  u = sat(v, ±τ_max)         inner PI → torque
    I_v   += K_vi·T·e_ω + (T/T_t)(u − v)                 back-calculation anti-windup
    I_p   += K_pi·T·e   while neither loop saturates     conditional integration

The rate ``ω_m`` (``rate_source``) is the estimator's ``rate_<axis>`` (``"auto"`` when an
estimator is configured), or the joint rate reconstructed from the dish gyro and the base gyro
(``"gyro"``: ``R_vd·ω_dish − ω_base = Σ z_j q̇_j`` at the measured angles,
:func:`workbench.models.kinematics_nb.joint_rates`), or the truth ``q̇`` (``"truth"``).

Vehicle-rate feed-forward. With a base gyro, ``ω_m`` is the rate *relative* to the vehicle, so
the loop alone would let the dish turn with the vehicle until the position loop notices. The
feed-forward ``ω_ff = −Z(θ̂)⁻¹·ω_base`` (``Z``: the joint axes in the vehicle frame) is the joint
rate that cancels the vehicle's rotation exactly — the axes are not orthogonal (the cross-level
axis is tilted 45°), so this is the solve through the joint axes, not the three projections
``z_j·ω_base``. Then ``e_ω = ω_ref − Z⁻¹R_vd·ω_dish``: the inner loop holds the dish inertially
still, the outer loop only corrects pointing. ``feedforward``: ``"auto"`` = ``"vehicle"`` when the
rate is relative and a base gyro is there, else ``"none"`` (without a base gyro the measured rate
is already inertial: feeding anything forward would count the vehicle twice); ``"reference"``
feeds ``q̇_ref`` (filtered derivative of ``Q_REF``) forward instead; ``"tracker"`` feeds the
tracker's own reference rate (``tracker:rate``: with an attitude estimator, the joint rates that
keep the boresight on the line of sight, from the estimated vehicle rate — the two pointing degrees
of freedom, where ``"vehicle"`` asks the dish to hold its whole attitude while the inverse
kinematics keeps cross-level at 0). ``"auto"`` picks ``"tracker"`` when the tracker has such a
rate (``[tracking] attitude = "estimators.<name>"``) and the joint rates are relative.

Gains: given, or designed at build time from ``design = {rate_crossover_hz, rate_phase_margin_deg,
position_crossover_hz}`` (:func:`controllers.synthesis.design_cascade`).

Slot ``controller``: ``error_<axis>`` [rad], ``rate_ref_<axis>``, ``rate_<axis>`` (the measured
rate used), ``rate_ff_<axis>`` [rad/s], ``torque_i_<axis>`` (rate integrator) [N·m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from controllers.common import (
    IDEAL_ANGLES,
    REFERENCE,
    TORQUE,
    ControllerBase,
    PerAxis,
    PerAxisOrZero,
    ReferenceFilter,
    angle_source,
    axis_models,
    clamp,
    estimator_rates,
    filter_reference,
    has_estimator,
    per_axis,
    plant_transmission,
    reference_filter,
    timing,
    wrap,
)
from workbench import AXES
from workbench.components import CONTROLLERS, Fields, Input, Model, Output, Spec, step_kernel
from workbench.components.schema import Positive, Section, rad
from workbench.errors import WorkbenchError
from workbench.models.kinematics_nb import DH_SIZE, chain_frames, solve_axes

COLUMNS = tuple(f"{g}_{a}" for g in ("error", "rate_ref", "rate", "rate_ff", "torque_i")
                for a in AXES)
Margin = Annotated[float, Field(gt=0, lt=90)]
FF_MODES = {"none": 0, "vehicle": 1, "reference": 2, "tracker": 3}


class CascadeDesign(Section):
    """Loop-shaping specification of the ``cascade`` gains."""

    rate_crossover_hz: PerAxis = 40.0
    rate_phase_margin_deg: Margin | tuple[Margin, Margin, Margin] = 60.0
    position_crossover_hz: PerAxis = 8.0
    position_integral_ratio: Annotated[float, Field(ge=0, lt=1)] = 0.0  # ω_i/ω_p; 0: P
    # Rate-loop filters on the rate error (designed in, compiled as biquads; docs/transmission.md):
    # a notch at notch_hz ("auto": the transmission's dominant resonance), a 2nd-order low-pass
    notch_hz: PerAxis | Literal["auto"] | None = None
    notch_depth_db: Annotated[float, Field(gt=0, le=60)] = 20.0  # attenuation at the centre
    notch_width: Annotated[float, Field(gt=0, le=2)] = 0.5  # −3 dB band / centre frequency
    lowpass_hz: PerAxis | None = None
    lowpass_damping: Annotated[float, Field(gt=0, le=2)] = 0.7


class CascadeConfig(ControllerBase):
    """Rate PI on the (inertial) gyro rate inside a position loop (:mod:`controllers.cascade`)."""

    type: Literal["cascade"] = "cascade"
    position_gain_per_s: PerAxis | None = None  # K_p [rad/s per rad]
    position_integral_per_s2: PerAxisOrZero | None = None  # K_pi
    rate_gain_nms_per_rad: PerAxis | None = None  # K_v [N·m per rad/s]
    rate_integral_nm_per_rad: PerAxisOrZero | None = None  # K_vi [N·m per rad of ∫e_ω dt]
    design: CascadeDesign | None = None
    rate_source: Literal["auto", "estimator", "gyro", "truth"] = "auto"
    gyro: str = "gyro"  # the dish gyro (rate_source "gyro")
    base_gyro: str | None = None  # default: the estimator's, else the one base-mounted gyro
    feedforward: Literal["auto", "tracker", "vehicle", "reference", "none"] = "auto"
    reference_filter_hz: Positive = 20.0
    # bound on ω_ref (slewing during acquisition); an axis's [antenna.limits] rate_limit_deg_s
    # bounds it too (the lesser)
    rate_limit_deg_s: Positive | None = None
    tracking_time_s: Positive | None = None  # rate-integrator back-calculation; default K_v/K_vi

    @model_validator(mode="after")
    def _gains_or_design(self):
        keys = ("position_gain_per_s", "position_integral_per_s2", "rate_gain_nms_per_rad",
                "rate_integral_nm_per_rad")
        given = [k for k in keys if getattr(self, k) is not None]
        if given and self.design is not None:
            raise ValueError("give either the gains or design, not both")
        if given and (self.position_gain_per_s is None or self.rate_gain_nms_per_rad is None):
            raise ValueError("explicit gains need position_gain_per_s and rate_gain_nms_per_rad")
        return self


@dataclass(frozen=True)
class CascadeLaw:
    """Everything the cascade runs with (per-axis arrays of 3)."""

    T: float
    kp: np.ndarray
    kpi: np.ndarray
    kv: np.ndarray
    kvi: np.ndarray
    tracking_time: np.ndarray
    tau_max: np.ndarray
    rate_limit: np.ndarray  # per axis: the bound on ω_ref [rad/s] (inf: none)
    feedforward: str  # resolved: none / vehicle / reference
    reference_filter_hz: float
    filters: tuple = ((), (), ())  # per axis: the rate loop's biquads (b0, b1, b2, a1, a2)


MAX_FILTERS = 2
"""Biquads of the compiled rate loop per axis (a notch and a low-pass)."""


def rate_filters(spec: CascadeDesign, model) -> tuple:
    """The rate loop's biquads of one axis from the design section: the notch (``notch_hz``,
    ``"auto"``: at the resonance of the model's transmission that stands highest above the rigid
    body, :func:`~controllers.synthesis.dominant_resonance`), then the low-pass."""
    from controllers.synthesis import dominant_resonance, lowpass_biquad, notch_biquad

    a = AXES.index(model.name) if model.name in AXES else 0
    nyquist = 0.5 / model.T
    out = []
    if spec.notch_hz is not None:
        if spec.notch_hz == "auto":
            hz = dominant_resonance(model)
            if math.isnan(hz):
                raise WorkbenchError('controller.design.notch_hz: "auto" places the notch at the '
                                     "transmission's resonance; this antenna has no "
                                     "[antenna.transmission]")
        else:
            hz = per_axis(spec.notch_hz)[a]
        if not hz < nyquist:
            raise WorkbenchError(f"controller.design.notch_hz: {hz:g} Hz ({model.name}) is not "
                                 f"below the controller's Nyquist frequency {nyquist:g} Hz")
        out.append(notch_biquad(hz, spec.notch_depth_db, spec.notch_width, model.T))
    if spec.lowpass_hz is not None:
        hz = per_axis(spec.lowpass_hz)[a]
        if not hz < nyquist:
            raise WorkbenchError(f"controller.design.lowpass_hz: {hz:g} Hz ({model.name}) is not "
                                 f"below the controller's Nyquist frequency {nyquist:g} Hz")
        out.append(lowpass_biquad(hz, spec.lowpass_damping, model.T))
    return tuple(out)


def cascade_gains(cfg: CascadeConfig, models):
    """Per-axis :class:`~controllers.synthesis.CascadeGains`: the given ones, or designed (on
    ``models``: with the transmission when the antenna has one, and the rate loop's filters)."""
    from controllers.synthesis import CascadeGains, design_cascade

    if cfg.position_gain_per_s is not None:
        v = [per_axis(getattr(cfg, k) or 0.0) for k in
             ("position_gain_per_s", "position_integral_per_s2", "rate_gain_nms_per_rad",
              "rate_integral_nm_per_rad")]
        return [CascadeGains(*(x[a] for x in v)) for a in range(3)]
    spec = cfg.design or CascadeDesign()
    fv, pm, fp = (per_axis(x) for x in (spec.rate_crossover_hz, spec.rate_phase_margin_deg,
                                        spec.position_crossover_hz))
    return [design_cascade(m, fv[a], pm[a], fp[a], spec.position_integral_ratio,
                           rate_filters(spec, m))
            for a, m in enumerate(models)]


def cascade_law(cfg: CascadeConfig, params, dt: float, every: int, latency: int,
                feedforward: str, transmission=None, axis_rate_limit=None) -> CascadeLaw:
    """The law's parameters; ``transmission``: the plant's packed table (the design sees it);
    ``axis_rate_limit``: the axes' ``rate_limit_deg_s`` of ``[antenna.limits]`` (3, ``None``
    where unset): ω_ref's bound is the lesser of it and ``rate_limit_deg_s``."""
    T = every * dt
    g = cascade_gains(cfg, axis_models(params, T, latency * dt, transmission=transmission))
    kp, kpi, kv, kvi = (np.array([getattr(x, k) for x in g]) for k in ("kp", "kpi", "kv", "kvi"))
    if cfg.tracking_time_s is not None:
        tt = np.full(3, cfg.tracking_time_s)
    else:
        with np.errstate(divide="ignore"):
            tt = np.where(kvi > 0, kv / np.where(kvi > 0, kvi, 1.0), np.inf)
    limit = np.full(3, math.inf if cfg.rate_limit_deg_s is None else rad(cfg.rate_limit_deg_s))
    for a, value in enumerate(axis_rate_limit or (None,) * 3):
        if value is not None:
            limit[a] = min(limit[a], rad(value))
    return CascadeLaw(T, kp, kpi, kv, kvi, tt, np.asarray(params)[:, 5].astype(float), limit,
                      feedforward, cfg.reference_filter_hz, tuple(x.filters for x in g))


AXIS = Fields(kp=1, kpit=1, kv=1, kvit=1, awg=1, tmax=1, rate_limit=1, bq=5 * MAX_FILTERS)
"""Per-axis parameters: K_p, K_pi·T, K_v, K_vi·T, the back-calculation gain T/T_t, τ_max, the
bound on ω_ref and the rate loop's biquads (b0, b1, b2, a1, a2 each; identity when unused)."""
AXIS_STATE = Fields(ip=1, iv=1, ref1=1, ref2=1, bqs=2 * MAX_FILTERS)
"""Per-axis state: the position and rate integrators, the reference filter (x1, x2), the biquads'
states (transposed direct form II); the kinematics live in registers (no scratch)."""
SPEC = Spec(params=Fields(T=1, phi=4, wf=1, dh=DH_SIZE, axes=3 * AXIS.size),
            state=Fields(init=1, axes=3 * AXIS_STATE.size),
            ints=Fields(feedforward=1, filters=1),
            inputs=(REFERENCE, Input("angle", 3, "estimator:angle"),
                    Input("rate", 3, "estimator:rate", optional=True),
                    Input("gyro", 3, "sensors.{gyro}", optional=True),
                    Input("base", 3, "sensors.{base_gyro}", optional=True),
                    Input("tracker_rate", 3, "", optional=True)),
            outputs=(Output(columns=COLUMNS, unit={"error": "rad", "rate": "rad/s", "torque_i": "N·m"},
                            diagnostic=True), TORQUE))
"""Inputs: the measured joint rate (``rate``, or reconstructed from the dish ``gyro``), the base
gyro (absent: −1)."""
P, S, I = SPEC.P, SPEC.S, SPEC.I
A, AS = AXIS.at, AXIS_STATE.at
NFA, NSA = AXIS.size, AXIS_STATE.size


def law_params(law: CascadeLaw, dh_array) -> dict:
    """The float parameters of the compiled law, by field."""
    axes = []
    for a in range(3):
        awg = law.T / law.tracking_time[a] if (law.kvi[a] > 0 and
                                               np.isfinite(law.tracking_time[a])) else 0.0
        bq = np.tile([1.0, 0.0, 0.0, 0.0, 0.0], MAX_FILTERS)
        for j, c in enumerate(law.filters[a]):
            bq[5 * j:5 * j + 5] = c
        axes.append(AXIS.pack({"kp": law.kp[a], "kpit": law.kpi[a] * law.T, "kv": law.kv[a],
                               "kvit": law.kvi[a] * law.T, "awg": awg, "tmax": law.tau_max[a],
                               "rate_limit": law.rate_limit[a], "bq": bq}))
    return {"T": law.T, "phi": reference_filter(law.reference_filter_hz, law.T),
            "wf": 2.0 * math.pi * law.reference_filter_hz, "dh": dh_array,
            "axes": np.concatenate(axes)}


@step_kernel
def cascade_step(f, i, s, bus, k):
    """Runner step of ``cascade``."""
    first = s[S.init] == 0.0
    ang = i[I.angle]
    t0, t1, t2 = bus[ang], bus[ang + 1], bus[ang + 2]
    theta = (t0, t1, t2)
    base = i[I.base]
    wb0, wb1, wb2 = 0.0, 0.0, 0.0
    if base >= 0:
        wb0, wb1, wb2 = bus[base], bus[base + 1], bus[base + 2]
    rate = (0.0, 0.0, 0.0)
    ff = (0.0, 0.0, 0.0)
    if i[I.rate] >= 0:
        rate = (bus[i[I.rate]], bus[i[I.rate] + 1], bus[i[I.rate] + 2])
    if i[I.rate] < 0 or i[I.feedforward] == 1:  # the joint axes at the measured angles are needed
        R, z0, z1, z2 = chain_frames(f, P.dh, t0, t1, t2)
        if i[I.rate] < 0:  # R_vd·ω_dish − ω_base = Σ z_j q̇_j
            g = i[I.gyro]
            w0, w1, w2 = bus[g], bus[g + 1], bus[g + 2]
            rate = solve_axes(z0, z1, z2, R[0] * w0 + R[1] * w1 + R[2] * w2 - wb0,
                              R[3] * w0 + R[4] * w1 + R[5] * w2 - wb1,
                              R[6] * w0 + R[7] * w1 + R[8] * w2 - wb2)
        if i[I.feedforward] == 1:  # the joint rates that cancel the vehicle's rotation
            ff = solve_axes(z0, z1, z2, -wb0, -wb1, -wb2)
    phi = f[P.phi:P.phi + 4]
    for a in range(3):
        p = P.axes + a * NFA
        q = S.axes + a * NSA
        r = bus[i[I.reference] + a]
        if first:
            s[q + AS.ip], s[q + AS.iv], s[q + AS.ref1], s[q + AS.ref2] = 0.0, 0.0, r, 0.0
            for j in range(2 * MAX_FILTERS):
                s[q + AS.bqs + j] = 0.0
        rd, _ = filter_reference(phi, f[P.wf], s, q + AS.ref1, r)
        if i[I.feedforward] == 2:
            ff_a = rd
        elif i[I.feedforward] == 3:
            ff_a = bus[i[I.tracker_rate] + a]
        else:
            ff_a = ff[a]
        e = wrap(r - theta[a])
        w_free = f[p + A.kp] * e + s[q + AS.ip] + ff_a
        w_ref = clamp(w_free, f[p + A.rate_limit])
        e_w = w_ref - rate[a]
        if i[I.filters] != 0:  # the rate loop's biquads (transposed direct form II)
            for j in range(MAX_FILTERS):
                c = p + A.bq + 5 * j
                z = q + AS.bqs + 2 * j
                y = f[c] * e_w + s[z]
                s[z] = f[c + 1] * e_w - f[c + 3] * y + s[z + 1]
                s[z + 1] = f[c + 2] * e_w - f[c + 4] * y
                e_w = y
        i_v = s[q + AS.iv]
        v = f[p + A.kv] * e_w + i_v
        u = clamp(v, f[p + A.tmax])
        s[q + AS.iv] = i_v + f[p + A.kvit] * e_w + f[p + A.awg] * (u - v)
        if u == v and w_ref == w_free:
            s[q + AS.ip] += f[p + A.kpit] * e
        bus[i[I.torque] + a] = u
        o = i[I.out]
        bus[o + a], bus[o + 3 + a], bus[o + 6 + a] = e, w_ref, rate[a]
        bus[o + 9 + a], bus[o + 12 + a] = ff_a, i_v
    s[S.init] = 1.0


class CascadeReference:
    """Readable reference of :func:`cascade_step`, kinematics through :mod:`workbench.models.kinematics`
    (numpy frames, ``np.linalg.solve``) rather than the compiled Cramer's rule."""

    def __init__(self, law: CascadeLaw, dh):
        self.law, self.dh = law, dh
        self.Ip = np.zeros(3)
        self.Iv = np.zeros(3)
        self.ref = None
        self.bq = [[[0.0, 0.0] for _ in f] for f in law.filters]  # the biquads' states

    def joint_rates(self, theta, omega_dish, omega_base) -> np.ndarray:
        """Solve ``Z·q̇ = R_vd·ω_dish − ω_base`` (``Z``: joint axes as columns)."""
        from workbench.models.kinematics import fkine, joint_frames

        Z = joint_frames(theta, self.dh)[:3, :3, 2].T
        R = fkine(theta, self.dh)[:3, :3]
        return np.linalg.solve(Z, R @ np.asarray(omega_dish) - np.asarray(omega_base))

    def step(self, r, theta, rate=None, gyro=None, base=None, tracker_rate=None):
        """One update: reference, measured angles, and either the measured joint ``rate`` or the
        raw ``gyro`` (dish) and optional ``base`` gyro (and the tracker's reference rate for the
        ``"tracker"`` feed-forward); returns torques (3,) and slot terms."""
        law = self.law
        if self.ref is None:
            self.ref = [ReferenceFilter(law.reference_filter_hz, law.T, r[a]) for a in range(3)]
        if rate is None:
            rate = self.joint_rates(theta, gyro, np.zeros(3) if base is None else base)
        if law.feedforward == "vehicle":
            ff = self.joint_rates(theta, np.zeros(3), base)
        elif law.feedforward == "tracker":
            ff = np.array(tracker_rate, dtype=float)
        else:
            ff = np.zeros(3)
        u, terms = np.zeros(3), {k: np.zeros(3) for k in
                                 ("error", "rate_ref", "rate", "rate_ff", "torque_i")}
        for a in range(3):
            rd, _ = self.ref[a].step(r[a])
            if law.feedforward == "reference":
                ff[a] = rd
            e = wrap(r[a] - theta[a])
            w_free = law.kp[a] * e + self.Ip[a] + ff[a]
            w_ref = min(max(w_free, -law.rate_limit[a]), law.rate_limit[a])
            e_w = w_ref - rate[a]
            for (b0, b1, b2, a1, a2), z in zip(law.filters[a], self.bq[a], strict=True):
                y = b0 * e_w + z[0]
                z[0], z[1] = b1 * e_w - a1 * y + z[1], b2 * e_w - a2 * y
                e_w = y
            v = law.kv[a] * e_w + self.Iv[a]
            u[a] = min(max(v, -law.tau_max[a]), law.tau_max[a])
            for key, val in (("error", e), ("rate_ref", w_ref), ("rate", rate[a]),
                             ("rate_ff", ff[a]), ("torque_i", self.Iv[a])):
                terms[key][a] = val
            tt = law.tracking_time[a]
            tracking = law.T / tt * (u[a] - v) if law.kvi[a] > 0 and np.isfinite(tt) else 0.0
            self.Iv[a] += law.kvi[a] * law.T * e_w + tracking
            if u[a] == v and w_ref == w_free:
                self.Ip[a] += law.kpi[a] * law.T * e
        return u, terms


def _base_gyro(cfg: CascadeConfig, ctx, rate_source: str) -> str | None:
    """The base gyro the rate and the feed-forward use (consistently), or ``None``."""
    sensors = ctx.scenario.config.sensors or {}
    est_cfg = ctx.scenario.config.estimator
    if rate_source == "estimator":
        est_base = getattr(est_cfg, "base_gyro", None)
        if cfg.base_gyro is not None and cfg.base_gyro != est_base:
            raise WorkbenchError(f"controller.base_gyro: the estimator's rates are relative to "
                                 f"{est_base!r}, not {cfg.base_gyro!r}; they must agree")
        return est_base
    if cfg.base_gyro is not None:
        return cfg.base_gyro
    if rate_source == "truth":
        return None
    bases = [n for n, s in sensors.items()
             if getattr(s, "type", "") == "gyro" and getattr(s, "mount", "") == "base"]
    return bases[0] if len(bases) == 1 else None


def _inputs(cfg: CascadeConfig, ctx):
    """Resolve rate source, base rate and feed-forward: the inputs' sources, the feed-forward mode,
    the rate source, and why the law reads the truth (or ``None``)."""
    rate_source = cfg.rate_source
    if rate_source == "auto":
        rate_source = "estimator" if has_estimator(ctx) else "gyro"
    base_name = _base_gyro(cfg, ctx, rate_source)
    base = None if base_name is None else f"sensors.{base_name}"
    relative = rate_source == "truth" or base is not None
    ideal = None
    if rate_source == "truth":
        ideal = 'controller.rate_source = "truth": ideal joint-rate sensors (study mode)'
        if base is None:
            base = "vehicle_omega"  # ideal sensors all round: the vehicle's true rate
    rate, gyro = None, None
    if rate_source == "estimator":
        rate = estimator_rates(ctx)
    elif rate_source == "truth":
        rate = "qd"
    else:
        gyro_cfg = ctx.sensor_config(cfg.gyro)
        if gyro_cfg is not None and getattr(gyro_cfg, "mount", "dish") != "dish":
            raise WorkbenchError(f"controller.gyro: sensor {cfg.gyro!r} must be mounted on the "
                                 f"dish")
        gyro = f"sensors.{cfg.gyro}"
    ff = cfg.feedforward
    tracking = ctx.scenario.config.tracking
    los_rate = tracking is not None and "." in tracking.attitude  # an attitude estimator's rate
    if ff == "auto":
        if relative and base is not None:
            ff = "tracker" if los_rate else "vehicle"
        else:
            ff = "none"
    if ff in ("vehicle", "tracker") and not (relative and base is not None):
        raise WorkbenchError(f"controller.feedforward: \"{ff}\" needs a base gyro and joint "
                             f"rates relative to the vehicle (a base gyro in the rate source)")
    if ff == "tracker" and not los_rate:
        raise WorkbenchError("controller.feedforward: \"tracker\" needs a tracker with an "
                             "attitude estimator ([tracking] attitude = \"estimators.<name>\")")
    tracker_rate = "tracker:rate" if ff == "tracker" else None
    return ({"rate": rate, "gyro": gyro, "base": base, "tracker_rate": tracker_rate}, ff,
            rate_source, ideal)


@CONTROLLERS.register("cascade", CascadeConfig, SPEC, cascade_step,
                      "inertial rate PI inside a position loop, vehicle-rate feed-forward")
def build_cascade(cfg: CascadeConfig, ctx) -> Model:
    every, _, latency = timing(cfg, ctx)
    angle = angle_source(cfg, ctx)
    sources, ff, _, ideal = _inputs(cfg, ctx)
    limits = ctx.scenario.config.antenna.limits
    law = cascade_law(cfg, ctx.plant.params, ctx.dt, every, latency, ff,
                      plant_transmission(ctx.plant),
                      None if limits is None else
                      [None if lim is None else lim.rate_limit_deg_s for lim in limits.axes()])
    if angle == "q":
        ideal = IDEAL_ANGLES if ideal is None else f"{IDEAL_ANGLES}; {ideal}"
    return Model(params=law_params(law, ctx.plant.dh_array),
                 ints={"feedforward": FF_MODES[ff], "filters": int(any(law.filters))},
                 every=every, latency=latency, sources={"angle": angle, **sources}, ideal=ideal)


def report(cfg: CascadeConfig, ctx):
    """Per-axis ``(gains dict, [LoopReport rate, LoopReport position])``."""
    from controllers.report import cascade_reports
    from controllers.synthesis import CascadeGains

    every, T, latency = timing(cfg, ctx)
    trans = plant_transmission(ctx.plant)
    law = cascade_law(cfg, ctx.plant.params, ctx.dt, every, latency, "none", trans)
    out = []
    for a, m in enumerate(axis_models(ctx.plant.params, T, latency * ctx.dt,
                                      transmission=trans)):
        g = CascadeGains(law.kp[a], law.kpi[a], law.kv[a], law.kvi[a], law.filters[a])
        gains = {"position_gain_per_s": g.kp, "position_integral_per_s2": g.kpi,
                 "rate_gain_nms_per_rad": g.kv, "rate_integral_nm_per_rad": g.kvi}
        out.append((gains, cascade_reports(m, g)))
    return out
