"""Reports of designed loops: margins, crossovers, closed-loop poles and bandwidth.

Everything is computed on the sampled axis model of :mod:`controllers.design` (exact ZOH and the
command latency), so the numbers are those of the loop that runs:

- margins and crossovers: ``control.stability_margins`` of the discrete loop, ``method="frd"``
  (its default 'poly' method mislocates the crossovers of sampled loops whose z-polynomials have
  roots near ``z = 1``), plus the smallest *gain-increase* margin from a scan of the phase above
  the crossover (a PID loop on a double integrator is conditionally stable: python-control then
  reports the gain-*decrease* margin below the crossover);
- closed-loop poles: ``control.poles`` of the interconnected closed loop (``control.interconnect``
  of the plant and the controller as it runs: derivative on the measurement, setpoint weight),
  their s-plane equivalents by ``control.damp``;
- ``bandwidth_hz``: the −3 dB frequency of the closed loop from the reference, by bisection on
  ``|T(e^{jωT})|`` — ``control.bandwidth`` 0.10 evaluates a discrete system at ``s = jω`` instead
  of ``z = e^{jωT}``; ``continuous_bandwidth_hz`` is ``control.bandwidth`` of the continuous
  equivalent (sampling as a Padé delay of ``T/2``) as a cross-check.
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
    response_at,
    sampled_plant,
)


def _ct():
    import control as ct

    return ct


def lqg_controller(model: AxisModel, d: LqgDesign):
    """The LQG law (Kalman measurement update, then ``u = −K·[∫e, x̂ − r]``, then the prediction)
    as a discrete ``StateSpace``: inputs ``theta`` (measured) and ``r``, output ``u``, states
    ``[∫e, x̂_pred]``."""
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
    return ct.ss(Ac, Bc, Cc, Dc, T, inputs=["theta", "r"], outputs="u", name="lqg")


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
                "poles": [[float(p.real), float(p.imag)] for p in self.poles],
                "poles_hz": [float(w / (2 * math.pi)) for w in wn],
                "poles_damping": [float(x) for x in zeta]}


def _db(x: float) -> float:
    return 20.0 * math.log10(x) if x > 0 and math.isfinite(x) else float("inf")


def bandwidth_hz(closed) -> float:
    """First frequency where the closed loop's gain falls 3 dB below its DC gain [Hz]."""
    from scipy.optimize import brentq

    T = closed.dt
    dc = abs(complex(np.squeeze(closed(1.0))))
    level = dc / math.sqrt(2.0)
    w = np.logspace(-3, math.log10(math.pi / T), 4000)
    mag = np.abs(np.squeeze(closed(np.exp(1j * w * T))))
    below = np.flatnonzero(mag < level)
    if below.size == 0:
        return float("inf")
    j = below[0]
    if j == 0:
        return float(w[0] / (2 * math.pi))
    f = lambda x: abs(response_at(closed, x)) - level  # noqa: E731
    return float(brentq(f, w[j - 1], w[j]) / (2 * math.pi))


def _upper_gain_margin(loop, wgc: float) -> tuple[float, float]:
    """Smallest gain-increase margin [dB] over the phase crossings above the crossover, and
    where [Hz] (``inf``/``nan`` if the phase never crosses −180° there)."""
    T = loop.dt
    w = np.logspace(math.log10(max(wgc, 1e-3)), math.log10(math.pi / T * 0.9999), 6000)
    resp = np.squeeze(loop(np.exp(1j * w * T)))
    phase = np.unwrap(np.angle(resp))
    k = np.floor((phase + math.pi) / (2 * math.pi))  # crossing −180° (mod 360°) changes k
    idx = np.flatnonzero(np.diff(k) != 0)
    margins = [(-_db(abs(resp[j])), w[j] / (2 * math.pi)) for j in idx if abs(resp[j]) < 1.0]
    if not margins:
        return float("inf"), float("nan")
    best = min(margins)
    return float(best[0]), float(best[1])


def loop_report(name: str, loop, closed, continuous_closed=None) -> LoopReport:
    """Margins (``control.stability_margins`` on the discrete loop), poles, bandwidth."""
    ct = _ct()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control notes its fall-back to the 'frd' method
        # 'frd' (crossings located on the frequency response, then refined): the 'poly' method
        # mislocates crossovers of sampled loops whose z-polynomials have roots near z = 1.
        gm, pm, _, wpc, wgc, _ = ct.stability_margins(loop, method="frd")
    cbw = float("nan")
    if continuous_closed is not None:
        cbw = float(ct.bandwidth(continuous_closed) / (2 * math.pi))
    return LoopReport(name, _db(gm), float(pm), float(wgc / (2 * math.pi)),
                      float(wpc / (2 * math.pi)) if np.isfinite(wpc) else float("nan"),
                      *_upper_gain_margin(loop, float(wgc)), np.asarray(ct.poles(closed)),
                      bandwidth_hz(closed), cbw, loop, closed)


def _pade_delay(model: AxisModel):
    ct = _ct()
    num, den = ct.pade(model.T / 2.0 + model.delay_s, 3)
    return ct.tf(num, den)


