"""Controller design from specifications, on the sampled linear axis model (python-control).

The model of an axis is ``G(s) = 1/(J s² + b s)`` with the antenna's actual inertia ``J`` and
viscous friction ``b``; Coulomb friction is ignored (not linearised: at the rates a tracking
antenna runs it is a relay of constant height, which the integrator rejects like a torque step).
It is sampled *exactly* — ZOH at the controller period ``T`` (:func:`control.c2d`), plus the
computation delay as delay states (whole periods and the fractional remainder) — so the margins,
crossovers and poles reported here are those of the loop that runs, not of a continuous sketch.
With a :class:`~controllers.common.Measurement` (what the loops read: sensors with their rates,
bandwidths and latencies, an estimator) the model is the loop lifted over a controller period at
the plant step (:func:`measured_matrices`), and the designs below hold on the *measured* angle
and rate.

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

import math
from dataclasses import dataclass

import numpy as np

from controllers.common import AxisModel
from workbench.components.design_cache import cached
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


def chain_matrices(model: AxisModel) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the axis's linear chain (:attr:`AxisModel.transmission`), states
    ``[θ_l, θ̇_l, θ_m, θ̇_m, θ_1, θ̇_1, (θ_2, θ̇_2)]`` — the load hub first (what the encoders and
    gyros read), then the motor side and the configured structural modes — input the motor
    torque. The plant's own linear equations
    (:func:`workbench.models.plant.transmission.linear_system`: the belt in contact, no backlash,
    no Coulomb friction, the hub's viscous ``b``); without a transmission the rigid ``[θ, ω]``."""
    if model.transmission is None:
        return (np.array([[0.0, 1.0], [0.0, -model.b / model.J]]),
                np.array([0.0, 1.0 / model.J]))
    from workbench.models.plant.transmission import T_ON1, T_ON2, linear_system

    row = np.asarray(model.transmission, dtype=float)[None, :]
    A, B = linear_system(row, 0, model.b)
    order = [2, 3, 0, 1] + [4, 5] * bool(row[0, T_ON1]) + [6, 7] * bool(row[0, T_ON2])
    return A[np.ix_(order, order)], B[order]


def plant_ss(model: AxisModel):
    """Continuous state space of the axis, from the motor torque to the hub's ``[θ, ω]`` (the
    rigid :func:`axis_ss`, or the chain of :func:`chain_matrices`)."""
    if model.transmission is None:
        return axis_ss(model)
    A, B = chain_matrices(model)
    C = np.zeros((2, A.shape[0]))
    C[0, 0] = C[1, 1] = 1.0
    return _ct().ss(A, B[:, None], C, np.zeros((2, 1)))


def _nx(model: AxisModel) -> int:
    return 2 if model.transmission is None else chain_matrices(model)[0].shape[0]


def _zoh(model: AxisModel, h: float):
    """``(Φ(h), Γ(h))`` of the axis for a ZOH step ``h`` (``control.c2d``)."""
    n = _nx(model)
    if h <= 0.0:
        return np.eye(n), np.zeros((n, 1))
    d = _ct().c2d(plant_ss(model), h, "zoh")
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
    nx = phi.shape[0]  # 2: the rigid axis; more: the chain of a transmission
    n = nx + p
    A = np.zeros((n, n))
    Bm = np.zeros((n, 1))
    A[:nx, :nx] = phi
    taps = {m: gam0}
    if delta > 0.0:
        taps[m + 1] = gam1
    for j, g in taps.items():
        if j == 0:
            Bm[:nx] += g
        else:
            A[:nx, nx - 1 + j:nx + j] += g  # u_{k−j} is state nx + (j − 1)
    if p:
        Bm[nx, 0] = 1.0
        for j in range(1, p):
            A[nx + j, nx - 1 + j] = 1.0
    return A, Bm


