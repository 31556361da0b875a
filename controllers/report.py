"""Reports of designed loops: margins, crossovers, sensitivity, closed-loop poles and bandwidth,
and the base-motion isolation.

Everything is computed on the sampled axis model of :mod:`controllers.synthesis` (exact ZOH, the
computation delay and the measurement chain the loops read: sensors, estimator), so the numbers
are those of the loop that runs (``docs/control-design.md``):

- margins and crossovers: ``control.stability_margins`` on the discrete loop's frequency response
  from 1 mHz to Nyquist (the 'poly' method mislocates the crossovers of sampled loops whose
  z-polynomials have roots near ``z = 1``), the loop kept as its minimal transfer function
  (:func:`minimal_loop`), plus the smallest *gain-increase* margin from a scan of the phase above
  the crossover (a PID loop on a double integrator is conditionally stable: python-control then
  reports the gain-*decrease* margin below the crossover);
- the sensitivity peak ``max |1/(1 + L)|`` of each loop, and of the whole loop broken at the plant
  input with every loop closed (:func:`input_report`) — what a sine sweep of the simulated loop
  measures (``tests/test_design_delays.py``);
- closed-loop poles: ``control.poles`` of the interconnected closed loop (``control.interconnect``
  of the plant and the controller as it runs: derivative on the measurement, setpoint weight),
  their s-plane equivalents by ``control.damp``;
- ``bandwidth_hz``: the −3 dB frequency of the closed loop from the reference, by bisection on
  ``|T(e^{jωT})|`` — ``control.bandwidth`` 0.10 evaluates a discrete system at ``s = jω`` instead
  of ``z = e^{jωT}``; ``continuous_bandwidth_hz`` is ``control.bandwidth`` of the continuous
  equivalent (sampling as a Padé delay of ``T/2``) as a cross-check;
- :func:`isolation`: vehicle rotation about an axis → pointing error, through the attitude path,
  the feed-forward and the base-motion reaction.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from controllers.common import AxisModel
from controllers.synthesis import (
    CascadeGains,
    LqgDesign,
    PidGains,
    cascade_blocks,
    lqr_model,
    pid_tf,
    rate_plant,
    sampled_plant,
)


def _ct():
    import control as ct

    return ct


def reference_filter_ss(hz: float, T: float):
    """The controllers' reference filter (:func:`controllers.common.filter_reference`) as a
    discrete ``StateSpace``: input ``r``, outputs ``rd``, ``rdd`` (the filtered rate and
    acceleration the law reads after its update), states ``[x1, x2]``."""
    ct = _ct()
    from controllers.common import reference_filter

    f = reference_filter(hz, T)
    w = 2.0 * math.pi * hz
    A = np.array([[f[0], f[1]], [f[2], f[3]]])
    B = np.array([[1.0 - f[0]], [-f[2]]])
    # rd = x2⁺ = f2·(x1 − r) + f3·x2; rdd = −w²·d1 − 2w·x2⁺ with d1 = f0·(x1 − r) + f1·x2
    C = np.array([[f[2], f[3]], [-w * w * f[0] - 2 * w * f[2], -w * w * f[1] - 2 * w * f[3]]])
    D = np.array([[-f[2]], [w * w * f[0] + 2 * w * f[2]]])
    return ct.ss(A, B, C, D, T, inputs="r", outputs=["rd", "rdd"], name="reference_filter")


def lqg_controller(model: AxisModel, d: LqgDesign, reference_filter_hz: float | None = None,
                   feedforward: bool = False):
    """The LQG law (Kalman measurement update, then ``u = −K·[∫e, x̂ − r]``, then the prediction)
    as a discrete ``StateSpace``: inputs ``theta_m`` (measured) and ``r``, output ``u``, states
    ``[∫e, x̂_pred]`` (and the reference filter's, with ``reference_filter_hz``: the law's
    ``−K_ω·(ω̂ − ṙ)`` and, with ``feedforward``, ``J·r̈ + b·ṙ``)."""
    ct = _ct()
    T = model.T
    K_I, Kx = d.K[0], d.K[1:]
    n = Kx.size
    E = np.zeros(n)
    E[0] = 1.0
    C = E[None, :]
    N = np.eye(n) - d.M[:, None] @ C
    F = d.phi - d.gamma[:, None] @ Kx[None, :]
    Ac = np.zeros((n + 1, n + 1))
    Ac[0, 0] = 1.0
    Ac[1:, 0] = -d.gamma * K_I
    Ac[1:, 1:] = F @ N
    Bc = np.zeros((n + 1, 2))
    Bc[0] = [T, -T]
    Bc[1:, 0] = F @ d.M
    Bc[1:, 1] = d.gamma * (Kx @ E)
    Cc = np.concatenate([[-K_I], -Kx @ N])[None, :]
    Dc = np.array([[-Kx @ d.M, Kx @ E]])
    if reference_filter_hz is None:
        return ct.ss(Ac, Bc, Cc, Dc, T, inputs=["theta_m", "r"], outputs="u", name="lqg")
    # the reference rate term K_ω·ṙ and the feed-forward: v = u_lqg + K_ω·rd (+ J·rdd + b·rd)
    Bc = np.column_stack([Bc, np.zeros((n + 1, 2))])
    Bc[1:, 2] = d.gamma * Kx[1]  # the prediction uses the command that includes them
    Bc[1:, 2] += d.gamma * (model.b if feedforward else 0.0)
    Bc[1:, 3] = d.gamma * (model.J if feedforward else 0.0)
    Dc = np.column_stack([Dc, [[Kx[1] + (model.b if feedforward else 0.0)]],
                          [[model.J if feedforward else 0.0]]])
    core = ct.ss(Ac, Bc, Cc, Dc, T, inputs=["theta_m", "r", "rd", "rdd"], outputs="u")
    return ct.interconnect([core, reference_filter_ss(reference_filter_hz, T)],
                           inputs=["theta_m", "r"], outputs="u", name="lqg")


def lqg_estimator_controller(model: AxisModel, d: LqgDesign, reference_filter_hz: float,
                             feedforward: bool = False):
    """The LQG law with ``observer = "estimator"``: state feedback on the estimator's angle and
    rate (``theta_m``, ``omega_m``), the delay states predicted with the command; inputs
    ``theta_m``, ``omega_m``, ``r``; output ``u``; states ``[∫e, x̂_delay…]`` and the reference
    filter's."""
    ct = _ct()
    T = model.T
    K = d.K
    n = d.phi.shape[0]
    p = n - 2  # delay states
    # x = [∫e, x̂⁻_delay (p)]; xf = [θ_m, ω_m, x̂⁻_delay]; u = −K_I∫e − K_θ(θ_m − r)
    #     − K_ω(ω_m − rd) − K_d·x̂⁻_delay + ff; ∫e⁺ = ∫e + T(θ_m − r); x̂⁻_delay⁺ = Φ_d xf + Γ_d u
    Kd = K[3:]
    # u = Cu·x + Du·[θ_m, ω_m, r, rd, rdd]
    Cu = np.concatenate([[-K[0]], -Kd])[None, :]
    Du = np.array([[-K[1], -K[2], K[1], K[2] + (model.b if feedforward else 0.0),
                    model.J if feedforward else 0.0]])
    A = np.zeros((p + 1, p + 1))
    Bm = np.zeros((p + 1, 5))
    A[0, 0] = 1.0
    Bm[0, 0], Bm[0, 2] = T, -T
    if p:
        Phd, Gd = d.phi[2:], d.gamma[2:]
        A[1:, 1:] = Phd[:, 2:] + Gd[:, None] @ Cu[:, 1:]
        A[1:, 0] = Gd * Cu[0, 0]
        Bm[1:, 0] = Phd[:, 0]
        Bm[1:, 1] = Phd[:, 1]
        Bm[1:] += Gd[:, None] @ Du
    core = ct.ss(A, Bm, Cu, Du, T, inputs=["theta_m", "omega_m", "r", "rd", "rdd"],
                 outputs="u")
    return ct.interconnect([core, reference_filter_ss(reference_filter_hz, T)],
                           inputs=["theta_m", "omega_m", "r"], outputs="u", name="lqg")


