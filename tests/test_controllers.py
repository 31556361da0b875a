"""Controllers: designs against python-control, closed loops against closed forms, compiled laws
against their Python references, anti-windup, config strictness, ``workbench design``.

Independent references: the sampled plant is rebuilt here with ``scipy.linalg.expm`` (not the
package's ``c2d`` path), controllers' transfer functions and closed-loop matrices are written
out from the textbook equations, and margins/gains/poles come from python-control.
"""

import json
import math
import warnings

import control as ct
import numpy as np
import pytest
from scipy.linalg import expm

from controllers import cascade
from controllers.cascade import CascadeReference, cascade_law
from controllers.common import AxisModel, axis_models
from controllers.lqg import LqgReference, lqg_law
from controllers.pid import PidReference, pid_law
from controllers.report import pid_report
from controllers.synthesis import design_cascade, design_pid
from workbench.components import bus as B
from workbench.models.plant.friction import law_code
from workbench.models.plant.siso import step_axis
from workbench.scenario import ConfigError, scenario_from_dict
from workbench.sim import simulate
from workbench.sim.build import build_stages

ANTENNA = {"inertia_kg_m2": [0.9, 0.45, 0.25], "damping_nms": [0.05, 0.04, 0.03],
           "coulomb_nm": [0.0, 0.0, 0.0], "torque_limit_nm": [12.0, 8.0, 6.0]}
SENSORS = {"gyro": {"type": "gyro", "mount": "dish", "rate_hz": 1000.0},
           "base": {"type": "gyro", "mount": "base", "rate_hz": 1000.0},
           "encoder": {"type": "encoder"}}
J, b, TMAX = np.array([0.9, 0.45, 0.25]), np.array([0.05, 0.04, 0.03]), np.array([12., 8., 6.])


def build(controller, sensors=None, estimator=None, antenna=None, plant_hz=1000.0):
    """(built controller, its config, bus layout, build context) through the runner's path."""
    data = {"duration_s": 1.0, "rates": {"plant_hz": plant_hz},
            "antenna": {**ANTENNA, **(antenna or {})}, "controller": controller}
    if sensors:
        data["sensors"] = sensors
    if estimator:
        data["estimator"] = estimator
    scenario = scenario_from_dict(data)
    _, layout, ctx, stages = build_stages(scenario)
    ctrl = next(st for st in stages if st.name == "controller")
    return ctrl, scenario.config.controller, layout, ctx


def run(ctrl, bus, k):
    ctrl.step(ctrl.f, ctrl.i, ctrl.s, bus, k)
    return bus[B.TAU_CMD:B.TAU_CMD + 3].copy()


def zoh(Jx, bx, T):
    """Exact ZOH sampling of J θ̈ + b θ̇ = u (states θ, ω) by the matrix exponential."""
    M = np.zeros((3, 3))
    M[0, 1], M[1, 1], M[1, 2] = 1.0, -bx / Jx, 1.0 / Jx
    E = expm(M * T)
    return E[:2, :2], E[:2, 2]


def margins(loop):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gm, pm, _, _, wgc, _ = ct.stability_margins(loop, method="frd")
    return pm, wgc / (2 * math.pi)


# ------------------------------------------------------------------------------------------
# Design from specifications

@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("spec", [(8.0, 50.0, 1000.0, 0), (5.0, 60.0, 1000.0, 2),
                                  (12.0, 45.0, 500.0, 2)])
