"""What the controllers share: config keys, input lookup, the axis model, small compiled helpers.

Inputs come from the bus, found at build time by name and handed to the kernels as offsets in
their int parameters (so no kernel bakes a bus offset into its machine code):

- the joint reference ``Q_REF`` (written by the tracker before the controller runs),
- the joint angles: the estimator's ``angle_<axis>`` (``angle_source = "estimator"``), an encoder
  sensor (``"encoder"``), or the plant truth ``q`` (``"truth"``: an ideal sensor, for design
  studies only); ``"auto"`` takes the estimator if one is configured, else the encoder.

Every controller writes the saturated torque to ``TAU_CMD`` and its own slot ``controller``; the
runner applies it ``latency`` plant steps later (``latency_s``: by default one controller period,
the computation delay).

What a controller is designed on: :class:`AxisModel` — the axis, the controller period, the
computation delay and the :class:`Measurement` chain of the signals it reads (sensor paths, the
estimator at steady state), made by :func:`design_models` from the scenario
(``docs/control-design.md``).

The reference rates for feed-forward come from a critically damped second-order filter on
``Q_REF`` (``reference_filter_hz``), discretised exactly (ZOH): it gives ``q̇_ref`` and ``q̈_ref``
without differentiating the tracker's noise twice, at the price of a lag of ``2/ω_f``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench import AXES
from workbench.components import Input, Output
from workbench.components.design_cache import cached
from workbench.components.schema import NonNegative, Positive, Section
from workbench.errors import WorkbenchError
from workbench.models.angles import wrap

PerAxis = Positive | tuple[Positive, Positive, Positive]
"""One value for every axis, or three (azimuth, cross-level, elevation)."""
PerAxisOrZero = NonNegative | tuple[NonNegative, NonNegative, NonNegative]


class ControllerBase(Section):
    """Keys every controller has."""

    rate_hz: Positive = 1000.0  # a whole fraction of the plant rate
    # the computation delay, command → plant, a whole number of plant steps; default one
    # controller period (the command computed from a sample acts from the next sample on);
    # 0: it acts in the plant step of its sample (no computation time)
    latency_s: NonNegative | None = None
    angle_source: Literal["auto", "estimator", "encoder", "truth"] = "auto"
    encoder: str = "encoder"  # the encoder sensor's name (angle_source "encoder"/"auto")


def per_axis(value, n: int = 3) -> np.ndarray:
    """A scalar or a 3-tuple config value as a float array (3,)."""
    arr = np.asarray(value, dtype=float)
    return np.full(n, float(arr)) if arr.ndim == 0 else arr.copy()


@dataclass(frozen=True)
class SensorPath:
    """A sensor as a loop sees it: the linear part of its model, in plant steps.

    Sampled every ``every`` plant steps; a first-order bandwidth filter ``y_j = a·y_{j−1} +
    (1 − a)·u_j`` (``lowpass`` = ``a = e^{−2π f_c Δt}``, 0: none) and ``latency`` samples of delay,
    as :mod:`workbench.sensors._imu` runs them (noise, biases, quantisation and saturation are
    not dynamics). An encoder is ``every`` alone."""

    name: str
    every: int = 1
    latency: int = 0
    lowpass: float = 0.0

    def describe(self, dt: float) -> str:
        period = self.every * dt
        bits = [f"{1.0 / period:g} Hz"]
        if self.latency:
            bits.append(f"latency {self.latency * period * 1e3:g} ms")
        if self.lowpass:
            bits.append(f"bandwidth {-math.log(self.lowpass) / (2 * math.pi * period):g} Hz")
        return f"{self.name} ({', '.join(bits)})"


@dataclass(frozen=True)
class EstimatorPath:
    """A linear estimator at steady state, run every ``every`` plant steps on the measurements
    ``z = [angle, rate]``: ``x⁺ = A·x + B·z``, estimates ``[angle, rate] = C·x⁺ + D·z``.
    Matrices as nested tuples (the model is hashable: designs are cached)."""

    name: str
    every: int
    A: tuple
    B: tuple
    C: tuple
    D: tuple

    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return tuple(np.array(m, dtype=float).reshape(-1, n) for m, n in  # type: ignore[return-value]
                     ((self.A, len(self.A)), (self.B, 2), (self.C, len(self.A)), (self.D, 2)))


def _tuples(m) -> tuple:
    return tuple(tuple(float(x) for x in row) for row in np.atleast_2d(np.asarray(m, float)))


MeasuredFrom = Literal["truth", "sensor", "estimator", "none"]


@dataclass(frozen=True)
class Measurement:
    """What the loops of one axis close through (the delay chain after the plant).

    ``angle_from`` / ``rate_from``: the true state (ideal sensors), the sensor itself (the
    encoder ``angle``; the dish gyro ``rate`` less the base gyro ``base``, as joint rates), the
    ``estimator`` on those, or ``"none"`` (a rate the controller does not read). ``notes``: what
    is approximated or not modelled."""

    angle_from: MeasuredFrom = "truth"
    rate_from: MeasuredFrom = "truth"
    angle: SensorPath | None = None
    rate: SensorPath | None = None
    base: SensorPath | None = None
    estimator: EstimatorPath | None = None
    notes: tuple[str, ...] = ()

    def describe(self, dt: float) -> list[str]:
        """What the loops read, one line each, for the report."""
        def sensors(kinds) -> str:
            parts = []
            for kind in kinds:
                path = getattr(self, kind)
                if path is not None:
                    parts.append(("less base gyro " if kind == "base" else "") +
                                 path.describe(dt))
            return ", ".join(parts) or "no sensor"

        lines = []
        if self.estimator is not None or "estimator" in (self.angle_from, self.rate_from):
            name = self.estimator.name if self.estimator else "the estimator"
            lines.append(f"estimator: {name} on {sensors(('angle', 'rate', 'base'))}")
        for kind, origin in (("angle", self.angle_from), ("rate", self.rate_from)):
            if origin == "estimator":
                text = "the estimator's"
            elif origin == "sensor":
                text = sensors(("angle",) if kind == "angle" else ("rate", "base"))
            elif origin == "none":
                text = "not read"
            else:
                text = "the truth (an ideal sensor)"
            lines.append(f"{kind}: {text}")
        return lines + list(self.notes)


@dataclass(frozen=True)
class AxisModel:
    """The linear model of one axis a controller is designed on: ``J θ̈ + b θ̇ = τ``.

    Viscous friction ``b`` is kept; Coulomb friction ``coulomb`` is left out of the linear model
    (it is a relay, not a gain: the integrator and the optional compensation deal with it).
    ``T`` is the controller period and ``delay_s`` the command latency (``Model.latency`` plant
    steps: the computation delay), both part of the sampled model the designs and reports use.
    ``measurement``: the sensors and estimator the loops close through
    (:class:`Measurement`; ``None``: the true angle and rate, at once); ``plant_dt``: the plant
    step they are counted in (0: ``T``).
    """

    J: float
    b: float
    T: float
    delay_s: float = 0.0
    tau_max: float = math.inf
    coulomb: float = 0.0
    name: str = ""
    measurement: Measurement | None = None
    plant_dt: float = 0.0
    transmission: tuple[float, ...] | None = None
    """The axis's row of the packed ``[antenna.transmission]`` table
    (:func:`workbench.models.plant.transmission.pack_transmission`), or ``None``: rigid. With it
    the model is the linear chain motor side – belt – hub – modes
    (:func:`controllers.synthesis.plant_ss`; backlash and Coulomb friction left out), ``J`` the
    rigid-body inertia ``J_m + J_load``, ``b`` the hub's viscous friction."""