@dataclass
class LoopReport:
    """Margins of one loop (broken where named) and its closed loop from the reference."""

    name: str
    gain_margin_db: float  # at the phase crossover python-control reports (< 0: gain decrease)
    phase_margin_deg: float
    crossover_hz: float
    phase_crossover_hz: float
    upper_gain_margin_db: float  # smallest margin for a gain increase (phase crossings above ω_c)
    upper_phase_crossover_hz: float
    poles: np.ndarray  # closed-loop poles, z plane
    bandwidth_hz: float
    continuous_bandwidth_hz: float = float("nan")
    loop: object = field(default=None, repr=False)  # the open loop (python-control)
    closed: object = field(default=None, repr=False)  # closed loop from the reference
    sensitivity_peak_db: float = float("nan")  # max |1/(1 + L)| (inf: the closed loop is unstable)
    sensitivity_peak_hz: float = float("nan")
    base: object = field(default=None, repr=False)  # plant-input loops: r, w, d (, w_ff) → θ, τ

    def as_dict(self) -> dict:
        ct = _ct()
        with np.errstate(divide="ignore", invalid="ignore"):
            wn, zeta, _ = ct.damp(self.closed, doprint=False)
        return {"loop": self.name, "gain_margin_db": self.gain_margin_db,
                "upper_gain_margin_db": self.upper_gain_margin_db,
                "upper_phase_crossover_hz": self.upper_phase_crossover_hz,
                "phase_margin_deg": self.phase_margin_deg, "crossover_hz": self.crossover_hz,
                "phase_crossover_hz": self.phase_crossover_hz, "bandwidth_hz": self.bandwidth_hz,
                "continuous_bandwidth_hz": self.continuous_bandwidth_hz,
                "sensitivity_peak_db": self.sensitivity_peak_db,
                "sensitivity_peak_hz": self.sensitivity_peak_hz,
                "poles": [[float(p.real), float(p.imag)] for p in self.poles],
                "poles_hz": [float(w / (2 * math.pi)) for w in wn],
                "poles_damping": [float(x) for x in zeta]}


def _db(x: float) -> float:
    return 20.0 * math.log10(x) if x > 0 and math.isfinite(x) else float("inf")


def freqresp(sys, w) -> np.ndarray:
    """The response of a discrete system at the frequencies ``w`` [rad/s]: ``(outputs, inputs,
    len(w))`` complex, as ``sys(e^{jωT})`` — ``(zI − A)⁻¹B`` by one batched solve instead of
    python-control's point-by-point evaluation (the design report evaluates thousands of
    points on loops of some twenty states)."""
    ct = _ct()
    w = np.atleast_1d(np.asarray(w, dtype=float))
    if isinstance(sys, ct.TransferFunction):
        z = np.exp(1j * w * sys.dt)
        return np.array([[np.polyval(sys.num[i][j], z) / np.polyval(sys.den[i][j], z)
                          for j in range(sys.ninputs)] for i in range(sys.noutputs)])
    ss = sys if isinstance(sys, ct.StateSpace) else ct.ss(sys)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    z = np.exp(1j * w * ss.dt)
    if A.shape[0] == 0:
        return np.broadcast_to(D[:, :, None], D.shape + (w.size,)).astype(complex)
    M = z[:, None, None] * np.eye(A.shape[0]) - A
    X = np.linalg.solve(M, np.broadcast_to(B, (w.size,) + B.shape))
    return np.einsum("pn,knm->pmk", C, X) + D[:, :, None]