def test_designed_pid_meets_phase_margin_and_crossover(axis, spec):
    """Discrete loop (what runs): python-control margins of C(z)·G_zoh(z)·z^-n, built here."""
    fc, pm, rate, lat_steps = spec
    T = 1.0 / rate
    model = AxisModel(J[axis], b[axis], T, lat_steps * T)
    g = design_pid(model, fc, pm)
    z = ct.tf([1, 0], [1], T)
    a = g.tf / (g.tf + T)
    C = g.kp + g.ki * T / (z - 1) + g.kd / (g.tf + T) * (z - 1) / (z - a)
    Gd = ct.c2d(ct.tf([1.0], [J[axis], b[axis], 0.0]), T, "zoh")
    loop = C * Gd * ct.tf([1], [1] + [0] * lat_steps, T)
    got_pm, got_fc = margins(loop)
    assert abs(got_pm - pm) < 2.0
    assert abs(got_fc - fc) < 0.1 * fc
    if rate < 1000.0:
        return  # a 100 Hz derivative filter at 500 Hz is nothing like its continuous model
    # The continuous loop (sampling as a T/2 Padé delay) agrees within the same tolerance.
    s = ct.tf("s")
    Cc = g.kp + g.ki / s + g.kd * s / (g.tf * s + 1)
    num, den = ct.pade(T / 2 + lat_steps * T, 4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, pm_c, _, _, wgc_c, _ = ct.stability_margins(
            Cc * ct.tf([1.0], [J[axis], b[axis], 0.0]) * ct.tf(num, den))
    assert abs(pm_c - pm) < 2.0 and abs(wgc_c / (2 * math.pi) - fc) < 0.1 * fc


def test_designed_cascade_meets_its_rate_margin_and_position_crossover():
    T = 1e-3
    model = AxisModel(0.45, 0.04, T)
    g = design_cascade(model, 40.0, 60.0, 8.0)
    z = ct.tf([1, 0], [1], T)
    Cv = g.kv + g.kvi * T / (z - 1)
    Gw = ct.c2d(ct.tf([1.0], [0.45, 0.04]), T, "zoh")
    Gq = ct.c2d(ct.tf([1.0], [0.45, 0.04, 0.0]), T, "zoh")
    pm_v, fc_v = margins(Cv * Gw)
    assert abs(pm_v - 60.0) < 2.0 and abs(fc_v - 40.0) < 4.0
    outer = ct.minreal(g.kp * Cv * Gq / (1 + Cv * Gw), verbose=False)
    _, fc_p = margins(outer)
    assert abs(fc_p - 8.0) < 0.8


@pytest.mark.parametrize("rate, latency_s, steps", [(1000.0, None, 1), (500.0, None, 2),
                                                    (1000.0, 0.0, 0), (500.0, 0.004, 4)])
def test_computation_delay_defaults_to_one_controller_period(rate, latency_s, steps):
    """The command computed from a sample reaches the plant one controller period later unless
    ``latency_s`` says otherwise (0: in the sample's own plant step); the built law is designed
    with that delay: python-control's margins of C(z)·G_zoh(z)·z^-n, the loop built here."""
    controller = {"type": "pid", "angle_source": "truth", "rate_hz": rate,
                  "design": {"crossover_hz": 8.0, "phase_margin_deg": 50.0}}
    if latency_s is not None:
        controller["latency_s"] = latency_s
    ctrl, cfg, _, ctx = build(controller)
    assert ctrl.latency == steps
    law = pid_law(cfg, ctx.plant.params, ctx.dt, ctrl.every, ctrl.latency)
    T = 1.0 / rate
    z = ct.tf([1, 0], [1], T)
    n = int(round(steps * ctx.dt / T))
    a = law.tf[0] / (law.tf[0] + T)
    C = law.kp[0] + law.ki[0] * T / (z - 1) + law.kd[0] / (law.tf[0] + T) * (z - 1) / (z - a)
    Gd = ct.c2d(ct.tf([1.0], [J[0], b[0], 0.0]), T, "zoh")
    pm, fc = margins(C * Gd * ct.tf([1], [1] + [0] * n, T))
    assert abs(pm - 50.0) < 1.0 and abs(fc - 8.0) < 0.4
    # the same specification without the delay gives other gains (the delay is not ignored)
    if steps:
        free = pid_law(cfg, ctx.plant.params, ctx.dt, ctrl.every, 0)
        assert abs(free.kd[0] / law.kd[0] - 1.0) > 0.02


def test_infeasible_specification_is_a_clear_error():
    from workbench.errors import WorkbenchError

    with pytest.raises(WorkbenchError, match="Nyquist"):
        design_pid(AxisModel(0.9, 0.05, 1e-3), 600.0, 50.0)
    with pytest.raises(WorkbenchError, match="positive gains"):
        design_pid(AxisModel(0.9, 0.05, 1e-3), 8.0, 89.0, derivative_filter_hz=10.0)


# ------------------------------------------------------------------------------------------
# LQR / Kalman gains

@pytest.mark.parametrize("method", ["lqr", "dlqr"])
def test_lqr_and_kalman_gains_equal_python_control(method):
    ctrl, cfg, _, ctx = build({"type": "lqg", "angle_source": "truth", "method": method})
    law = lqg_law(cfg, ctx.plant.params, ctx.dt, 1, 0)
    T = 1e-3
    q = np.diag(cfg.q)
    for a in range(3):
        A = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -b[a] / J[a]]], dtype=float)
        Bc = np.array([[0], [0], [1 / J[a]]])
        R = np.array([[1 / TMAX[a] ** 2]])
        if method == "lqr":
            K, _, E = ct.lqr(A, Bc, q, R)
        else:
            phi, gam = zoh(J[a], b[a], T)
            Ad = np.eye(3)
            Ad[0, 1], Ad[1:, 1:] = T, phi
            Bd = np.r_[0.0, gam][:, None]
            K, _, E = ct.dlqr(Ad, Bd, q * T, R * T)
            np.testing.assert_allclose(np.sort_complex(law.designs[a].poles), np.sort_complex(E),
                                       rtol=1e-9)
        np.testing.assert_allclose(law.designs[a].K, np.ravel(K), rtol=1e-9)
        # Kalman filter: dlqe's predictor gain L = Φ·M of the measurement update the law runs.
        phi, gam = zoh(J[a], b[a], T)
        RN = np.array([[math.radians(cfg.angle_noise_deg) ** 2]])
        L, P, _ = ct.dlqe(phi, gam[:, None], np.array([[1.0, 0.0]]),
                          np.array([[cfg.torque_noise_nm ** 2]]), RN)
        np.testing.assert_allclose(law.designs[a].L, np.ravel(L), rtol=1e-9)
        np.testing.assert_allclose(phi @ law.designs[a].M, np.ravel(L), rtol=1e-9)