PLANT_INPUTS = ["u", "d", "w"]
"""Inputs of :func:`sampled_plant`: the command ``u`` (through the computation delay), a torque
``d`` at the plant input (after the delay, where the scenario's open-loop input is added) and the
vehicle's angular rate ``w`` about the axis (what the dish gyro sees besides the joint rate, and
the base gyro alone)."""
PLANT_OUTPUTS = ["theta", "omega", "theta_m", "omega_m", "tau", "omega_b"]
"""Outputs of :func:`sampled_plant` at the controller's samples: the true angle and rate, the
angle and rate as the controller reads them (through its :class:`~controllers.common.Measurement`),
the torque applied in the sample's plant step (delayed command + ``d``) and the base gyro's
reading."""


def sampled_plant(model: AxisModel):
    """The sampled axis as a discrete ``StateSpace`` at the controller period: inputs
    :data:`PLANT_INPUTS`, outputs :data:`PLANT_OUTPUTS`.

    Without a measurement chain the states are :func:`sampled_matrices`' (the angle and rate read
    at once: ``theta_m = theta``). With one (:func:`measured_matrices`) the model is the loop's
    exact lifting over a controller period, at the plant step."""
    ct = _ct()
    if model.measurement is not None:
        A, B, C, D, _ = measured_matrices(model)
    else:
        A, B, C, D = _ideal_matrices(model)
    return ct.ss(A, B, C, D, model.T, inputs=PLANT_INPUTS, outputs=PLANT_OUTPUTS, name="axis")


def _ideal_matrices(model: AxisModel):
    A, Bu = sampled_matrices(model)
    n = A.shape[0]
    _, gam = _zoh(model, model.T)
    nx = gam.shape[0]
    B = np.zeros((n, 3))
    B[:, 0] = Bu[:, 0]
    B[:nx, 1] = gam[:, 0]
    C = np.zeros((6, n))
    D = np.zeros((6, 3))
    C[0, 0] = C[2, 0] = C[1, 1] = C[3, 1] = 1.0
    p = n - nx  # the oldest command in the delay line acts at the start of the period
    if p:
        C[4, nx - 1 + p] = 1.0
    else:
        D[4, 0] = 1.0
    D[4, 1] = 1.0
    D[5, 2] = 1.0
    return A, B, C, D


def _schedule(path_every: int, N: int, latency: int, lowpass: float, name: str):
    """When a stage of period ``path_every`` plant steps updates within a controller period of
    ``N`` steps: ``(phases, latency, lowpass, hold, note)``. Exact when its period divides the
    controller's; a slower stage is run at the controller's instants with its latency and
    filter converted, and its sample-and-hold replaced by the average over ``hold`` periods."""
    if N % path_every == 0:
        return [j for j in range(N) if j % path_every == 0], latency, lowpass, 1, None
    m = max(1, int(round(path_every / N)))
    note = (f"{name}: its period ({path_every} plant steps) is not a divisor of the controller's "
            f"({N}): modelled at the controller's samples, its hold as an average (approximate)")
    return [0], latency * m, lowpass ** (1.0 / m) if lowpass else 0.0, m, note