def _siso(sys, w) -> np.ndarray:
    return freqresp(sys, w)[0, 0]


def bandwidth_hz(closed) -> float:
    """First frequency where the closed loop's gain falls 3 dB below its gain at 1 mrad/s [Hz]
    (the DC gain, but not evaluated at ``z = 1``, where a cancelled pole may sit)."""
    from scipy.optimize import brentq

    T = closed.dt
    w = np.logspace(-3, math.log10(math.pi / T), 4000)
    mag = np.abs(_siso(closed, w))
    level = mag[0] / math.sqrt(2.0)
    below = np.flatnonzero(mag < level)
    if below.size == 0:
        return float("inf")
    j = below[0]
    if j == 0:
        return float(w[0] / (2 * math.pi))
    f = lambda x: abs(_siso(closed, x)[0]) - level  # noqa: E731
    return float(brentq(f, w[j - 1], w[j]) / (2 * math.pi))


def _upper_gain_margin(loop, wgc: float) -> tuple[float, float]:
    """Smallest gain-increase margin [dB] over the phase crossings above the crossover, and
    where [Hz] (``inf``/``nan`` if the phase never crosses −180° there)."""
    T = loop.dt
    w = np.logspace(math.log10(max(wgc, 1e-3)), math.log10(math.pi / T * 0.9999), 6000)
    resp = _siso(loop, w)
    phase = np.unwrap(np.angle(resp))
    k = np.floor((phase + math.pi) / (2 * math.pi))  # crossing −180° (mod 360°) changes k
    idx = np.flatnonzero(np.diff(k) != 0)
    margins = [(-_db(abs(resp[j])), w[j] / (2 * math.pi)) for j in idx if abs(resp[j]) < 1.0]
    if not margins:
        return float("inf"), float("nan")
    best = min(margins)
    return float(best[0]), float(best[1])


def sensitivity(loop, w):
    """``S = 1/(1 + L)`` of a discrete loop at the frequencies ``w`` [rad/s] (complex)."""
    return 1.0 / (1.0 + _siso(loop, w))


def sensitivity_peak(loop, closed_poles) -> tuple[float, float]:
    """``(max |S| [dB], where [Hz])`` of the loop ``L`` up to the Nyquist frequency, ``(inf,
    nan)`` when the closed loop is unstable (a pole outside the unit circle; a pole at ``z = 1``
    that a zero cancels, as the angle state of a rate loop on an estimator's rate, is not)."""
    from scipy.optimize import minimize_scalar

    if np.any(np.abs(np.asarray(closed_poles)) > 1.0 + 1e-7):
        return float("inf"), float("nan")
    T = loop.dt
    w = np.logspace(-2, math.log10(math.pi / T * 0.9999), 4000)
    mag = np.abs(sensitivity(loop, w))
    j = int(np.argmax(mag))
    lo, hi = w[max(j - 1, 0)], w[min(j + 1, w.size - 1)]
    res = minimize_scalar(lambda x: -abs(sensitivity(loop, [x])[0]), bounds=(lo, hi),
                          method="bounded", options={"xatol": 1e-9 * hi})
    best, where = (-res.fun, res.x) if -res.fun > mag[j] else (mag[j], w[j])
    return float(20.0 * math.log10(best)), float(where / (2 * math.pi))


MARGIN_LOW_HZ = 1e-3
"""The lowest frequency the margins are looked for at [Hz]."""


def _closed_poles(loop) -> np.ndarray:
    """Poles of ``1/(1 + L)``: the roots of ``den + num`` for a transfer function."""
    ct = _ct()
    if isinstance(loop, ct.TransferFunction):
        return np.roots(np.polyadd(loop.den[0][0], loop.num[0][0]))
    return np.asarray(ct.poles(ct.feedback(loop, 1)))


def minimal_loop(loop, tol: float = 1e-7):
    """A SISO discrete loop as its minimal transfer function: its poles (``eig A``) and
    invariant zeros (``control.zeros``) with the pairs that coincide within ``tol`` cancelled —
    the modes that the input does not reach or the output does not see (an estimator's bias
    mode, delay states read at once) — and the gain matched to the state-space response. The
    loop is returned unchanged if the result does not reproduce its frequency response.
    (python-control's polynomial margins are unreliable on the non-minimal realisation.)"""
    ct = _ct()
    if not isinstance(loop, ct.StateSpace) or loop.nstates == 0:
        return loop
    poles = list(np.linalg.eigvals(np.asarray(loop.A, dtype=float)))
    kept_zeros = []
    for zero in np.asarray(ct.zeros(loop)):
        if not np.isfinite(zero):
            continue
        d = [abs(zero - p) for p in poles]
        j = int(np.argmin(d)) if d else -1
        if j >= 0 and d[j] <= tol * max(1.0, abs(zero)):
            poles.pop(j)
        else:
            kept_zeros.append(zero)
    num, den = np.real(np.poly(kept_zeros)), np.real(np.poly(poles))
    T = loop.dt
    w = np.logspace(-1, math.log10(math.pi / T * 0.999), 400)
    ref = _siso(loop, w)
    z = np.exp(1j * w * T)
    shape = np.polyval(num, z) / np.polyval(den, z)
    j = int(np.argmax(np.abs(shape)))
    k = ref[j] / shape[j]
    if abs(k.imag) > 1e-5 * abs(k) or np.max(np.abs(k.real * shape - ref) /
                                             np.maximum(np.abs(ref), 1e-12)) > 1e-5:
        return loop
    return ct.tf(k.real * num, den, T)