def pid_controller(g: PidGains, T: float, b_weight: float = 1.0):
    """The compiled PID as a two-input discrete ``StateSpace`` (inputs ``r``, ``theta``; output
    ``u``): P on ``b_w·r − θ``, I on ``r − θ``, D on ``−θ``. States: the integrator and the
    derivative filter (``bd·(z − 1)/(z − a) = bd·(1 + (a − 1)/(z − a))``)."""
    ct = _ct()
    a = g.tf / (g.tf + T)
    bd = g.kd / (g.tf + T)
    A = np.array([[1.0, 0.0], [0.0, a]])
    Bm = np.array([[g.ki * T, -g.ki * T], [0.0, 1.0]])
    C = np.array([[1.0, -bd * (a - 1.0)]])
    D = np.array([[b_weight * g.kp, -g.kp - bd]])
    return ct.ss(A, Bm, C, D, T, inputs=["r", "theta"], outputs="u", name="pid")


def pid_report(model: AxisModel, g: PidGains, b_weight: float = 1.0) -> LoopReport:
    """The PID loop on the sampled axis, broken at the plant input (``L = C(z)·G(z)``, the same
    whether the derivative acts on the error or on the measurement), and the closed loop from the
    reference as the compiled law runs it (derivative on the measurement, setpoint weight)."""
    ct = _ct()
    P = sampled_plant(model)
    L = ct.ss(pid_tf(g, model.T)) * P[0, 0]
    closed = ct.interconnect([P, pid_controller(g, model.T, b_weight)], inputs="r",
                             outputs="theta", check_unused=False)
    s = ct.tf("s")
    C_ref = b_weight * g.kp + (g.ki / s if g.ki else 0)
    Cc = g.kp + (g.ki / s if g.ki else 0) + (g.kd * s / (g.tf * s + 1) if g.kd else 0)
    Gc = ct.tf([1.0], [model.J, model.b, 0.0]) * _pade_delay(model)
    continuous = ct.minreal(ct.tf(C_ref * ct.feedback(Gc, Cc)), verbose=False)
    return loop_report("position", L, closed, continuous)


def cascade_reports(model: AxisModel, g: CascadeGains) -> list[LoopReport]:
    """Inner loop (broken at the rate error, closed from ``ω_ref``) and outer loop (broken at the
    position error with the rate loop closed, closed from ``r``)."""
    ct = _ct()
    P, Cv, Cp, s_rate, s_pos = cascade_blocks(model, g)
    Pw = rate_plant(model)
    L_v = Cv * Pw
    inner = ct.interconnect([Pw, Cv, s_rate], inputs="w_ref", outputs="omega", check_unused=False)
    L_p = ct.interconnect([P, Cv, Cp, s_rate], inputs="e", outputs="theta", check_unused=False)
    outer = ct.interconnect([P, Cv, Cp, s_rate, s_pos], inputs="r", outputs="theta",
                            check_unused=False)
    return [loop_report("rate", L_v, inner), loop_report("position", L_p, outer)]


def lqg_reports(model: AxisModel, d: LqgDesign, observer: bool) -> list[LoopReport]:
    """State-feedback loop (broken at the plant input) and, with the observer, the LQG loop."""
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
        P = sampled_plant(model)
        Kc = lqg_controller(model, d)
        L = -(Kc[0, 0] * P[0, 0])
        closed = ct.interconnect([P, Kc], inputs="r", outputs="theta", check_unused=False)
        reports.append(loop_report("lqg", L, closed))
    return reports


def design_report(scenario, axes=None) -> dict:
    """The design report of a scenario's controller (behind ``workbench design`` and
    ``wb.design``): ``{"scenario", "controller", "rate_hz", "latency_s", "axes": {name: …}}``; each
    axis carries the plant figures, its gains and its :class:`LoopReport` objects
    (``"reports"``), whose ``loop`` and ``closed`` are python-control systems. ``axes``: indices
    (default all three)."""
    import importlib

    from controllers.common import DesignContext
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
    report = reports.get(ctrl.type)
    if report is None:
        known = ", ".join(n for n, r in reports.items() if r is not None)
        raise WorkbenchError(f"controller {ctrl.type!r} has no design report (known: {known})")
    plant = build_plant(cfg)
    ctx = DesignContext(plant, 1.0 / cfg.rates.plant_hz, cfg.rates.plant_hz)
    per_axis = report(ctrl, ctx)
    out = {"scenario": scenario.name, "controller": ctrl.type, "rate_hz": ctrl.rate_hz,
           "latency_s": ctrl.latency_s, "axes": {}}
    for a in axes:
        gains, reports = per_axis[a]
        p = plant.params[a]
        out["axes"][AXES[a]] = {"J_kg_m2": float(p[0]), "b_nms": float(p[1]),
                                "coulomb_nm": float(p[2]), "tau_max_nm": float(p[5]),
                                "gains": {k: _plain(v) for k, v in gains.items()},
                                "reports": reports}
    return out


def _plain(v):
    import numpy as np

    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v