# ------------------------------------------------------------------------------------------
# Closed loops on the exact linear model: compiled law vs closed-form matrices, designed poles

def _linear_run(ctrl, phis, gams, steps, r, x0=None, latency=0):
    """Compiled controller (truth angles and rates) against the exact sampled plant."""
    bus = np.zeros(B.TRUTH_SIZE + 64)
    x = np.zeros((3, 2)) if x0 is None else np.array(x0, dtype=float)
    ring = np.zeros((latency + 1, 3))
    out = np.empty((steps, 3))
    for k in range(steps):
        bus[B.Q:B.Q + 3], bus[B.QD:B.QD + 3] = x[:, 0], x[:, 1]
        bus[B.Q_REF:B.Q_REF + 3] = r
        out[k] = x[:, 0]
        ring[k % (latency + 1)] = run(ctrl, bus, k)
        u = ring[(k - latency) % (latency + 1)] if k >= latency else np.zeros(3)
        for a in range(3):
            x[a] = phis[a] @ x[a] + gams[a] * u[a]
    return out


def _closed_matrix(step, n):
    """The matrix of a linear update ``x⁺ = step(x)`` (applied to the basis vectors)."""
    return np.column_stack([step(np.eye(n)[j]) for j in range(n)])


def test_pid_closed_loop_has_the_designed_poles():
    ctrl, cfg, layout, ctx = build({"type": "pid", "angle_source": "truth", "b_weight": 0.7,
                                    "latency_s": 0.0,
                                    "design": {"crossover_hz": 8.0, "phase_margin_deg": 50.0}})
    law = pid_law(cfg, ctx.plant.params, ctx.dt, 1, 0)
    T = law.T
    phis, gams = zip(*(zoh(J[a], b[a], T) for a in range(3)), strict=True)
    r = np.radians([0.2, -0.1, 0.15])  # small: no saturation, the loop stays linear
    traj = _linear_run(ctrl, phis, gams, 1500, r)
    models = axis_models(ctx.plant.params, T, 0.0)
    for a in range(3):
        kp, ki, kd, tf = law.kp[a], law.ki[a], law.kd[a], law.tf[a]
        ad, bd = tf / (tf + T), kd / (tf + T)

        def step(x, ra=0.0):  # x = [θ, ω, I, D, y_prev]
            th, w, I, D, yp = x
            D_new = ad * D - bd * (th - yp)
            u = kp * (cfg.b_weight * ra - th) + I + D_new
            th_w = phis[a] @ np.array([th, w]) + gams[a] * u
            return np.array([th_w[0], th_w[1], I + ki * T * (ra - th), D_new, th])

        A = _closed_matrix(step, 5)
        x = np.zeros(5)
        ref = []
        for _ in range(1500):
            ref.append(x[0])
            x = step(x, r[a])
        np.testing.assert_allclose(traj[:, a], ref, rtol=1e-9, atol=1e-13)
        eig = np.linalg.eigvals(A)
        eig = np.sort_complex(eig[np.abs(eig) > 1e-9])  # the y_prev realisation adds z = 0
        z = ct.tf([1, 0], [1], T)
        C = kp + ki * T / (z - 1) + bd * (z - 1) / (z - ad)
        Gd = ct.tf(ct.ss(phis[a], gams[a][:, None], [[1.0, 0.0]], 0.0, T))
        np.testing.assert_allclose(np.sort_complex(ct.poles(ct.feedback(C * Gd, 1))), eig,
                                   rtol=1e-6)
        report = pid_report(models[a], design_pid(models[a], 8.0, 50.0), cfg.b_weight)
        np.testing.assert_allclose(np.sort_complex(report.poles), eig, rtol=1e-9)
        assert np.all(np.abs(eig) < 1.0)