def loop_report(name: str, loop, closed, continuous_closed=None) -> LoopReport:
    """Margins (``control.stability_margins`` on the discrete loop's frequency response), poles,
    bandwidth, sensitivity peak; ``loop`` is kept as its :func:`minimal_loop`."""
    ct = _ct()
    loop = minimal_loop(loop)
    # python-control's margins on the loop's frequency response from MARGIN_LOW_HZ to Nyquist
    # (an interpolating FRD: crossings located on it, then refined): the 'poly' method
    # mislocates crossovers of sampled loops whose z-polynomials have roots near z = 1, and a
    # grid reaching down to the poles at z ≈ 1 finds spurious crossings where a pole and a zero
    # at z = 1 cancel only to round-off (the angle state of a rate loop closed on an
    # estimator's rate).
    w = np.logspace(math.log10(2 * math.pi * MARGIN_LOW_HZ),
                    math.log10(math.pi / loop.dt * 0.9999), 1200)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _, wpc, wgc, _ = ct.stability_margins(ct.frd(_siso(loop, w), w, smooth=True))
    cbw = float("nan")
    if continuous_closed is not None:
        cbw = float(ct.bandwidth(continuous_closed) / (2 * math.pi))
    poles = np.asarray(ct.poles(closed))
    return LoopReport(name, _db(gm), float(pm), float(wgc / (2 * math.pi)),
                      float(wpc / (2 * math.pi)) if np.isfinite(wpc) else float("nan"),
                      *_upper_gain_margin(loop, float(wgc)), poles,
                      bandwidth_hz(closed), cbw, loop, closed,
                      *sensitivity_peak(loop, _closed_poles(loop)))


def _pade_delay(model: AxisModel):
    ct = _ct()
    num, den = ct.pade(model.T / 2.0 + model.delay_s, 3)
    return ct.tf(num, den)


def pid_controller(g: PidGains, T: float, b_weight: float = 1.0, model: AxisModel | None = None,
                   reference_filter_hz: float | None = None):
    """The compiled PID as a two-input discrete ``StateSpace`` (inputs ``r``, ``theta_m``;
    output ``u``): P on ``b_w·r − θ``, I on ``r − θ``, D on ``−θ``. States: the integrator and the
    derivative filter (``bd·(z − 1)/(z − a) = bd·(1 + (a − 1)/(z − a))``). With
    ``reference_filter_hz`` (and the axis ``model``): plus the feed-forward ``J·r̈ + b·ṙ`` of the
    filtered reference."""
    ct = _ct()
    a = g.tf / (g.tf + T)
    bd = g.kd / (g.tf + T)
    A = np.array([[1.0, 0.0], [0.0, a]])
    Bm = np.array([[g.ki * T, -g.ki * T], [0.0, 1.0]])
    C = np.array([[1.0, -bd * (a - 1.0)]])
    D = np.array([[b_weight * g.kp, -g.kp - bd]])
    pid = ct.ss(A, Bm, C, D, T, inputs=["r", "theta_m"], outputs="u", name="pid")
    if reference_filter_hz is None or model is None:
        return pid
    pid = ct.ss(A, Bm, C, D, T, inputs=["r", "theta_m"], outputs="u_fb")
    ff = ct.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[model.b, model.J]], T,
               inputs=["rd", "rdd"], outputs="u_ff")
    total = ct.summing_junction(inputs=["u_fb", "u_ff"], output="u", dt=T)
    return ct.interconnect([pid, ff, total, reference_filter_ss(reference_filter_hz, T)],
                           inputs=["r", "theta_m"], outputs="u", name="pid")


def input_report(model: AxisModel, controller, name: str = "plant input") -> LoopReport:
    """The loop broken at the plant input with every loop of ``controller`` closed (a named
    system: output ``u``, inputs among ``r``, ``theta_m``, ``omega_m``, ``w_ff``) — the margins
    and sensitivity that bound the whole loop — and, as ``base``, the closed loop from ``r``, the
    vehicle rate ``w``, a plant-input torque ``d`` (and ``w_ff``) to ``theta`` and ``tau``."""
    ct = _ct()
    P = sampled_plant(model)
    K = controller
    Kv = ct.ss(K.A, K.B, K.C, K.D, K.dt, inputs=list(K.input_labels), outputs=["v"])
    L = -ct.interconnect([P, Kv], inputs="u", outputs="v", check_unused=False)
    closed = ct.interconnect([P, K], inputs="r", outputs="theta", check_unused=False)
    report = loop_report(name, L, closed)
    inputs = ["r", "w", "d"] + (["w_ff"] if "w_ff" in K.input_labels else [])
    report.base = ct.interconnect([P, K], inputs=inputs, outputs=["theta", "tau"],
                                  check_unused=False)
    return report