def measured_matrices(model: AxisModel):
    """``(A, B, C, D, notes)`` of the axis, its computation delay and its measurement chain, lifted
    exactly over one controller period (inputs :data:`PLANT_INPUTS`, outputs
    :data:`PLANT_OUTPUTS`).

    The state at a controller sample, before the stages due then run: the axis ``[θ, ω]``, the
    held command and the delay line of the commands (``latency`` plant steps, as the loop's
    command ring), and for each sensor its filter, delay line and reading, and the estimator's
    state and outputs. Plant step by plant step, as :mod:`workbench.sim.loop` runs them: the due
    sensors sample the truth (encoder ``θ``; dish gyro ``ω + w``; base gyro ``w``), the estimator
    updates on ``[angle, dish − base rate]``, at the sample the controller reads and commands
    ``u``, the command ``latency`` steps old (plus ``d``) drives the axis for one step (exact ZOH).
    The period's map is linear; its matrices are those of the step applied to the unit vectors."""
    meas = model.measurement
    assert meas is not None
    dt = model.plant_dt or model.T
    N = int(round(model.T / dt))
    L = int(round(model.delay_s / dt))
    phi, gam = _zoh(model, dt)
    gam = gam[:, 0]
    notes: list[str] = []
    index: dict[str, slice] = {}

    def alloc(name, n):
        start = max((s.stop for s in index.values()), default=0)
        index[name] = slice(start, start + n)

    alloc("x", phi.shape[0])
    alloc("cmd", 1)
    alloc("ring", L)
    paths = {}
    for role in ("angle", "rate", "base"):
        path = getattr(meas, role)
        if path is None:
            continue
        phases, lat, a, hold, note = _schedule(path.every, N, path.latency, path.lowpass,
                                               f"sensor {path.name!r}")
        if note:
            notes.append(note)
        paths[role] = (phases, lat, a, hold)
        alloc(f"{role}.lpf", 1 if a else 0)
        alloc(f"{role}.line", lat)
        alloc(f"{role}.avg", hold - 1)
        alloc(f"{role}.out", 1)
    est = meas.estimator
    if est is not None:
        Ae, Be, Ce, De = est.matrices()
        est_phases, *_, note = _schedule(est.every, N, 0, 0.0, f"estimator {est.name!r}")
        if note:
            notes.append(note)
        alloc("est.x", Ae.shape[0])
        alloc("est.out", 2)
    n = max(s.stop for s in index.values())

    def v(s, name):
        return s[index[name]]

    def sense(s, j, theta, omega, w):
        truth = {"angle": theta, "rate": omega + w, "base": w}
        for role, (phases, lat, a, hold) in paths.items():
            if j not in phases:
                continue
            u = truth[role]
            if a:
                u = a * v(s, f"{role}.lpf")[0] + (1.0 - a) * u
                v(s, f"{role}.lpf")[0] = u
            if lat:
                line = v(s, f"{role}.line")
                held = line[-1]
                line[1:] = line[:-1].copy()
                line[0] = u
                u = held
            if hold > 1:
                avg = v(s, f"{role}.avg")
                out = (u + avg.sum()) / hold
                avg[1:] = avg[:-1].copy()
                avg[0] = u
                u = out
            v(s, f"{role}.out")[0] = u
        if est is not None and j in est_phases:
            z = np.array([reading(s, "angle", theta), reading(s, "rate", omega + w)
                          - reading(s, "base", 0.0)])
            xe = Ae @ v(s, "est.x") + Be @ z
            v(s, "est.x")[:] = xe
            v(s, "est.out")[:] = Ce @ xe + De @ z

    def reading(s, role, default):
        return v(s, f"{role}.out")[0] if role in paths else default

    def outputs(s, theta, omega, w):
        th_m = {"truth": theta, "sensor": reading(s, "angle", theta),
                "estimator": v(s, "est.out")[0] if est is not None else reading(s, "angle", theta)}
        rel = reading(s, "rate", omega + w) - reading(s, "base", 0.0 if "rate" in paths else w)
        om_m = {"truth": omega, "none": omega, "sensor": rel,
                "estimator": v(s, "est.out")[1] if est is not None else rel}
        return th_m[meas.angle_from], om_m[meas.rate_from], reading(s, "base", w)

    def period(s0, u, d, w):
        """One controller period from the state ``s0``; returns (next state, outputs)."""
        s = s0.copy()
        y = None
        for j in range(N):
            x = v(s, "x")
            sense(s, j, x[0], x[1], w)
            if j == 0:
                th_m, om_m, om_b = outputs(s, x[0], x[1], w)
                v(s, "cmd")[0] = u
            cmd = v(s, "cmd")[0]
            ring = v(s, "ring")
            applied = ring[-1] if L else cmd
            if L:
                ring[1:] = ring[:-1].copy()
                ring[0] = cmd
            if j == 0:
                y = np.array([x[0], x[1], th_m, om_m, applied + d, om_b])
            v(s, "x")[:] = phi @ x + gam * (applied + d)
        return s, y

    A = np.zeros((n, n))
    C = np.zeros((6, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        A[:, i], C[:, i] = period(e, 0.0, 0.0, 0.0)
    B = np.zeros((n, 3))
    D = np.zeros((6, 3))
    for i in range(3):
        inp = np.zeros(3)
        inp[i] = 1.0
        B[:, i], D[:, i] = period(np.zeros(n), *inp)
    # Drop what nothing reads (the held command, readings rewritten at every sample before
    # they are read: columns of zeros in A and C) and what nothing writes (rows of zeros in A
    # and B), until none is left: they are poles at z = 0 that a zero cancels exactly, which
    # only make the loop's polynomials ill-conditioned.
    keep = np.arange(n)
    while True:
        Ak = A[np.ix_(keep, keep)]
        read = np.any(Ak != 0.0, axis=0) | np.any(C[:, keep] != 0.0, axis=0)
        written = np.any(Ak != 0.0, axis=1) | np.any(B[keep] != 0.0, axis=1)
        if np.all(read & written):
            break
        keep = keep[read & written]
    return A[np.ix_(keep, keep)], B[keep], C[:, keep], D, notes


def rate_plant(model: AxisModel):
    """The sampled axis from ``u`` to the measured rate ``omega_m`` (and the true ``omega``),
    without the angle: the rate does not see it, and keeping it would leave a pole at ``z = 1``
    in the rate loop that only a zero cancels (to round-off, with a measurement chain whose
    estimator reads the encoder) — python-control's margins then find spurious crossovers."""
    ct = _ct()
    if model.measurement is not None:
        A, B, C, D, _ = measured_matrices(model)
        A, B, C = _without_angle(A, B, C[[3, 1]])
        return ct.ss(A, B[:, :1], C, D[[3, 1], :1], model.T, inputs="u",
                     outputs=["omega_m", "omega"], name="rate_axis")
    A, Bm = sampled_matrices(model)
    if model.transmission is not None:  # the chain's common angle, found as with the chain
        C = np.zeros((2, A.shape[0]))
        C[:, 1] = 1.0
        A, Bm, C = _without_angle(A, Bm, C)
        return ct.ss(A, Bm, C, np.zeros((2, 1)), model.T, inputs="u",
                     outputs=["omega_m", "omega"], name="rate_axis")
    C = np.zeros((2, A.shape[0] - 1))
    C[:, 0] = 1.0
    return ct.ss(A[1:, 1:], Bm[1:], C, np.zeros((2, 1)), model.T, inputs="u",
                 outputs=["omega_m", "omega"], name="rate_axis")


def _without_angle(A, B, C):
    """Drop the mode of a common shift of every angle (the axis angle, the encoder's readings,
    the estimator's angle): ``A·v = v``, and rates do not see it, ``C·v = 0``. In coordinates
    whose first axis is ``v`` that state drives nothing and nothing reads it; it is left out."""
    n = A.shape[0]
    M = A - np.eye(n)
    rest = np.r_[1:n]
    v = np.zeros(n)
    v[0] = 1.0
    v[rest] = np.linalg.lstsq(M[:, rest], -M[:, 0], rcond=None)[0]
    scale = np.linalg.norm(v)
    if np.linalg.norm(M @ v) > 1e-9 * scale or np.linalg.norm(C @ v) > 1e-9 * scale * max(
            1.0, np.linalg.norm(C)):
        return A, B, C  # no such mode (the rate reads the angle): keep everything
    Q, _ = np.linalg.qr(np.column_stack([v, np.eye(n)[:, rest]]))
    At, Bt, Ct = Q.T @ A @ Q, Q.T @ B, C @ Q
    return At[1:, 1:], Bt[1:], Ct[:, 1:]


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


@cached  # design-time work: a sweep re-runs the same designs, a later run loads them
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
    G = response_at(sampled_plant(model)[2, 0], wc)  # u → θ as measured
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
    """``ω_ref = K_p·e + K_pi·∫e`` [rad/s], ``τ = K_v·e_f + K_vi·∫e_f`` [N·m], ``e_f`` the rate
    error ``ω_ref − ω`` through the rate loop's ``filters`` (biquads ``(b0, b1, b2, a1, a2)`` at
    the controller period, :func:`notch_biquad`, :func:`lowpass_biquad`; none: ``e_f = e_ω``)."""

    kp: float  # 1/s
    kpi: float  # 1/s²
    kv: float  # N·m·s/rad
    kvi: float  # N·m/rad
    filters: tuple = ()


# --------------------------------------------------------------------------------------------
# The transmission's frequencies and the rate loop's filters

@cached
def chain_frequencies(model: AxisModel) -> dict:
    """The linear chain's resonances (its poles but the rigid body's, ``(Hz, ζ)``, lowest first)
    and anti-resonances: the zeros of motor torque → hub rate (what the rate loop measures: the
    structural modes' frequencies with the hub held, shifted by their damping) and of motor torque
    → motor rate (``√(k/J_load)`` for a belt without modes). Empty lists for a rigid axis."""
    out: dict[str, list[tuple[float, float]]] = {
        "resonances": [], "hub_antiresonances": [], "motor_antiresonances": []}
    if model.transmission is None:
        return out
    ct = _ct()
    A, B = chain_matrices(model)

    def pairs(roots):
        res = []
        scale = max([abs(complex(r)) for r in roots], default=1.0)
        for r in roots:
            r = complex(r)  # the rigid body's double pole at 0 may split to round-off
            if r.imag > 1e-9 * max(1.0, abs(r)) and abs(r) > 1e-6 * scale:
                res.append((abs(r) / (2 * math.pi), -r.real / abs(r)))
        return sorted(res)

    out["resonances"] = pairs(np.linalg.eigvals(A))
    for key, row in (("hub_antiresonances", 1), ("motor_antiresonances", 3)):
        C = np.zeros((1, A.shape[0]))
        C[0, row] = 1.0
        out[key] = pairs(ct.zeros(ct.ss(A, B[:, None], C, [[0.0]])))
    return out


def dominant_resonance(model: AxisModel) -> float:
    """The chain's resonance [Hz] that stands highest above the rigid body in torque → hub rate:
    the largest ``|G_flex(jω_r)/G_rigid(jω_r)|`` over the resonances (a mode whose pole sits on
    its anti-resonance barely shows; the belt's resonance seen from the hub does). ``nan``: none."""
    res = chain_frequencies(model)["resonances"]
    if not res:
        return float("nan")
    A, B = chain_matrices(model)
    n = A.shape[0]

    def peak(hz):
        s = 2j * math.pi * hz
        g = np.linalg.solve(s * np.eye(n) - A, B)[1]
        return abs(g * (model.J * s + model.b))

    return max((f for f, _ in res), key=peak)


def _tustin(num, den, T: float, prewarp: float):
    d = _ct().c2d(_ct().tf(num, den), T, "tustin", prewarp_frequency=prewarp)
    b = np.asarray(d.num[0][0], dtype=float)
    a = np.asarray(d.den[0][0], dtype=float)
    b, a = b / a[0], a / a[0]
    return tuple(float(x) for x in (b[0], b[1], b[2], a[1], a[2]))


def notch_biquad(hz: float, depth_db: float, width: float, T: float) -> tuple:
    """A notch ``(s² + 2ζ_z·ω_n·s + ω_n²)/(s² + 2ζ_p·ω_n·s + ω_n²)`` at ``hz``: ``ζ_p = width/2``
    (``width``: the notch's −3 dB band over its centre frequency, for a deep notch),
    ``ζ_z = ζ_p·10^(−depth/20)`` (the gain at the centre), discretised with Tustin prewarped at
    ``ω_n`` (so the centre and its depth are exact at the controller period)."""
    wn = 2.0 * math.pi * hz
    zp = 0.5 * width
    zz = zp * 10.0 ** (-depth_db / 20.0)
    return _tustin([1.0, 2.0 * zz * wn, wn * wn], [1.0, 2.0 * zp * wn, wn * wn], T, wn)


def lowpass_biquad(hz: float, zeta: float, T: float) -> tuple:
    """A second-order low-pass ``ω_n²/(s² + 2ζ·ω_n·s + ω_n²)``, Tustin prewarped at ``ω_n``."""
    wn = 2.0 * math.pi * hz
    return _tustin([wn * wn], [1.0, 2.0 * zeta * wn, wn * wn], T, wn)


def filter_tf(filters, T: float):
    """The rate loop's filters as one discrete transfer function (1 without filters)."""
    ct = _ct()
    F = ct.tf([1.0], [1.0], T)
    for b0, b1, b2, a1, a2 in filters:
        F = F * ct.tf([b0, b1, b2], [1.0, a1, a2], T)
    return F


def filter_response(filters, z: complex) -> complex:
    out = 1.0 + 0j
    for b0, b1, b2, a1, a2 in filters:
        out *= (b0 * z * z + b1 * z + b2) / (z * z + a1 * z + a2)
    return out


def pi_tf(kp: float, ki: float, T: float):
    """Discrete PI with a forward-Euler integrator: ``K_p + K_i·T/(z − 1)``."""
    ct = _ct()
    z = ct.tf([1.0, 0.0], [1.0], T)
    C = ct.tf([kp], [1.0], T)
    return C + ki * T / (z - 1) if ki else C


@cached  # design-time work: a sweep re-runs the same designs, a later run loads them
def design_cascade(model: AxisModel, rate_crossover_hz: float, rate_phase_margin_deg: float,
                   position_crossover_hz: float, position_integral_ratio: float = 0.0,
                   filters: tuple = ()) -> CascadeGains:
    """Rate PI for ``rate_crossover_hz``/``rate_phase_margin_deg`` (exact, on the sampled rate
    plant — with a transmission, the flexible chain — times the rate loop's ``filters``), then
    the position gain that puts the outer crossover at ``position_crossover_hz`` (outer integral
    corner ``position_integral_ratio·ω_p``, 0: a P position loop)."""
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
    G = response_at(rate_plant(model)[0, 0], wv) * filter_response(filters, z0)
    c_req = -np.exp(1j * math.radians(rate_phase_margin_deg)) / G
    beta = T / (z0 - 1.0)
    M = np.array([[1.0, beta.real], [0.0, beta.imag]])
    kv, kvi = np.linalg.solve(M, [c_req.real, c_req.imag])
    if not (kv > 0.0 and kvi >= 0.0):
        raise WorkbenchError(
            f"controller.design: no rate PI with positive gains gives {rate_phase_margin_deg:g}° "
            f"at {rate_crossover_hz:g} Hz on the {model.name or 'axis'} (K_v = {kv:.3g}, "
            f"K_vi = {kvi:.3g}); lower the rate phase margin")
    outer = position_plant(model, float(kv), float(kvi), filters)
    z1 = np.exp(1j * wp * T)
    shape = 1.0 + position_integral_ratio * wp * T / (z1 - 1.0)
    kp = 1.0 / abs(shape * response_at(outer, wp))
    return CascadeGains(float(kp), float(kp * position_integral_ratio * wp), float(kv), float(kvi),
                        tuple(filters))


def cascade_blocks(model: AxisModel, g: CascadeGains):
    """The cascade's blocks as named python-control systems: plant (:func:`sampled_plant`), rate
    PI, position P/PI and the three summing junctions (``e_w = w_ref − omega_m``, ``e = r −
    theta_m``, ``w_ref = w_p + w_ff``: the position loop's output plus the rate feed-forward)."""
    ct = _ct()
    T = model.T
    P = sampled_plant(model)
    Cv = ct.ss(pi_tf(g.kv, g.kvi, T) * filter_tf(g.filters, T) if g.filters else
               pi_tf(g.kv, g.kvi, T), inputs="e_w", outputs="u", name="rate_pi")
    Cp = ct.ss(pi_tf(g.kp, g.kpi, T), inputs="e", outputs="w_p", name="position")
    s_rate = ct.summing_junction(inputs=["w_ref", "-omega_m"], output="e_w", dt=T, name="s_rate")
    s_pos = ct.summing_junction(inputs=["r", "-theta_m"], output="e", dt=T, name="s_pos")
    s_ff = ct.summing_junction(inputs=["w_p", "w_ff"], output="w_ref", dt=T, name="s_ff")
    return P, Cv, Cp, s_rate, s_pos, s_ff


def position_plant(model: AxisModel, kv: float, kvi: float, filters: tuple = ()):
    """``θ_m/ω_ref`` with the rate loop closed (what the position loop controls)."""
    ct = _ct()
    P, Cv, _, s_rate, _, _ = cascade_blocks(model, CascadeGains(1.0, 0.0, kv, kvi, filters))
    return ct.interconnect([P, Cv, s_rate], inputs="w_ref", outputs="theta_m",
                           check_unused=False)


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


@cached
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