def test_cascade_closed_loop_has_the_designed_poles():
    ctrl, cfg, _, ctx = build({"type": "cascade", "angle_source": "truth", "rate_source": "truth",
                               "latency_s": 0.0, "design": {"position_integral_ratio": 0.1}})
    law = cascade_law(cfg, ctx.plant.params, ctx.dt, 1, 0, "none")
    T = law.T
    phis, gams = zip(*(zoh(J[a], b[a], T) for a in range(3)), strict=True)
    r = np.radians([0.02, 0.01, -0.015])  # small: the loop stays linear (K_p·K_v·r < τ_max)
    traj = _linear_run(ctrl, phis, gams, 800, r)
    from controllers.report import cascade_reports
    from controllers.synthesis import CascadeGains

    for a in range(3):
        def step(x, ra=0.0):  # x = [θ, ω, I_v, I_p]
            th, w, Iv, Ip = x
            e = ra - th
            e_w = law.kp[a] * e + Ip - w
            u = law.kv[a] * e_w + Iv
            th_w = phis[a] @ np.array([th, w]) + gams[a] * u
            return np.array([th_w[0], th_w[1], Iv + law.kvi[a] * T * e_w,
                             Ip + law.kpi[a] * T * e])

        x, ref = np.zeros(4), []
        for _ in range(800):
            ref.append(x[0])
            x = step(x, r[a])
        np.testing.assert_allclose(traj[:, a], ref, rtol=1e-9, atol=1e-13)
        eig = np.sort_complex(np.linalg.eigvals(_closed_matrix(step, 4)))
        g = CascadeGains(law.kp[a], law.kpi[a], law.kv[a], law.kvi[a])
        outer = cascade_reports(axis_models(ctx.plant.params, T, 0.0)[a], g)[1]
        np.testing.assert_allclose(np.sort_complex(outer.poles), eig, rtol=1e-9)