def pid_report(model: AxisModel, g: PidGains, b_weight: float = 1.0,
               reference_filter_hz: float | None = None) -> LoopReport:
    """The PID loop on the sampled axis and its measurement chain, broken at the plant input
    (``L = C(z)·G_m(z)``, the same whether the derivative acts on the error or on the
    measurement), and the closed loop from the reference as the compiled law runs it
    (derivative on the measurement, setpoint weight; with ``reference_filter_hz``, the
    feed-forward)."""
    ct = _ct()
    P = sampled_plant(model)
    K = pid_controller(g, model.T, b_weight, model, reference_filter_hz)
    L = ct.ss(pid_tf(g, model.T)) * P[2, 0]
    closed = ct.interconnect([P, K], inputs="r", outputs="theta", check_unused=False)
    s = ct.tf("s")
    C_ref = b_weight * g.kp + (g.ki / s if g.ki else 0)
    Cc = g.kp + (g.ki / s if g.ki else 0) + (g.kd * s / (g.tf * s + 1) if g.kd else 0)
    Gc = ct.tf([1.0], [model.J, model.b, 0.0]) * _pade_delay(model)
    continuous = ct.minreal(ct.tf(C_ref * ct.feedback(Gc, Cc)), verbose=False)
    report = loop_report("position", L, closed, continuous)
    report.base = input_report(model, K).base
    return report


def cascade_controller(model: AxisModel, g: CascadeGains):
    """The cascade law as one system: inputs ``r``, ``theta_m``, ``omega_m``, ``w_ff`` (the rate
    feed-forward); output ``u``."""
    ct = _ct()
    _, Cv, Cp, s_rate, s_pos, s_ff = cascade_blocks(model, g)
    return ct.interconnect([Cv, Cp, s_rate, s_pos, s_ff],
                           inputs=["r", "theta_m", "omega_m", "w_ff"], outputs="u",
                           name="cascade")


def cascade_reports(model: AxisModel, g: CascadeGains) -> list[LoopReport]:
    """Inner loop (broken at the rate error, closed from ``ω_ref``) and outer loop (broken at the
    position error with the rate loop closed, closed from ``r``), on the measured signals."""
    ct = _ct()
    P, Cv, Cp, s_rate, s_pos, s_ff = cascade_blocks(model, g)
    Pw = rate_plant(model)
    L_v = Cv * Pw[0, 0]
    inner = ct.interconnect([Pw, Cv, s_rate], inputs="w_ref", outputs="omega",
                            check_unused=False)
    L_p = ct.interconnect([P, Cv, Cp, s_rate, s_ff], inputs="e", outputs="theta_m",
                          check_unused=False)
    outer = ct.interconnect([P, Cv, Cp, s_rate, s_pos, s_ff], inputs="r", outputs="theta",
                            check_unused=False)
    return [loop_report("rate", L_v, inner), loop_report("position", L_p, outer)]


GAIN_MARGIN_TARGET_DB = 6.0
"""The rate loop's gain margin (for a gain increase) a flexible axis's design must keep."""
PHASE_MARGIN_SLACK_DEG = 1.0
"""How far below the requested phase margin the flexible rate loop's may fall (the design puts
it exactly at the requested crossover; a mode can add crossovers with less)."""


def rate_loop_report(model: AxisModel, g: CascadeGains) -> LoopReport:
    """The cascade's rate loop alone (broken at the rate error, its filters in)."""
    ct = _ct()
    _, Cv, _, s_rate, _, _ = cascade_blocks(model, g)
    Pw = rate_plant(model)
    inner = ct.interconnect([Pw, Cv, s_rate], inputs="w_ref", outputs="omega",
                            check_unused=False)
    return loop_report("rate", Cv * Pw[0, 0], inner)


def rate_loop_ok(r: LoopReport, phase_margin_deg: float) -> bool:
    """Whether a rate loop keeps the targets: a stable closed loop, ``phase_margin_deg`` (within
    :data:`PHASE_MARGIN_SLACK_DEG`) and :data:`GAIN_MARGIN_TARGET_DB`."""
    return (math.isfinite(r.sensitivity_peak_db) and bool(np.all(np.abs(r.poles) < 1.0))
            and r.phase_margin_deg >= phase_margin_deg - PHASE_MARGIN_SLACK_DEG
            and not r.upper_gain_margin_db < GAIN_MARGIN_TARGET_DB)


def phase_margin_target(model: AxisModel, g: CascadeGains, requested_deg: float) -> float:
    """The phase margin the flexible rate loop must keep: the requested one, or less if the same
    gains on the rigid axis through the same measurement chain have less (the design holds the
    request on the ideal rate; the estimator's or the gyro's lag is not the transmission's)."""
    from dataclasses import replace

    return min(requested_deg, rate_loop_report(replace(model, transmission=None), g)
               .phase_margin_deg)


def reachable_rate_crossover(model: AxisModel, phase_margin_deg: float, requested_hz: float,
                             filters: tuple = (), low_hz: float = 1.0) -> float:
    """The highest rate crossover up to ``requested_hz`` whose rate PI (designed as the law is:
    :func:`~controllers.synthesis.design_cascade` on the flexible axis with ``filters`` and the
    ideal rate) keeps :func:`rate_loop_ok` on ``model`` (its measurement chain included) with
    :func:`phase_margin_target`: a scan of 10 crossovers (log-spaced from ``low_hz``), then
    bisection between the highest that passes and the next (0: none does)."""
    from dataclasses import replace

    from controllers.synthesis import design_cascade
    from workbench.errors import WorkbenchError

    ideal = replace(model, measurement=None, plant_dt=0.0)

    def ok(f):
        try:
            g = design_cascade(ideal, f, phase_margin_deg, f / 5.0, 0.0, tuple(filters))
        except WorkbenchError:
            return False
        return rate_loop_ok(rate_loop_report(model, g),
                            phase_margin_target(model, g, phase_margin_deg))

    grid = np.geomspace(low_hz, requested_hz, 10)
    passed = [f for f in grid if ok(f)]
    if not passed:
        return 0.0
    lo = passed[-1]
    if lo >= requested_hz:
        return float(requested_hz)
    hi = grid[np.searchsorted(grid, lo) + 1]
    for _ in range(7):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return float(lo)


