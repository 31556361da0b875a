"""Controller design from specifications, on the sampled linear axis model (python-control).

The model of an axis is ``G(s) = 1/(J s² + b s)`` with the antenna's actual inertia ``J`` and
viscous friction ``b``; Coulomb friction is ignored (not linearised: at the rates a tracking
antenna runs it is a relay of constant height, which the integrator rejects like a torque step).
It is sampled *exactly* — ZOH at the controller period ``T`` (:func:`control.c2d`), plus the
command latency as delay states (whole periods and the fractional remainder) — so the margins,
crossovers and poles reported here are those of the loop that runs, not of a continuous sketch.

Loop shaping
    ``design_pid``: for a crossover ``ω_c`` and phase margin ``φ_m``, the loop must satisfy
    ``C(e^{jω_cT})·G(e^{jω_cT}) = −e^{jφ_m}``. With the integral corner ``ω_i = ratio·ω_c``
    (``K_i = K_p·ω_i``) and the derivative filter fixed, ``C`` is linear in ``(K_p, K_d)``, so
    the two real equations give them exactly. The controller ``C(z)`` is the compiled law's own
    discretisation (forward-Euler integrator, backward-Euler filtered derivative), so the design
    holds for the running law, not for an emulation of a continuous PID.
    ``design_cascade``: the same for the inner rate PI (``ω_v``, ``φ_v``: two equations, two
    gains), then the outer position gain from ``|L_p(e^{jω_pT})| = 1`` on the closed inner loop.

LQR/LQE
    ``design_lqg``: ``control.dlqr`` (or ``control.lqr``) on ``[∫e, θ, ω]`` and ``control.dlqe``
    on the angle measurement (:mod:`controllers.lqg`).

Margins, poles and bandwidths of the designed loops: :mod:`controllers.report`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from controllers.common import AxisModel
from workbench.errors import WorkbenchError


def _ct():
    import control as ct

    return ct


# --------------------------------------------------------------------------------------------
# The sampled axis model

def axis_ss(model: AxisModel):
    """Continuous state space of the axis: states and outputs ``[θ, ω]``, input ``τ``."""
    ct = _ct()
    A = [[0.0, 1.0], [0.0, -model.b / model.J]]
    return ct.ss(A, [[0.0], [1.0 / model.J]], np.eye(2), np.zeros((2, 1)))


def _zoh(model: AxisModel, h: float):
    """``(Φ(h), Γ(h))`` of the axis for a ZOH step ``h`` (``control.c2d``)."""
    if h <= 0.0:
        return np.eye(2), np.zeros((2, 1))
    d = _ct().c2d(axis_ss(model), h, "zoh")
    return np.asarray(d.A, dtype=float), np.asarray(d.B, dtype=float)


def sampled_matrices(model: AxisModel) -> tuple[np.ndarray, np.ndarray]:
    """``(Φ, Γ)`` of the axis sampled at ``T`` with the command latency as delay states.

    State ``[θ, ω, u_{k−1}, …, u_{k−p}]``. A delay ``d = mT + δ`` (``0 ≤ δ < T``) applies
    ``u_{k−m−1}`` for the first ``δ`` of a period and ``u_{k−m}`` for the rest:
    ``x⁺ = Φ(T)x + Φ(T−δ)Γ(δ)·u_{k−m−1} + Γ(T−δ)·u_{k−m}`` (the modified z-transform).
    """
    T = model.T
    m = int(math.floor(model.delay_s / T + 1e-9))
    delta = model.delay_s - m * T
    if delta < 1e-12 * T:
        delta = 0.0
    phi, _ = _zoh(model, T)
    phi_rest, gam0 = _zoh(model, T - delta)
    _, gam_d = _zoh(model, delta)
    gam1 = phi_rest @ gam_d
    p = m + (1 if delta > 0.0 else 0)
    n = 2 + p
    A = np.zeros((n, n))
    Bm = np.zeros((n, 1))
    A[:2, :2] = phi
    taps = {m: gam0}
    if delta > 0.0:
        taps[m + 1] = gam1
    for j, g in taps.items():
        if j == 0:
            Bm[:2] += g
        else:
            A[:2, 1 + j:2 + j] += g  # u_{k−j} is state 2 + (j − 1)
    if p:
        Bm[2, 0] = 1.0
        for j in range(1, p):
            A[2 + j, 1 + j] = 1.0
    return A, Bm


def sampled_plant(model: AxisModel):
    """The sampled axis as a discrete ``StateSpace``: input ``u``, outputs ``theta``, ``omega``."""
    ct = _ct()
    A, Bm = sampled_matrices(model)
    C = np.zeros((2, A.shape[0]))
    C[0, 0] = C[1, 1] = 1.0
    return ct.ss(A, Bm, C, np.zeros((2, 1)), model.T, inputs="u", outputs=["theta", "omega"],
                 name="axis")


def rate_plant(model: AxisModel):
    """The sampled axis from ``u`` to ``omega`` without the angle state (which the rate does not
    see: keeping it would leave an unobservable pole at ``z = 1`` in the rate loop)."""
    ct = _ct()
    A, Bm = sampled_matrices(model)
    C = np.zeros((1, A.shape[0] - 1))
    C[0, 0] = 1.0
    return ct.ss(A[1:, 1:], Bm[1:], C, np.zeros((1, 1)), model.T, inputs="u", outputs="omega",
                 name="rate_axis")


def response_at(sys, w: float) -> complex:
    """Frequency response of a discrete SISO system at ``ω`` [rad/s]."""
    return complex(np.squeeze(sys(np.exp(1j * w * sys.dt))))


# --------------------------------------------------------------------------------------------
# PID

@dataclass(frozen=True)
class PidGains:
    """Parallel PID ``u = K_p·e + K_i·∫e + K_d·ė_f`` with ``ė_f`` filtered by ``1/(T_f s + 1)``."""

    kp: float  # N·m/rad
    ki: float  # N·m/(rad·s)
    kd: float  # N·m·s/rad
    tf: float  # derivative filter time constant [s]


def pid_tf(g: PidGains, T: float):
    """The compiled PID's discrete transfer function (error → torque), for loop analysis:
    ``K_p + K_i·T/(z − 1) + K_d/(T_f + T)·(z − 1)/(z − a)``, ``a = T_f/(T_f + T)``."""
    ct = _ct()
    z = ct.tf([1.0, 0.0], [1.0], T)
    C = ct.tf([g.kp], [1.0], T)
    if g.ki:
        C = C + g.ki * T / (z - 1)
    if g.kd:
        a = g.tf / (g.tf + T)
        C = C + (g.kd / (g.tf + T)) * (z - 1) / (z - a)
    return C


@functools.lru_cache(maxsize=512)  # design-time work: a sweep re-runs the same designs
def design_pid(model: AxisModel, crossover_hz: float, phase_margin_deg: float,
               integral_ratio: float = 0.2, derivative_filter_hz: float | None = None) -> PidGains:
    """PID gains that put the loop's crossover at ``crossover_hz`` with ``phase_margin_deg``.

    Parameters
    ----------
    model : AxisModel
        The axis, its controller period and latency.
    crossover_hz, phase_margin_deg : float
        The loop-gain crossover and the phase margin there.
    integral_ratio : float
        Integral corner over crossover, ``ω_i/ω_c`` (0: a PD controller).
    derivative_filter_hz : float, optional
        Corner of the derivative filter (default 10× the crossover, at most a fifth of the
        controller rate).
    """
    wc = 2.0 * math.pi * crossover_hz
    T = model.T
    if wc * T >= math.pi:
        raise WorkbenchError(f"controller.design: crossover {crossover_hz:g} Hz is above the "
                             f"controller's Nyquist frequency {0.5 / T:g} Hz")
    fd = min(10.0 * crossover_hz, 0.2 / T) if derivative_filter_hz is None else \
        derivative_filter_hz
    tf = 1.0 / (2.0 * math.pi * fd)
    z0 = np.exp(1j * wc * T)
    G = response_at(sampled_plant(model)[0, 0], wc)
    c_req = -np.exp(1j * math.radians(phase_margin_deg)) / G
    alpha = 1.0 + integral_ratio * wc * T / (z0 - 1.0)  # coefficient of K_p (K_i = K_p·ω_i)
    beta = (z0 - 1.0) / ((tf + T) * (z0 - tf / (tf + T)))  # coefficient of K_d
    M = np.array([[alpha.real, beta.real], [alpha.imag, beta.imag]])
    kp, kd = np.linalg.solve(M, [c_req.real, c_req.imag])
    if not (kp > 0.0 and kd >= 0.0):
        raise WorkbenchError(
            f"controller.design: no PID with positive gains gives {phase_margin_deg:g}° phase "
            f"margin at {crossover_hz:g} Hz on the {model.name or 'axis'} (K_p = {kp:.3g}, "
            f"K_d = {kd:.3g}); lower the crossover or the phase margin, or raise "
            f"derivative_filter_hz")
    return PidGains(float(kp), float(kp * integral_ratio * wc), float(kd), tf)


# --------------------------------------------------------------------------------------------
# Cascade: rate PI inside, position P/PI outside

@dataclass(frozen=True)
class CascadeGains:
    """``ω_ref = K_p·e + K_pi·∫e`` [rad/s], ``τ = K_v·(ω_ref − ω) + K_vi·∫(ω_ref − ω)`` [N·m]."""

    kp: float  # 1/s
    kpi: float  # 1/s²
    kv: float  # N·m·s/rad
    kvi: float  # N·m/rad


def pi_tf(kp: float, ki: float, T: float):
    """Discrete PI with a forward-Euler integrator: ``K_p + K_i·T/(z − 1)``."""
    ct = _ct()
    z = ct.tf([1.0, 0.0], [1.0], T)
    C = ct.tf([kp], [1.0], T)
    return C + ki * T / (z - 1) if ki else C


@functools.lru_cache(maxsize=512)  # design-time work: a sweep re-runs the same designs
def design_cascade(model: AxisModel, rate_crossover_hz: float, rate_phase_margin_deg: float,
                   position_crossover_hz: float, position_integral_ratio: float = 0.0
                   ) -> CascadeGains:
    """Rate PI for ``rate_crossover_hz``/``rate_phase_margin_deg`` (exact, on the sampled rate
    plant), then the position gain that puts the outer crossover at ``position_crossover_hz``
    (outer integral corner ``position_integral_ratio·ω_p``, 0: a P position loop)."""
    T = model.T
    wv = 2.0 * math.pi * rate_crossover_hz
    wp = 2.0 * math.pi * position_crossover_hz
    if wv * T >= math.pi:
        raise WorkbenchError(f"controller.design: rate crossover {rate_crossover_hz:g} Hz is "
                             f"above the Nyquist frequency {0.5 / T:g} Hz")
    if position_crossover_hz >= rate_crossover_hz:
        raise WorkbenchError("controller.design: the position crossover must lie below the rate "
                             "crossover (typically 3–10× below)")
    z0 = np.exp(1j * wv * T)
    G = response_at(rate_plant(model), wv)
    c_req = -np.exp(1j * math.radians(rate_phase_margin_deg)) / G
    beta = T / (z0 - 1.0)
    M = np.array([[1.0, beta.real], [0.0, beta.imag]])
    kv, kvi = np.linalg.solve(M, [c_req.real, c_req.imag])
    if not (kv > 0.0 and kvi >= 0.0):
        raise WorkbenchError(
            f"controller.design: no rate PI with positive gains gives {rate_phase_margin_deg:g}° "
            f"at {rate_crossover_hz:g} Hz on the {model.name or 'axis'} (K_v = {kv:.3g}, "
            f"K_vi = {kvi:.3g}); lower the rate phase margin")
    outer = position_plant(model, float(kv), float(kvi))
    z1 = np.exp(1j * wp * T)
    shape = 1.0 + position_integral_ratio * wp * T / (z1 - 1.0)
    kp = 1.0 / abs(shape * response_at(outer, wp))
    return CascadeGains(float(kp), float(kp * position_integral_ratio * wp), float(kv), float(kvi))


def cascade_blocks(model: AxisModel, g: CascadeGains):
    """The cascade's blocks as named python-control systems: plant, rate PI, position P/PI and
    the two summing junctions (``e_w = w_ref − omega``, ``e = r − theta``)."""
    ct = _ct()
    T = model.T
    P = sampled_plant(model)
    Cv = ct.ss(pi_tf(g.kv, g.kvi, T), inputs="e_w", outputs="u", name="rate_pi")
    Cp = ct.ss(pi_tf(g.kp, g.kpi, T), inputs="e", outputs="w_ref", name="position")
    s_rate = ct.summing_junction(inputs=["w_ref", "-omega"], output="e_w", dt=T, name="s_rate")
    s_pos = ct.summing_junction(inputs=["r", "-theta"], output="e", dt=T, name="s_pos")
    return P, Cv, Cp, s_rate, s_pos


def position_plant(model: AxisModel, kv: float, kvi: float):
    """``θ/ω_ref`` with the rate loop closed (what the position loop controls)."""
    ct = _ct()
    P, Cv, _, s_rate, _ = cascade_blocks(model, CascadeGains(1.0, 0.0, kv, kvi))
    return ct.interconnect([P, Cv, s_rate], inputs="w_ref", outputs="theta", check_unused=False)


# --------------------------------------------------------------------------------------------
# LQR with integral action and the Kalman predictor

def lqr_model(model: AxisModel):
    """Continuous ``(A, B)`` of ``[∫e, θ, ω]`` (``d∫e/dt = θ − r``) and the sampled augmented
    ``(Φ, Γ)`` of ``[∫e, θ, ω, delays…]`` with the controller's forward-Euler integrator
    ``∫e⁺ = ∫e + T·(θ − r)``."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -model.b / model.J]])
    Bc = np.array([[0.0], [0.0], [1.0 / model.J]])
    Ap, Bp = sampled_matrices(model)
    n = Ap.shape[0]
    Ad = np.zeros((n + 1, n + 1))
    Ad[0, 0], Ad[0, 1] = 1.0, model.T
    Ad[1:, 1:] = Ap
    Bd = np.zeros((n + 1, 1))
    Bd[1:] = Bp
    return A, Bc, Ad, Bd