def axis_models(params, T: float, delay_s: float | None, measurement=None,
                plant_dt: float = 0.0, transmission=None) -> list[AxisModel]:
    """The three axis models of packed plant parameters ``params`` (3, 6) (J, b, Tc, Ts, width,
    tau_max per axis). ``delay_s`` ``None``: one period ``T`` (the default computation delay).
    ``measurement``: a :class:`Measurement` for all axes, or one per axis. ``transmission``: the
    packed ``(3, N_TRANS)`` table of the plant's transmission (``None``: rigid axes)."""
    p = np.asarray(params, dtype=float)
    delay = T if delay_s is None else float(delay_s)
    meas = measurement if isinstance(measurement, (list, tuple)) else [measurement] * 3
    trans = [None] * 3 if transmission is None else [
        tuple(float(x) for x in np.asarray(transmission, dtype=float)[a]) for a in range(3)]
    return [AxisModel(float(p[a, 0]), float(p[a, 1]), T, delay, float(p[a, 5]), float(p[a, 2]),
                      AXES[a], meas[a], plant_dt, trans[a]) for a in range(3)]


def plant_transmission(plant):
    """The plant's packed transmission table, or ``None`` without ``[antenna.transmission]``."""
    return plant.transmission_table if getattr(plant, "has_transmission", False) else None