def _unstable_hz(poles, T: float) -> str:
    hz = sorted({round(abs(np.log(complex(z))) / T / (2 * math.pi), 1) for z in poles
                 if abs(z) >= 1.0})
    return ", ".join(f"{f:g}" for f in hz)


def transmission_report(model: AxisModel, g: CascadeGains, phase_margin_deg: float,
                        rate_crossover_hz: float, design_filters: tuple | None) -> dict:
    """What the design sees of an axis's transmission: the chain's resonances and
    anti-resonances, the rate loop on the rigid model (the same gains) and on the flexible one,
    and warnings when the flexible rate loop misses the targets of :func:`rate_loop_ok` (with the
    highest crossover that meets them, with the design's filters, when the gains were designed:
    ``design_filters`` not ``None``)."""
    from dataclasses import replace

    from controllers.synthesis import chain_frequencies

    freqs = chain_frequencies(model)
    rigid = rate_loop_report(replace(model, transmission=None), g)
    flexible = rate_loop_report(model, g)
    target = min(phase_margin_deg, rigid.phase_margin_deg)
    warnings_: list[str] = []
    out: dict = {**freqs, "rigid_rate": rigid, "flexible_rate": flexible, "warnings": warnings_,
           "reachable_rate_crossover_hz": None, "phase_margin_target_deg": target,
           "gain_margin_target_db": GAIN_MARGIN_TARGET_DB}
    if not rate_loop_ok(flexible, target):
        if not (math.isfinite(flexible.sensitivity_peak_db)
                and bool(np.all(np.abs(flexible.poles) < 1.0))):
            why = (f"the closed rate loop is UNSTABLE on the flexible plant (its poles at "
                   f"{_unstable_hz(flexible.poles, model.T)} Hz)")
        else:
            why = (f"on the flexible plant the rate loop has {flexible.phase_margin_deg:.1f}° "
                   f"phase margin (target {target:.3g}°) and "
                   f"{flexible.upper_gain_margin_db:.1f} dB gain margin at "
                   f"{flexible.upper_phase_crossover_hz:.3g} Hz (target "
                   f"{GAIN_MARGIN_TARGET_DB:g} dB)")
        text = f"rate crossover {rate_crossover_hz:g} Hz is out of reach of the transmission: {why}"
        res, hub = freqs["resonances"], freqs["hub_antiresonances"]
        if res:
            text += f"; first resonance {res[0][0]:.3g} Hz"
        if hub:
            text += f", first anti-resonance of the measured (hub) rate {hub[0][0]:.3g} Hz"
        if freqs["motor_antiresonances"]:
            text += f", motor-side anti-resonance {freqs['motor_antiresonances'][0][0]:.3g} Hz"
        if design_filters is not None:
            best = reachable_rate_crossover(model, phase_margin_deg, rate_crossover_hz,
                                            design_filters)
            out["reachable_rate_crossover_hz"] = best
            text += (f"; the highest rate crossover that keeps them is {best:.3g} Hz"
                     if best > 0 else "; no rate crossover from 1 Hz up keeps them")
            if not design_filters:
                text += " (without filters: try notch_hz = \"auto\" or lowpass_hz)"
        warnings_.append(text)
    return out


def lqg_reports(model: AxisModel, d: LqgDesign, observer: bool,
                reference_filter_hz: float | None = None,
                feedforward: bool = False) -> list[LoopReport]:
    """State-feedback loop (broken at the plant input, on the design model's states) and the loop
    as it runs, broken at the plant input, on the measured signals: with the observer (``dlqe``
    on ``theta_m``) or on the estimator's angle and rate. With ``reference_filter_hz`` the closed
    loops carry the law's reference rate term (and ``feedforward``)."""
    ct = _ct()
    A, _, Ad, Bd = lqr_model(model)
    n = Ad.shape[0]
    T = model.T
    K = d.K[None, :]
    L_sf = ct.ss(Ad, Bd, K, 0.0, T)
    Er = np.zeros((n, 1))
    Er[0, 0] = -T
    Er[1:, 0] = (d.gamma[:, None] @ (K[:, 1:2])).ravel()  # u = −K x + K_θ·r
    closed_sf = ct.ss(Ad - Bd @ K, Er, np.eye(n)[1:2], 0.0, T)
    reports = [loop_report("state-feedback", L_sf, closed_sf)]
    if observer:
        Kc = lqg_controller(model, d, reference_filter_hz, feedforward)
        reports.append(input_report(model, Kc, "lqg"))
    elif reference_filter_hz is not None:
        Kc = lqg_estimator_controller(model, d, reference_filter_hz, feedforward)
        reports.append(input_report(model, Kc, "lqg"))
    return reports


# --------------------------------------------------------------------------------------------
# Base-motion isolation: vehicle angular motion about an axis → pointing error on it

ISOLATION_HZ = (0.1, 0.2, 0.5, 1.0)
"""Where ``workbench design`` prints the isolation (the band of ship and vehicle motion)."""