@pytest.mark.parametrize("latency_s", [0.0, 0.002])
def test_lqg_closed_loop_poles_are_the_regulator_and_kalman_poles(latency_s):
    """Separation principle: eig(closed loop) = eig(Φ − ΓK) ∪ eig(Φ − LC), from ct.dlqr/dlqe."""
    ctrl, cfg, _, ctx = build({"type": "lqg", "angle_source": "truth", "latency_s": latency_s})
    lat = int(round(latency_s / ctx.dt))
    law = lqg_law(cfg, ctx.plant.params, ctx.dt, 1, lat)
    T, n = law.T, law.n
    phis, gams = zip(*(zoh(J[a], b[a], T) for a in range(3)), strict=True)
    x0 = 0.1 * np.array([[0.01, 0.05], [-0.005, 0.02], [0.004, -0.03]])  # no saturation
    traj = _linear_run(ctrl, phis, gams, 1200, np.zeros(3), x0, latency=lat)
    for a in range(3):
        d = law.designs[a]
        # plant with the delay line, built here: [θ, ω, u_{k−1}, …, u_{k−lat}]
        Ap = np.zeros((n, n))
        Bp = np.zeros(n)
        Ap[:2, :2] = phis[a]
        if lat:
            Ap[:2, 1 + lat] = gams[a]
            Bp[2] = 1.0
            for j in range(1, lat):
                Ap[2 + j, 1 + j] = 1.0
        else:
            Bp[:2] = gams[a]
        Ad = np.zeros((n + 1, n + 1))
        Ad[0, 0], Ad[0, 1], Ad[1:, 1:] = 1.0, T, Ap
        Bd = np.r_[0.0, Bp][:, None]
        Q = np.zeros((n + 1, n + 1))
        Q[:3, :3] = np.diag(cfg.q) * T
        K, _, E_reg = ct.dlqr(Ad, Bd, Q, np.array([[T / TMAX[a] ** 2]]))
        G = np.zeros((n, 1))
        G[:2, 0] = gams[a]
        C = np.zeros((1, n))
        C[0, 0] = 1.0
        RN = np.array([[math.radians(cfg.angle_noise_deg) ** 2]])
        L, P, E_obs = ct.dlqe(Ap, G, C, np.array([[cfg.torque_noise_nm ** 2]]), RN)
        K = np.ravel(K)
        M = np.ravel(P @ C.T @ np.linalg.inv(C @ P @ C.T + RN))  # measurement-update gain
        np.testing.assert_allclose(Ap @ M, np.ravel(L), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(d.K, K, rtol=1e-8)
        np.testing.assert_allclose(d.M, M, rtol=1e-8, atol=1e-12)

        def step(x):  # x = [plant (n), ∫e, x̂⁻ (n)]
            xp, xi, xh = x[:n], x[n], x[n + 1:]
            xf = xh + M * (xp[0] - xh[0])
            u = -K[0] * xi - K[1:] @ xf
            return np.r_[Ap @ xp + Bp * u, xi + T * xp[0], Ap @ xf + Bp * u]

        x = np.r_[x0[a], np.zeros(lat), 0.0, x0[a][0], np.zeros(n - 1)]
        ref = []
        for _ in range(1200):
            ref.append(x[0])
            x = step(x)
        np.testing.assert_allclose(traj[:, a], ref, rtol=1e-8, atol=1e-12)
        eig = np.linalg.eigvals(_closed_matrix(step, 2 * n + 1))
        want = np.r_[E_reg, E_obs]
        # the delay line's poles sit at z = 0 (a defective eigenvalue: numerically ~1e-6)
        np.testing.assert_allclose(np.sort_complex(eig[np.abs(eig) > 1e-3]),
                                   np.sort_complex(want[np.abs(want) > 1e-3]), rtol=1e-6)
        np.testing.assert_allclose(np.sort_complex(d.poles), np.sort_complex(E_reg), rtol=1e-6,
                                   atol=1e-6)


# ------------------------------------------------------------------------------------------
# Anti-windup, on the nonlinear axis model with its torque limit

def _overshoot(anti_windup):
    ctrl, _, _, ctx = build({"type": "pid", "angle_source": "truth", "anti_windup": anti_windup})
    law = law_code("stick-slip")
    q, v = np.zeros(3), np.zeros(3)
    r = np.radians([20.0, 20.0, 20.0])
    bus = np.zeros(B.TRUTH_SIZE + 64)
    peak, sat = np.zeros(3), np.zeros(3)
    for k in range(4000):
        bus[B.Q:B.Q + 3], bus[B.QD:B.QD + 3], bus[B.Q_REF:B.Q_REF + 3] = q, v, r
        u = run(ctrl, bus, k)
        sat += np.abs(u) >= TMAX
        for a in range(3):
            p = ctx.plant.params[a]
            q[a], v[a] = step_axis(law, q[a], v[a], min(max(u[a], -p[5]), p[5]), p[0], p[1],
                                   p[2], p[3], p[4], ctx.dt)
        peak = np.maximum(peak, q - r)
    assert np.all(sat > 100)  # the step drives every axis into its torque limit
    return np.degrees(peak), np.degrees(np.abs(q - r))


def test_anti_windup_limits_overshoot_after_saturation():
    plain, _ = _overshoot("none")
    back, back_end = _overshoot("back-calculation")
    cond, cond_end = _overshoot("conditional")
    assert np.all(plain > 4.0)  # a wound-up integrator: degrees of overshoot on a 20° step
    assert np.all(back < 0.4 * plain) and np.all(cond < 0.4 * plain)
    assert np.all(back_end < 1e-3) and np.all(cond_end < 1e-3)


# ------------------------------------------------------------------------------------------
# Compiled laws = Python references, step by step

def _inputs(k, T):
    t = k * T
    r = np.array([0.3 * math.sin(0.7 * t) + (0.05 if t > 0.3 else 0.0),
                  0.1 * math.sin(1.3 * t + 0.2), math.pi - 0.02 + 0.04 * math.sin(2.0 * t)])
    y = r + np.array([0.02 * math.sin(17 * t), 0.015 * math.cos(11 * t),
                      0.01 * math.sin(23 * t + 1.0)])
    y[2] = (y[2] + math.pi) % (2 * math.pi) - math.pi  # across ±π from the reference
    rate = np.array([0.3 * math.cos(13 * t), -0.2 * math.sin(7 * t), 0.1 * math.cos(29 * t)])
    return r, y, rate


def first_fast(cases):
    """The first case in ``make test-fast``, the others (a Python reference run per case) slow."""
    return [cases[0], *(pytest.param(*(c if isinstance(c, tuple) else (c,)), marks=pytest.mark.slow)
                        for c in cases[1:])]


PID_CASES = [
    {"anti_windup": "back-calculation"},
    {"anti_windup": "conditional", "b_weight": 0.6, "feedforward": True},
    {"anti_windup": "none", "friction_compensation": "tanh", "rate_hz": 500.0},
    {"kp_nm_per_rad": 900.0, "ki_nm_per_rad_s": [5000.0, 0.0, 2000.0], "kd_nms_per_rad": 30.0,
     "friction_compensation": "sign", "feedforward": True, "tracking_time_s": 0.02},
]


@pytest.mark.parametrize("extra", first_fast(PID_CASES))
def test_compiled_pid_equals_its_python_reference(extra):
    ctrl, cfg, layout, ctx = build({"type": "pid", "angle_source": "truth", **extra},
                                   antenna={"coulomb_nm": [0.4, 0.3, 0.25]})
    law = pid_law(cfg, ctx.plant.params, ctx.dt, ctrl.every, ctrl.latency)
    ref = PidReference(law)
    slot = layout.get("controller")
    bus = np.zeros(layout.size)
    saturated = 0
    for j in range(3000):
        r, y, _ = _inputs(j, law.T)
        bus[B.Q_REF:B.Q_REF + 3], bus[B.Q:B.Q + 3] = r, y
        u = run(ctrl, bus, j * ctrl.every)
        u_ref, terms = ref.step(r, y)
        np.testing.assert_allclose(u, u_ref, rtol=1e-12, atol=1e-9)
        for g in ("error", "p", "i", "d", "ff"):
            got = bus[[slot.offset + slot.columns.index(f"{g}_{a}") for a in
                       ("azimuth", "cross_level", "elevation")]]
            np.testing.assert_allclose(got, terms[g], rtol=1e-12, atol=1e-9)
        saturated += np.sum(np.abs(u) >= TMAX)
    assert saturated > 0  # the saturated branches of the anti-windup ran too


CASCADE_CASES = [
    ({"rate_source": "gyro"}, True),  # gyro + base gyro → vehicle feed-forward
    ({"rate_source": "gyro", "feedforward": "reference", "rate_limit_deg_s": 20.0}, True),
    ({"rate_source": "gyro", "base_gyro": None}, False),  # no base gyro: inertial, no ff
    ({"rate_source": "estimator", "design": {"position_integral_ratio": 0.1}}, True),
    # the rate loop's biquads (a notch and a low-pass on the rate error)
    ({"rate_source": "estimator", "design": {"rate_crossover_hz": 20.0, "notch_hz": 60.0,
                                             "rate_phase_margin_deg": 45.0,
                                             "lowpass_hz": 300.0}}, True),
]


@pytest.mark.parametrize("extra, with_base", first_fast(CASCADE_CASES))
def test_compiled_cascade_equals_its_python_reference(extra, with_base):
    sensors = dict(SENSORS) if with_base else {k: v for k, v in SENSORS.items() if k != "base"}
    estimator = {"type": "kalman", "base_gyro": "base" if with_base else None}
    estimator = {k: v for k, v in estimator.items() if v is not None}
    ctrl, cfg, layout, ctx = build({"type": "cascade", **extra}, sensors=sensors,
                                   estimator=estimator)
    ff = ["none", "vehicle", "reference"][ctrl.i[cascade.I.feedforward]]
    assert ff == ("reference" if extra.get("feedforward") == "reference" else
                  "vehicle" if with_base else "none")
    law = cascade_law(cfg, ctx.plant.params, ctx.dt, ctrl.every, ctrl.latency, ff)
    ref = CascadeReference(law, ctx.plant.dh)
    est = layout.get("estimator")
    gyro = layout.get("sensors.gyro").slice
    base = layout.get("sensors.base").slice if with_base else None
    slot = layout.get("controller")
    bus = np.zeros(layout.size)
    for j in range(2000):
        r, y, rate = _inputs(j, law.T)
        y[2] = 0.6 + 0.1 * math.sin(j * 1e-3)  # keep the elevation away from the DH singularity
        bus[B.Q_REF:B.Q_REF + 3] = r
        w_dish = 0.1 * np.array([math.sin(3e-3 * j), math.cos(5e-3 * j), 0.5])
        w_base = 0.2 * np.array([math.cos(2e-3 * j), 0.3, math.sin(7e-3 * j)])
        bus[gyro] = w_dish
        if base is not None:
            bus[base] = w_base
        bus[est.offset:est.offset + 3] = y
        bus[est.offset + 3:est.offset + 6] = rate  # angles from the estimator ("auto")
        u = run(ctrl, bus, j)
        if ctrl.i[cascade.I.rate] >= 0:
            u_ref, terms = ref.step(r, y, rate=rate, base=w_base if with_base else None)
        else:
            u_ref, terms = ref.step(r, y, gyro=w_dish, base=w_base if with_base else None)
        np.testing.assert_allclose(u, u_ref, rtol=1e-10, atol=1e-9)
        got = bus[slot.offset:slot.offset + 15].reshape(5, 3)
        for row, g in enumerate(("error", "rate_ref", "rate", "rate_ff", "torque_i")):
            np.testing.assert_allclose(got[row], terms[g], rtol=1e-10, atol=1e-10)


def test_vehicle_feedforward_holds_the_dish_inertially_still():
    """Dish inertially at rest while the vehicle turns: the measured joint rate equals the
    feed-forward, so the rate loop sees no error and commands no torque."""
    ctrl, _, layout, ctx = build({"type": "cascade", "rate_source": "gyro",
                                  "angle_source": "encoder"}, sensors=SENSORS)
    bus = np.zeros(layout.size)
    q = np.array([0.3, 0.1, 0.7])
    bus[B.Q_REF:B.Q_REF + 3] = q
    bus[layout.get("sensors.encoder").slice] = q
    bus[layout.get("sensors.base").slice] = [0.05, -0.1, 0.3]  # vehicle turning, dish gyro 0
    u = run(ctrl, bus, 0)
    slot = layout.get("controller")
    rate = bus[slot.offset + 6:slot.offset + 9]
    ff = bus[slot.offset + 9:slot.offset + 12]
    assert np.max(np.abs(rate)) > 0.05
    np.testing.assert_allclose(ff, rate, atol=1e-15)
    np.testing.assert_allclose(u, 0.0, atol=1e-12)


LQG_CASES = [
    ({}, False),
    ({"feedforward": True, "friction_compensation": "tanh", "latency_s": 0.002}, False),
    ({"method": "lqr", "anti_windup": "none", "rate_hz": 500.0}, False),
    ({"observer": "estimator"}, True),
]


@pytest.mark.parametrize("extra, with_estimator", first_fast(LQG_CASES))
def test_compiled_lqg_equals_its_python_reference(extra, with_estimator):
    kw = {"sensors": SENSORS, "estimator": {"type": "kalman", "base_gyro": "base"}} \
        if with_estimator else {}
    cfg_in = {"type": "lqg", **({} if with_estimator else {"angle_source": "truth"}), **extra}
    ctrl, cfg, layout, ctx = build(cfg_in, antenna={"coulomb_nm": [0.4, 0.3, 0.25]}, **kw)
    law = lqg_law(cfg, ctx.plant.params, ctx.dt, ctrl.every, ctrl.latency)
    ref = LqgReference(law)
    slot = layout.get("controller")
    angle = layout.get("estimator").offset if with_estimator else B.Q
    bus = np.zeros(layout.size)
    for j in range(2000):
        r, y, rate = _inputs(j, law.T)
        bus[B.Q_REF:B.Q_REF + 3] = r
        bus[angle:angle + 3] = y
        if with_estimator:
            bus[angle + 3:angle + 6] = rate
        u = run(ctrl, bus, j * ctrl.every)
        u_ref, terms = ref.step(r, y, rate)
        np.testing.assert_allclose(u, u_ref, rtol=1e-10, atol=1e-9)
        got = bus[slot.offset:slot.offset + 15].reshape(5, 3)
        for row, g in enumerate(("angle", "rate", "error", "integral", "ff")):
            np.testing.assert_allclose(got[row], terms[g], rtol=1e-10, atol=1e-10)


def test_errors_take_the_short_way_round():
    ctrl, _, layout, _ = build({"type": "pid", "angle_source": "truth", "kp_nm_per_rad": 100.0})
    bus = np.zeros(layout.size)
    bus[B.Q_REF], bus[B.Q] = math.pi - 1e-3, -math.pi + 1e-3
    u = run(ctrl, bus, 0)
    assert u[0] == pytest.approx(-100.0 * 2e-3, rel=1e-9)


# ------------------------------------------------------------------------------------------
# Config, runner, `workbench design`

@pytest.mark.parametrize("section", [
    {"type": "pid", "kp": 100.0},
    {"type": "pid", "design": {"crossover": 8.0}},
    {"type": "cascade", "rate_gain": 1.0},
    {"type": "lqg", "Q": [1.0, 1.0, 1.0]},
])
def test_unknown_key_is_an_error(section):
    with pytest.raises(ConfigError, match="unknown key"):
        scenario_from_dict({"antenna": ANTENNA, "controller": section})


def test_gains_and_design_together_is_an_error():
    with pytest.raises(ConfigError, match="either the gains or design"):
        scenario_from_dict({"antenna": ANTENNA, "controller": {
            "type": "pid", "kp_nm_per_rad": 100.0, "design": {"crossover_hz": 5.0}}})


def test_missing_inputs_are_clear_errors():
    from workbench.errors import WorkbenchError

    with pytest.raises(WorkbenchError, match="no estimator and no encoder"):
        build({"type": "pid"})
    with pytest.raises(WorkbenchError, match="no sensor named 'gyro'"):
        build({"type": "cascade", "angle_source": "truth", "rate_source": "gyro"})
    with pytest.raises(WorkbenchError, match="whole number of plant steps"):
        build({"type": "pid", "angle_source": "truth", "latency_s": 0.0015})


@pytest.mark.parametrize("controller", [
    {"type": "pid", "feedforward": True},
    {"type": "cascade"},
    {"type": "lqg", "observer": "estimator"},
])
def test_closed_loop_runs_in_the_runner_and_settles(controller):
    data = {"duration_s": 3.0, "antenna": {**ANTENNA, "initial_deg": [1.0, -0.5, 0.8]},
            "sensors": SENSORS, "estimator": {"type": "kalman", "base_gyro": "base"},
            "controller": controller}
    r = simulate(scenario_from_dict(data))
    assert np.all(np.isfinite(r.signals["controller"]))
    assert np.all(np.abs(r.signals["tau_cmd"]) <= TMAX + 1e-12)
    assert np.max(np.abs(r.q[-100:] - r.q_ref[-100:])) < np.radians(0.01)


@pytest.mark.slow
def test_workbench_design_prints_margins_and_writes_the_plot(tmp_path, capsys):
    from workbench.commands.design import main

    path = tmp_path / "axis.toml"
    path.write_text('[antenna]\ninertia_kg_m2 = [0.9, 0.45, 0.25]\ndamping_nms = [0.05, 0.05, '
                    '0.05]\ntorque_limit_nm = [12.0, 8.0, 6.0]\n[sensors.encoder]\ntype = '
                    '"encoder"\n[controller]\ntype = "pid"\ndesign = {crossover_hz = 8.0, '
                    'phase_margin_deg = 50.0}\n')
    png = tmp_path / "design.png"
    assert main(path, axis="az", plot=png) == 0
    text = capsys.readouterr().out
    assert "azimuth" in text and "phase margin 50.00°" in text and "elevation" not in text
    assert png.stat().st_size > 10_000
    assert main(path, sets=["controller.type=cascade", "controller.design={}"],
                as_json=True) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["axes"]) == {"azimuth", "cross_level", "elevation"}
    rate, position = data["axes"]["elevation"]["loops"]
    assert rate["loop"] == "rate" and abs(rate["phase_margin_deg"] - 60.0) < 0.1
    assert abs(position["crossover_hz"] - 8.0) < 0.01
    assert main(path, sets=["controller={type=\"lqg\"}"], axis="el") == 0
    assert "lqg loop" in capsys.readouterr().out
    from workbench.errors import WorkbenchError

    path.write_text("[antenna]\ninertia_kg_m2 = [0.9, 0.45, 0.25]\n")
    with pytest.raises(WorkbenchError, match="no \\[controller\\] section"):
        main(path)
    with pytest.raises(WorkbenchError, match="--axis"):
        main(path, axis="roll", sets=["controller.type=pid"])