def sensor_path(ctx, name: str) -> SensorPath:
    """The :class:`SensorPath` of the scenario's sensor ``name`` (its ``rate_hz``,
    ``latency_s`` and ``bandwidth_hz``, where its section has them)."""
    cfg = ctx.sensor_config(name)
    if cfg is None:
        raise WorkbenchError(f"no sensor named {name!r} in this scenario (add [sensors.{name}])")
    every = ctx.every(getattr(cfg, "rate_hz", None), f"sensors.{name}.rate_hz")
    period = every * ctx.dt
    latency = ctx.steps(getattr(cfg, "latency_s", 0.0) or 0.0, period,
                        what=f"sensors.{name}.latency_s", unit="sensor samples")
    bandwidth = getattr(cfg, "bandwidth_hz", None)
    a = math.exp(-2.0 * math.pi * bandwidth * period) if bandwidth else 0.0
    return SensorPath(name, every, latency, a)


def _sensor_name(signal: str | None) -> str | None:
    return signal[len("sensors."):] if signal and signal.startswith("sensors.") else None


def _estimator_context(ctx):
    from dataclasses import fields, replace

    names = {f.name for f in fields(ctx)}
    changes = {k: v for k, v in (("name", "estimator"), ("where", "estimator"), ("reads", set()))
               if k in names}
    return replace(ctx, **changes)


def estimator_path(ctx) -> tuple[EstimatorPath | None, str | None]:
    """The scenario's ``[estimator]`` as a linear system at steady state, and a note if its
    dynamics are not modelled.

    Where it comes from: the estimator module's own ``linear_model(cfg, ctx) -> (every, A, B, C,
    D)`` if it declares one (the form of :class:`EstimatorPath`); else its built parameters — a
    linear Kalman filter (parameters ``F, Q, H, R``: filterpy's predict/update on ``[angle,
    rate]``, frozen at its steady-state gain, which ``control.dlqe`` gives) or a complementary
    filter (``blend, dt, bias_gain``: :mod:`estimators.complementary`)."""
    import importlib

    from workbench.components import ESTIMATORS

    est = ctx.scenario.config.estimator
    comp = ESTIMATORS.get(est.type)
    ectx = _estimator_context(ctx)
    hook = getattr(importlib.import_module(comp.module), "linear_model", None)
    if hook is not None:
        every, A, B, C, D = hook(est, ectx)
        return EstimatorPath(est.type, int(every), *(_tuples(m) for m in (A, B, C, D))), None
    model = comp.build(est, ectx)
    p = {k: np.asarray(v, dtype=float) for k, v in model.params.items()
         if isinstance(v, (int, float, np.ndarray, list, tuple))}
    if all(k in p for k in ("F", "Q", "H", "R")):
        n = int(round(math.sqrt(p["F"].size)))
        F, Q = p["F"].reshape(n, n), p["Q"].reshape(n, n)
        H, R = p["H"].reshape(-1, n), p["R"].reshape(2, 2)
        P = np.asarray(_dlqe_covariance(*(_tuples(m) for m in (F, Q, H, R))))
        M = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        A = (np.eye(n) - M @ H) @ F
        C = np.eye(n)[:2]
        return EstimatorPath(est.type, model.every, _tuples(A), _tuples(M), _tuples(C),
                             _tuples(np.zeros((2, 2)))), None
    if all(k in p for k in ("blend", "dt", "bias_gain")):
        a, h, g = float(p["blend"]), float(p["dt"]), float(p["bias_gain"])
        # state [θ, b]: pred = θ + (z_r − b)·h; θ⁺ = a·pred + (1 − a)·z_a; b⁺ = b − g·(z_a − pred)·h
        A = [[a, -a * h], [g * h, 1.0 - g * h * h]]
        B = [[1.0 - a, a * h], [-g * h, g * h * h]]
        C = [[1.0, 0.0], [0.0, -1.0]]
        D = [[0.0, 0.0], [0.0, 1.0]]
        return EstimatorPath(est.type, model.every, *(_tuples(m) for m in (A, B, C, D))), None
    return None, (f"estimator {est.type!r}: its dynamics are not modelled (no linear_model, not "
                  f"a linear Kalman or complementary filter): taken as its measurements")