@dataclass(frozen=True)
class AttitudePath:
    """How the vehicle attitude reaches the joint reference: ``kind`` ``"sensor"`` (an AHRS/INS
    used raw: its latency, its sample-and-hold and the tracker's), ``"estimator"`` (an attitude
    estimator propagating with the base gyro: taken as the base gyro's path, its hold the
    tracker's — an approximation) or ``"none"`` (a fixed reference: an installed or no
    tracker)."""

    kind: str = "none"
    name: str = ""
    latency_steps: int = 0  # plant steps
    hold_steps: int = 1  # plant steps between new references (the slower of sensor, tracker)

    def describe(self, dt: float) -> str:
        if self.kind == "none":
            return "attitude: none (the reference does not follow the vehicle)"
        hold = f"held {self.hold_steps * dt * 1e3:g} ms"
        if self.kind == "sensor":
            return (f"attitude: {self.name} used raw (latency {self.latency_steps * dt * 1e3:g} "
                    f"ms, {hold})")
        return f"attitude: {self.name} (gyro-propagated: the base gyro's path, {hold})"


def attitude_path(ctx) -> AttitudePath:
    """The scenario's attitude path to the tracker's reference (see :class:`AttitudePath`)."""
    from controllers.common import sensor_path

    cfg = ctx.scenario.config
    tracking = cfg.tracking
    if tracking is None or tracking.attitude == "installed":
        return AttitudePath()
    every_t = ctx.every(tracking.rate_hz, "tracking.rate_hz")
    if "." in tracking.attitude:
        return AttitudePath("estimator", tracking.attitude, 0, every_t)
    path = sensor_path(ctx, tracking.attitude)
    return AttitudePath("sensor", tracking.attitude, path.latency * path.every,
                        max(path.every, every_t))


def _hold(steps: int, every: int, w: np.ndarray, T: float) -> np.ndarray:
    """A sample-and-hold of ``steps`` plant steps seen at the controller period ``T``
    (``every`` plant steps): the average of its delays, ``(1/m)·Σ_{i<m} e^{−jωiT}``."""
    m = max(1, int(round(steps / every)))
    return np.mean([np.exp(-1j * w * i * T) for i in range(m)], axis=0)


def isolation(model: AxisModel, base, attitude: AttitudePath, feedforward: str,
              f_hz, reference_filter_hz: float | None = None, every: int = 1) -> np.ndarray:
    """Base-motion isolation [dB]: the pointing error on the axis per unit of the vehicle's
    rotation about it, at the frequencies ``f_hz``.

    The vehicle turns by ``ψ = e^{jωt}`` about the joint axis: the axis (relative angle ``θ``)
    feels the reaction ``d = −J·ψ̈ = J·ω²·ψ``, the dish gyro sees ``ω_joint + ψ̇`` and the base
    gyro ``ψ̇`` (``w`` of :func:`~controllers.synthesis.sampled_plant`), the tracker commands
    ``r = −ψ`` through the attitude path, and the cascade's rate feed-forward is ``−ψ̇`` through
    the base gyro (``"vehicle"``; ``"tracker"``: and the tracker's hold), or the filtered
    derivative of ``r`` (``"reference"``). The pointing error is the dish's inertial angle
    ``θ + ψ``; ``base`` is the closed loop of :func:`input_report` (inputs ``r``, ``w``, ``d``
    and ``w_ff``). Returns ``20·log10|1 + θ/ψ|``."""
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    w = 2.0 * math.pi * f
    T = model.T
    z = np.exp(1j * w * T)
    resp = base(z)  # (outputs, inputs, n)
    names = list(base.input_labels)
    G = {name: resp[0, j] for j, name in enumerate(names)}
    P = sampled_plant(model)
    H_base = P(z)[5, 2]  # base gyro reading per unit vehicle rate
    if attitude.kind == "sensor":
        H_att = np.exp(-1j * w * attitude.latency_steps * T / every) * _hold(
            attitude.hold_steps, every, w, T)
    elif attitude.kind == "estimator":
        H_att = H_base * _hold(attitude.hold_steps, every, w, T)
    else:
        H_att = np.zeros_like(z)
    r = -H_att
    theta = G["r"] * r + G["w"] * 1j * w + G["d"] * model.J * w**2
    if "w_ff" in G:
        if feedforward == "vehicle":
            ff = -H_base * 1j * w
        elif feedforward == "tracker":
            ff = -H_base * 1j * w * _hold(attitude.hold_steps, every, w, T)
        elif feedforward == "reference" and reference_filter_hz is not None:
            ff = reference_filter_ss(reference_filter_hz, T)(z)[0, 0] * r
        else:
            ff = np.zeros_like(z)
        theta = theta + G["w_ff"] * ff
    return 20.0 * np.log10(np.abs(1.0 + theta))