@dataclass(frozen=True)
class LqgDesign:
    """Gains of one axis: ``u = −K·[∫e, θ̂ − r, ω̂ − ṙ, delays…]``; Kalman predictor ``L``
    (``control.dlqe``) and its measurement-update form ``M`` (``L = Φ_p·M``)."""

    K: np.ndarray  # (n + 1,)
    poles: np.ndarray  # regulator poles (z)
    L: np.ndarray  # (n,)
    M: np.ndarray  # (n,)
    observer_poles: np.ndarray  # z
    phi: np.ndarray  # plant part (n, n)
    gamma: np.ndarray  # (n,)
    method: str = "dlqr"


def design_lqg(model: AxisModel, q, r: float, angle_noise: float, torque_noise: float,
               method: str = "dlqr") -> LqgDesign:
    """LQR on ``[∫e, θ, ω]`` and the stationary Kalman filter on angle measurements.

    ``method = "dlqr"``: ``control.dlqr`` on the sampled augmented model (weights ``Q·T``, ``R·T``
    so the per-sample cost approximates ``∫(xᵀQx + Ru²)dt``; latency states weighted 0).
    ``"lqr"``: ``control.lqr`` on the continuous model, the gain applied at the sample rate
    (emulation; the latency states get gain 0). The Kalman filter (``control.dlqe``) models the
    disturbance as a white torque ``σ_τ`` held over each sample and the angle noise ``σ_θ``.
    """
    ct = _ct()
    A, Bc, Ad, Bd = lqr_model(model)
    n = Ad.shape[0]
    Q = np.diag(np.asarray(q, dtype=float))
    if method == "lqr":
        K3, _, _ = ct.lqr(A, Bc, Q, np.array([[r]]))
        K = np.zeros(n)
        K[:3] = np.asarray(K3).ravel()
    else:
        Qd = np.zeros((n, n))
        Qd[:3, :3] = Q * model.T
        K, _, _ = ct.dlqr(Ad, Bd, Qd, np.array([[r * model.T]]))
        K = np.asarray(K).ravel()
    poles = np.linalg.eigvals(Ad - Bd @ K[None, :])
    phi, gamma = Ad[1:, 1:], Bd[1:, 0]
    _, gam_T = _zoh(model, model.T)
    G = np.zeros((n - 1, 1))
    G[:2] = gam_T
    C = np.zeros((1, n - 1))
    C[0, 0] = 1.0
    RN = np.array([[angle_noise**2]])
    L, P, obs = ct.dlqe(phi, G, C, np.array([[torque_noise**2]]), RN)
    M = P @ C.T @ np.linalg.inv(C @ P @ C.T + RN)
    return LqgDesign(K, poles, np.asarray(L).ravel(), M.ravel(), np.asarray(obs), phi, gamma,
                     method)