def measurement(ctx, angle: str | None, rate: str | None = None,
                base: str | None = None) -> Measurement:
    """What the loops close through, from the signals the controller reads (as in
    :attr:`workbench.components.Model.sources`): ``angle`` (``"q"``, ``"sensors.<encoder>"``,
    ``"estimator:angle"``), ``rate`` (``"qd"``, ``"sensors.<dish gyro>"``, ``"estimator:rate"``,
    ``None``: no rate loop) and ``base``, the base gyro the dish gyro's rate is made relative with
    (``"sensors.<base gyro>"``; ``None`` or the truth: none)."""
    def origin(signal, truth):
        if signal is None:
            return "none"
        if signal == truth:
            return "truth"
        return "estimator" if signal.startswith("estimator") else "sensor"

    a_from, r_from = origin(angle, "q"), origin(rate, "qd")
    if a_from == "none":
        a_from = "truth"
    notes: list[str] = []
    est = None
    enc, gyro, base_name = _sensor_name(angle), _sensor_name(rate), _sensor_name(base)
    if "estimator" in (a_from, r_from):
        est_cfg = ctx.scenario.config.estimator
        est, note = estimator_path(ctx)
        if note:
            notes.append(note)
        enc = getattr(est_cfg, "encoder", None) if a_from == "estimator" or enc is None else enc
        gyro = getattr(est_cfg, "gyro", None) if r_from == "estimator" or gyro is None else gyro
        base_name = getattr(est_cfg, "base_gyro", None) if r_from == "estimator" else base_name
    enc_p, gyro_p, base_p = (None if n is None or ctx.sensor_config(n) is None
                             else sensor_path(ctx, n) for n in (enc, gyro, base_name))
    return Measurement(a_from, r_from, enc_p, gyro_p, base_p, est, tuple(notes))


def design_models(cfg, ctx, angle: str | None, rate: str | None = None,
                  base: str | None = None, flexible: bool = False) -> list[AxisModel]:
    """The three axis models a controller is designed and analysed on: its period, its
    computation delay (:func:`timing`) and the measurement chain of the signals it reads
    (:func:`measurement`); ``flexible``: with the plant's transmission, if it has one."""
    _, T, latency = timing(cfg, ctx)
    return axis_models(ctx.plant.params, T, latency * ctx.dt,
                       measurement(ctx, angle, rate, base), ctx.dt,
                       plant_transmission(ctx.plant) if flexible else None)


def timing(cfg, ctx) -> tuple[int, float, int]:
    """(plant steps per update, controller period [s], latency in plant steps): the latency is
    ``latency_s`` or, unset, one controller period (:data:`ControllerBase.latency_s`)."""
    every = ctx.every(cfg.rate_hz, "controller.rate_hz")
    if cfg.latency_s is None:
        return every, every * ctx.dt, every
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


@cached
def _dlqe_covariance(F, Q, H, R):
    """The steady-state predicted covariance of a Kalman filter (``control.dlqe``), as nested
    tuples (hashable, for the design cache)."""
    import control as ct

    F, Q, H, R = (np.asarray(m, dtype=float) for m in (F, Q, H, R))
    _, P, _ = ct.dlqe(F, np.eye(F.shape[0]), H, Q, R)
    return _tuples(np.asarray(P))


@cached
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
    """What a design report needs of a :class:`~workbench.sim.build.BuildContext` (no bus): the
    time base, the plant, the scenario's sections, and which signals it has (from its
    configuration: the components' declared outputs)."""

    plant: object  # workbench.sim.build.Plant
    dt: float
    plant_hz: float
    scenario: Any = None  # workbench.scenario.Scenario
    name: str = ""
    where: str = ""

    def every(self, rate_hz: float | None, what: str = "rate_hz") -> int:
        from workbench.components.timebase import every

        return 1 if rate_hz is None else every(rate_hz, self.plant_hz, what)

    def steps(self, seconds: float, period_s: float | None = None, what: str = "latency_s",
              unit: str | None = None) -> int:
        from workbench.components.timebase import whole_periods

        period = self.dt if period_s is None else period_s
        unit = unit or ("plant steps" if period_s is None else "sensor samples")
        return whole_periods(seconds, period, what, unit)

    def sensor_config(self, name: str):
        return (self.scenario.config.sensors or {}).get(name) if self.scenario else None

    def rng(self, component: str | None = None) -> np.random.Generator:
        import zlib

        key = zlib.crc32((component or self.name).encode())
        seed = self.scenario.config.seed if self.scenario else 0
        return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(key,)))

    def has(self, source: str) -> bool:
        """Whether the scenario has the signal ``source`` (``slot`` or ``slot:prefix``), from its
        sections and the components' declared output columns."""
        from workbench.components import REGISTRIES

        name, _, prefix = source.partition(":")
        cfg = self.scenario.config if self.scenario else None
        if cfg is None:
            return False
        if name.startswith("sensors."):
            section, kind = self.sensor_config(name[len("sensors."):]), "sensor"
        elif name.startswith("estimators."):
            section = (getattr(cfg, "estimators", None) or {}).get(name[len("estimators."):])
            kind = "estimator"
        else:
            kind = {"estimator": "estimator", "tracker": "tracker",
                    "controller": "controller"}.get(name, "")
            section = getattr(cfg, "tracking" if name == "tracker" else name, None) if kind \
                else None
        if section is None:
            return False
        if not prefix:
            return True
        comp = REGISTRIES[kind].get(section.type)
        return any(c.startswith(prefix + "_") for o in comp.spec.outputs if o.signal is None
                   for c in o.columns)