def design_report(scenario, axes=None) -> dict:
    """The design report of a scenario's controller (behind ``workbench design`` and
    ``wb.design``): ``{"scenario", "controller", "rate_hz", "latency_s", "axes": {name: …}}``; each
    axis carries the plant figures, its gains, its :class:`LoopReport` objects (``"reports"``),
    whose ``loop`` and ``closed`` are python-control systems, and for the built-in controllers
    the loop broken at the plant input (``"input"``: all loops closed, with its sensitivity
    peak), the measurement chain (``"measurement"``: text) and the base-motion isolation
    (``"isolation"``: ``{"frequency_hz": […], "isolation_db": […]}``, :data:`ISOLATION_HZ`).
    ``axes``: indices (default all three)."""
    import importlib

    from controllers.common import DesignContext, timing
    from workbench import AXES
    from workbench.components import CONTROLLERS
    from workbench.errors import WorkbenchError
    from workbench.models.antenna import build_plant

    axes = (0, 1, 2) if axes is None else axes

    cfg = scenario.config
    ctrl = cfg.controller
    if ctrl is None:
        raise WorkbenchError(f"{scenario.path or scenario.name}: no [controller] section to "
                             f"design")
    reports = {c.name: getattr(importlib.import_module(c.module), "report", None)
               for c in CONTROLLERS.components()}
    reports["cascade"] = _cascade_report  # until cascade.report models the chain itself
    report = reports.get(ctrl.type)
    if report is None:
        known = ", ".join(n for n, r in reports.items() if r is not None)
        raise WorkbenchError(f"controller {ctrl.type!r} has no design report (known: {known})")
    plant = build_plant(cfg)
    ctx = DesignContext(plant, 1.0 / cfg.rates.plant_hz, cfg.rates.plant_hz, scenario,
                        "controller", "controller")
    every, _, latency = timing(ctrl, ctx)
    per_axis = report(ctrl, ctx)
    out = {"scenario": scenario.name, "controller": ctrl.type, "rate_hz": ctrl.rate_hz,
           "latency_s": latency * ctx.dt, "axes": {}}
    attitude = attitude_path(ctx)
    for a in axes:
        gains, reports_a, *rest = per_axis[a]
        extra = rest[0] if rest else {}
        p = plant.params[a]
        entry = {"J_kg_m2": float(p[0]), "b_nms": float(p[1]), "coulomb_nm": float(p[2]),
                 "tau_max_nm": float(p[5]), "gains": {k: _plain(v) for k, v in gains.items()},
                 "reports": reports_a}
        model = extra.get("model")
        loop = extra.get("input")
        if model is not None and loop is not None:
            f = np.asarray(ISOLATION_HZ)
            iso = isolation(model, loop.base, attitude, extra.get("feedforward", "none"), f,
                            extra.get("reference_filter_hz"), every)
            entry["input"] = loop
            entry["measurement"] = (model.measurement.describe(ctx.dt)
                                    if model.measurement else []) + [attitude.describe(ctx.dt)]
            entry["feedforward"] = extra.get("feedforward", "none")
            entry["isolation"] = {"frequency_hz": f.tolist(), "isolation_db": iso.tolist()}
            entry["isolation_model"] = (model, loop.base, attitude,
                                        extra.get("feedforward", "none"),
                                        extra.get("reference_filter_hz"), every)
        if extra.get("filters"):
            entry["rate_filters"] = extra["filters"]
        if extra.get("transmission") is not None:
            entry["transmission"] = extra["transmission"]
        out["axes"][AXES[a]] = entry
    return out


def _cascade_report(cfg, ctx):
    """The cascade's report with its measurement chain: the gains it runs with (its own
    ``cascade_law``, as ``build_cascade`` calls it), analysed on the models of the signals the
    built law reads (:attr:`workbench.components.Model.sources`) and with its feed-forward."""
    import importlib

    from controllers.common import design_models, plant_transmission, timing
    from controllers.synthesis import CascadeGains
    from workbench.components import CONTROLLERS

    comp = CONTROLLERS.get("cascade")
    module = importlib.import_module(comp.module)
    built = comp.build(cfg, ctx)
    modes = {v: k for k, v in module.FF_MODES.items()}
    ff = modes.get(int(built.ints.get("feedforward", 0)), "none")
    every, T, latency = timing(cfg, ctx)
    trans = plant_transmission(ctx.plant)
    law = module.cascade_law(cfg, ctx.plant.params, ctx.dt, every, latency, ff, trans)
    src = built.sources
    rate = src.get("rate") or src.get("gyro")
    base = src.get("base") if src.get("rate") is None else None
    models = design_models(cfg, ctx, src.get("angle"), rate, base, flexible=True)
    designed = cfg.position_gain_per_s is None
    spec = cfg.design or module.CascadeDesign()
    fv, pm = (module.per_axis(x) for x in (spec.rate_crossover_hz, spec.rate_phase_margin_deg))
    out = []
    for a, m in enumerate(models):
        g = CascadeGains(law.kp[a], law.kpi[a], law.kv[a], law.kvi[a], law.filters[a])
        gains = {"position_gain_per_s": g.kp, "position_integral_per_s2": g.kpi,
                 "rate_gain_nms_per_rad": g.kv, "rate_integral_nm_per_rad": g.kvi}
        extra = {"model": m, "input": input_report(m, cascade_controller(m, g)),
                 "feedforward": ff, "reference_filter_hz": cfg.reference_filter_hz}
        if g.filters:
            extra["filters"] = _filters_text(spec, m)
        if m.transmission is not None:
            extra["transmission"] = transmission_report(
                m, g, pm[a] if designed else 60.0, fv[a] if designed else float("nan"),
                law.filters[a] if designed else None)
        out.append((gains, cascade_reports(m, g), extra))
    return out


def _filters_text(spec, model) -> list[str]:
    from controllers.synthesis import dominant_resonance

    a = AXES_INDEX.get(model.name, 0)
    out = []
    if spec.notch_hz is not None:
        hz = (dominant_resonance(model) if spec.notch_hz == "auto"
              else _per_axis(spec.notch_hz)[a])
        auto = " (auto: the dominant resonance)" if spec.notch_hz == "auto" else ""
        out.append(f"notch {hz:.4g} Hz{auto}, depth {spec.notch_depth_db:g} dB, width "
                   f"{spec.notch_width:g}")
    if spec.lowpass_hz is not None:
        out.append(f"low-pass {_per_axis(spec.lowpass_hz)[a]:.4g} Hz, ζ {spec.lowpass_damping:g}")
    return out


AXES_INDEX = {"azimuth": 0, "cross_level": 1, "elevation": 2}


def _per_axis(v):
    return list(v) if isinstance(v, (list, tuple)) else [v] * 3


def _plain(v):
    import numpy as np

    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v
