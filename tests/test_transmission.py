"""The transmission (workbench.models.plant.transmission) in the compiled loop, against
independent references: the linear two-mass (and three-mass, with a structural mode) response
against the matrix exponential of the state space under the logged zero-order-hold torque; the
backlash impacts (and the hub's stick-slip) against an event-located ``solve_ivp`` of the hybrid
ODE written out here; the free oscillation's frequency against √(k/J_eff) and the chain's
eigenfrequencies; momentum conservation through a drive; the configuration errors; the log."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import eigh, expm

from workbench.scenario import ConfigError, scenario_from_dict
from workbench.sim import simulate

DT = 1e-3
JM, JL = 0.05, 0.9  # motor side (load-referred: 60² × 1.4e-5 kg·m²) and load [kg·m²]
# belt stiffness [N·m/rad] and damping [N·m·s/rad]: the two-mass mode at √(k/J_eff) = 28.3 Hz
# with ζ = c/(2·√(k·J_eff)) = 0.18. A lightly damped contact (ζ ≈ 0.02–0.1) bounces, and the bounces
# amplify any difference in timing: on the backlash scenario below the same event sequence drifts
# from solve_ivp by ×10 per ~0.15 s (docs/transmission.md), so the reference tests use this one.
K, C = 1500.0, 3.0


def _tr(**over) -> dict:
    d = {"stiffness_nm_rad": K, "damping_nms_rad": C, "motor_side_inertia_kg_m2": JM}
    d.update(over)
    return {k: v if isinstance(v, list) else [v] * 3 for k, v in d.items()}


def _scenario(tr, *, b=0.0, coulomb=0.0, static=None, friction="sign", input=None,
              duration=1.0, drive=None, **antenna):
    """Open loop: the input is the motor torque; the friction on the hub."""
    a = {"inertia_kg_m2": [JL] * 3, "damping_nms": [b] * 3, "coulomb_nm": [coulomb] * 3,
         "friction": friction, "base_coupling": False, **antenna}
    if static is not None:
        a["static_friction_nm"] = [static] * 3
    if tr is not None:
        a["transmission"] = tr
    if drive is not None:
        a["drive"] = drive
    return scenario_from_dict({"duration_s": duration, "rates": {"plant_hz": 1.0 / DT},
                               "log": {"rate_hz": 1.0 / DT},
                               "antenna": a, "vehicle": {"profile": "static"},
                               "input": input or {"kind": "none"}})


def _harmonic(amp, f, phase=(0.0, 30.0, 60.0)) -> dict:
    return {"kind": "harmonic", "amplitude_nm": list(amp), "frequency_hz": f,
            "phase_deg": list(phase)}


def _zoh(A, B, tau, x0):
    """The exact zero-order-hold response of ``ẋ = A·x + B·u`` at the sample times (row j: the
    state at t_j, the torque of row j held over the step after it)."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = A * DT, B * DT
    E = expm(M)
    Phi, G = E[:n, :n], E[:n, n]
    out = np.empty((tau.size, n))
    x = x0.copy()
    for j, u in enumerate(tau):
        out[j] = x
        x = Phi @ x + G * u
    return out


# --------------------------------------------------------------------------------------------- linear
def test_the_two_mass_response_is_the_matrix_exponential():
    """No backlash, no Coulomb friction, the hub viscous: motor and hub angles and rates follow
    the exact ZOH solution of the linear two-mass state space to 1e-6 rad (three stiffnesses)."""
    ks = [800.0, 1500.0, 4000.0]
    b = 0.3
    sc = _scenario(_tr(stiffness_nm_rad=ks), b=b, input=_harmonic([3.0, 2.0, 1.5], 2.5),
                   duration=2.0)
    res = simulate(sc, None)
    sig = res.signals
    for a, k in enumerate(ks):
        A = np.array([[0, 1, 0, 0], [-k / JM, -C / JM, k / JM, C / JM], [0, 0, 0, 1],
                      [k / JL, C / JL, -k / JL, -(C + b) / JL]], dtype=float)
        ref = _zoh(A, np.array([0, 1 / JM, 0, 0]), res.tau[:, a], np.zeros(4))
        assert np.max(np.abs(sig["motor_q"][:, a] - ref[:, 0])) <= 1e-6
        assert np.max(np.abs(res.q[:, a] - ref[:, 2])) <= 1e-6
        assert np.max(np.abs(res.qd[:, a] - ref[:, 3])) <= 1e-4
        # the logged shaft torque is k·δ + c·δ̇ of the reference state (within k·2e-6 rad)
        ts = k * (ref[:, 0] - ref[:, 2]) + C * (ref[:, 1] - ref[:, 3])
        assert np.max(np.abs(sig["shaft_torque"][:, a] - ts)) <= 2e-6 * k
        assert np.ptp(ref[:, 0] - ref[:, 2]) > 5e-4  # the belt does deflect
    assert np.all(sig["contact"] == 1.0)


def test_a_structural_mode_is_a_third_mass_in_the_matrix_exponential():
    """A reflector mode (25 Hz, ζ 0.03, 30 % of J) on the hub: the three-mass state space."""
    f, zeta, mu = 25.0, 0.03, 0.3
    mode = {"name": "reflector", "frequency_hz": [f] * 3, "damping_ratio": [zeta] * 3,
            "inertia_fraction": [mu] * 3}
    sc = _scenario(_tr() | {"modes": [mode]}, input=_harmonic([2.0, 2.0, 2.0], 4.0),
                   duration=1.5)
    res = simulate(sc, None)
    j1, jh = mu * JL, (1 - mu) * JL
    w = 2 * math.pi * f
    k1, c1 = j1 * w * w, 2 * zeta * j1 * w
    A = np.zeros((6, 6))
    A[0, 1] = A[2, 3] = A[4, 5] = 1.0
    A[1, :4] = [-K / JM, -C / JM, K / JM, C / JM]
    A[3, :] = [K / jh, C / jh, -(K + k1) / jh, -(C + c1) / jh, k1 / jh, c1 / jh]
    A[5, 2:] = [k1 / j1, c1 / j1, -k1 / j1, -c1 / j1]
    for a in range(3):
        ref = _zoh(A, np.array([0, 1 / JM, 0, 0, 0, 0]), res.tau[:, a], np.zeros(6))
        assert np.max(np.abs(res.q[:, a] - ref[:, 2])) <= 1e-6
        assert np.max(np.abs(res.signals["motor_q"][:, a] - ref[:, 0])) <= 1e-6
        assert np.ptp(ref[:, 4] - ref[:, 2]) > 1e-4  # the mode does move


# --------------------------------------------------------------------------------------------- hybrid
def _hybrid_reference(tau, k, c, beta, jm, jh, b=0.0, tc=0.0, ts=0.0):
    """The backlash (and stick-slip hub) ODE by solve_ivp (DOP853, rtol 1e-12), every contact,
    separation, stop and breakaway located as a terminal event; ``tau[j]`` held over step j.
    Returns the state [θ_m, ω_m, θ_l, ω_l] and the contact state at the sample times, and the
    number of mode changes."""
    stiction = ts > 0.0

    def shaft(y, s):
        d, dd = y[0] - y[2], y[1] - y[3]
        if beta == 0.0:
            return k * d + c * dd
        if s > 0:
            return max(0.0, k * (d - beta) + c * dd)
        if s < 0:
            return min(0.0, k * (d + beta) + c * dd)
        return 0.0

    def g_pos(y):
        p = y[0] - y[2] - beta
        return min(p, k * p + c * (y[1] - y[3]))

    def g_neg(y):
        p = y[0] - y[2] + beta
        return min(-p, -(k * p + c * (y[1] - y[3])))

    y = np.zeros(4)
    s = 0 if beta > 0 else 1
    stuck, sf = stiction, 1.0
    t0 = 0.0
    states, contacts, changes = [], [], 0
    for j, u in enumerate(tau):
        states.append(y.copy())
        contacts.append(s)
        t_end = (j + 1) * DT
        for _ in range(50):
            def rhs(t, y, s=s, stuck=stuck, sf=sf, u=u):
                f = shaft(y, s)
                acc = 0.0 if stuck else (f - b * y[3] - (sf * tc if stiction else 0.0)) / jh
                return [y[1], (u - f) / jm, y[3], acc]

            events, kinds = [], []
            if beta > 0:
                if s == 0:
                    events += [lambda t, y: g_pos(y), lambda t, y: g_neg(y)]
                    kinds += [("enter", 1, 1), ("enter", -1, 1)]
                else:
                    events.append((lambda t, y: g_pos(y)) if s > 0 else (lambda t, y: g_neg(y)))
                    kinds.append(("leave", 0, -1))
            if stiction:
                if stuck:
                    events += [lambda t, y, s=s: shaft(y, s) - ts,
                               lambda t, y, s=s: -shaft(y, s) - ts]
                    kinds += [("break", 1, 1), ("break", -1, 1)]
                else:
                    events.append(lambda t, y: y[3])
                    kinds.append(("stop", 0, -sf))
            for e, kd in zip(events, kinds, strict=True):
                e.terminal, e.direction = True, kd[2]
            sol = solve_ivp(rhs, (t0, t_end), y, method="DOP853", rtol=1e-12, atol=1e-14,
                            events=events or None)
            y, t0 = sol.y[:, -1].copy(), sol.t[-1]
            if sol.status != 1:
                break
            changes += 1
            hit = next(i for i, te in enumerate(sol.t_events) if te.size)
            what, side, _ = kinds[hit]
            if what == "enter":
                s = side
            elif what == "leave":
                s = 0
            elif what == "break":
                stuck, sf = False, float(side)
            if what == "stop" or (what in ("enter", "leave") and stuck):
                y[3] = 0.0
                f = shaft(y, s)
                stuck = abs(f) <= ts
                if not stuck:
                    sf = 1.0 if f > 0 else -1.0
        t0 = t_end
    return np.array(states), np.array(contacts), changes


def test_backlash_impacts_follow_the_event_located_solve_ivp():
    """0.4° of play, a 3 Hz torque reversing through it: every contact, bounce and separation
    located (more than 20 of them), the angles within 1e-6 rad of solve_ivp at every sample and
    the logged contact state the reference's."""
    backlash = 0.4
    sc = _scenario(_tr(backlash_deg=backlash), b=0.2, input=_harmonic([1.0, 1.0, 1.0], 3.0),
                   duration=1.2)
    res = simulate(sc, None)
    beta = 0.5 * math.radians(backlash)
    for a in range(3):
        ref, contact, changes = _hybrid_reference(res.tau[:, a], K, C, beta, JM, JL, b=0.2)
        assert changes > 20, changes
        assert np.max(np.abs(res.signals["motor_q"][:, a] - ref[:, 0])) <= 1e-6
        assert np.max(np.abs(res.q[:, a] - ref[:, 2])) <= 1e-6
        assert np.mean(res.signals["contact"][:, a] == contact) > 0.999
        # inside the gap no torque is transmitted
        gap = res.signals["contact"][:, a] == 0
        assert gap.any() and np.all(res.signals["shaft_torque"][gap, a] == 0.0)


def test_backlash_with_a_sticking_hub_follows_solve_ivp():
    """The play and the hub's stick-slip (Coulomb 0.3, static 0.5 N·m) together: stops,
    breakaways and impacts, within 1e-6 rad of the reference."""
    backlash = 0.3
    sc = _scenario(_tr(backlash_deg=backlash), friction="stick-slip", coulomb=0.3, static=0.5,
                   input=_harmonic([0.9, 0.7, 1.2], 2.0), duration=1.5)
    res = simulate(sc, None)
    beta = 0.5 * math.radians(backlash)
    for a in range(3):
        ref, _, changes = _hybrid_reference(res.tau[:, a], K, C, beta, JM, JL, tc=0.3, ts=0.5)
        assert changes > 10, changes
        assert np.max(np.abs(res.q[:, a] - ref[:, 2])) <= 1e-6, a
        assert np.max(np.abs(res.signals["motor_q"][:, a] - ref[:, 0])) <= 1e-6, a
        stuck = ref[:, 3] == 0.0
        assert stuck.any() and np.all(res.qd[stuck, a] == 0.0)  # at rest exactly


@pytest.mark.parametrize(("p0", "pd0", "u"), [(-1e-4, 0.5, 0.5), (-3e-4, 0.5, 0.5),
                                         (-1e-5, 0.05, 0.5), (-2e-4, 0.3, -0.5)])
def test_one_step_across_a_contact_is_solve_ivps(p0, pd0, u):
    """One plant step from inside the gap into contact on the positive flank: the located split
    step against solve_ivp (the contact as a terminal event, then the contact ODE) to 1e-8 rad —
    RK4's own error over the step, without the trajectories' accumulation."""
    from workbench.models.antenna import build_plant
    from workbench.models.plant import transmission as T

    backlash = 0.2
    beta = 0.5 * math.radians(backlash)
    table = build_plant(_scenario(_tr(backlash_deg=backlash)).config).transmission
    y0 = np.array([beta + p0, pd0, 0.0, 0.0])
    x = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    s = T.init_state(table, x)
    s[0, T.S_QM], s[0, T.S_WM] = y0[0], y0[1]
    T.transmission_step(table, 0, s, x, 0, 0.0, 0.0, 0.0, 1e-3, u, 0.0, 0.0, DT)

    def rhs(t, y, contact):
        f = max(0.0, K * (y[0] - y[2] - beta) + C * (y[1] - y[3])) if contact else 0.0
        return [y[1], (u - f) / JM, y[3], f / JL]

    def touch(t, y, contact):
        return y[0] - y[2] - beta
    touch.terminal, touch.direction = True, 1
    gap = solve_ivp(rhs, (0.0, DT), y0, args=(False,), events=touch, method="DOP853",
                    rtol=1e-13, atol=1e-15)
    assert gap.status == 1  # it does reach the flank inside the step
    ref = solve_ivp(rhs, (gap.t[-1], DT), gap.y[:, -1], args=(True,), method="DOP853",
                    rtol=1e-13, atol=1e-15).y[:, -1]
    assert s[0, T.S_CONTACT] == 1.0
    assert abs(s[0, T.S_QM] - ref[0]) <= 1e-8
    assert abs(x[0] - ref[2]) <= 1e-8
    assert abs(s[0, T.S_WM] - ref[1]) <= 1e-6


# --------------------------------------------------------------------------------------------- modes
def _frequency(t, x):
    """Frequency of an oscillation about its mean from its first and last upward zero crossings
    (linearly interpolated)."""
    x = x - x.mean()
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    tc = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    return (up.size - 1) / (tc[-1] - tc[0])


def test_the_free_oscillation_is_at_sqrt_k_over_j_eff():
    """A torque step on an undamped frictionless belt: the deflection oscillates about its
    accelerating equilibrium at √(k/J_eff)/2π, J_eff = J_m·J_l/(J_m + J_l)."""
    ks = [500.0, 1500.0, 3000.0]
    step = {"kind": "step", "amplitude_nm": [1.0] * 3, "start_s": 0.0}
    res = simulate(_scenario(_tr(stiffness_nm_rad=ks, damping_nms_rad=0.0), input=step,
                             duration=2.0), None)
    j_eff = JM * JL / (JM + JL)
    for a, k in enumerate(ks):
        d = res.signals["motor_q"][:, a] - res.q[:, a]
        f = _frequency(res.t, d)
        w = math.sqrt(k / j_eff)
        assert f == pytest.approx(w / (2 * math.pi), rel=5e-5), (a, f)
        # what is left is RK4's own dispersion: arg R(iωh) = ωh·(1 − (ωh)⁴/120 + …)
        assert f == pytest.approx(w / (2 * math.pi) * (1 - (w * DT) ** 4 / 120), rel=2e-6)


def test_a_mode_and_the_belt_ring_at_the_chains_eigenfrequencies():
    """A 15 Hz pedestal mode (20 % of J) behind the belt: the three-mass chain rings at the two
    eigenfrequencies of K·v = ω²·M·v (scipy's eigh), found as the peaks of the deflections'
    spectrum; the configured 15 Hz is the mode's with the hub held."""
    f1, mu = 15.0, 0.2
    mode = {"name": "pedestal", "frequency_hz": [f1] * 3, "damping_ratio": [0.0] * 3,
            "inertia_fraction": [mu] * 3}
    step = {"kind": "step", "amplitude_nm": [1.0] * 3, "start_s": 0.0}
    res = simulate(_scenario(_tr(damping_nms_rad=0.0) | {"modes": [mode]}, input=step,
                             duration=20.0), None)
    j1, jh = mu * JL, (1 - mu) * JL
    k1 = j1 * (2 * math.pi * f1) ** 2
    Kmat = np.array([[K, -K, 0], [-K, K + k1, -k1], [0, -k1, k1]])
    w2 = eigh(Kmat, np.diag([JM, jh, j1]), eigvals_only=True)
    expected = np.sqrt(w2[1:]) / (2 * math.pi)
    assert math.sqrt(k1 / j1) / (2 * math.pi) == pytest.approx(f1)
    d = res.signals["motor_q"][:, 0] - res.q[:, 0]
    n = d.size
    spec = np.abs(np.fft.rfft((d - d.mean()) * np.hanning(n), 16 * n))
    freqs = np.fft.rfftfreq(16 * n, DT)
    peaks = [j for j in range(1, spec.size - 1) if spec[j] > spec[j - 1] and spec[j] > spec[j + 1]
             and spec[j] > 1e-3 * spec.max()]
    found = sorted(freqs[j] for j in sorted(peaks, key=lambda j: -spec[j])[:2])
    np.testing.assert_allclose(found, expected, rtol=2e-3)


# --------------------------------------------------------------------------------------------- drive
def test_through_a_drive_the_chain_gains_the_delivered_torque_as_momentum():
    """With a drive on the motor side (its rotor N²·J_m the motor side), no friction: the
    momentum of motor side and hub changes by the delivered torque over each step (internal
    torques cancel, so RK4 keeps it to round-off), and the drive's current follows its lag."""
    drive = {"gear_ratio": [60.0] * 3, "motor_inertia_kg_m2": [1.2e-5] * 3,
             "torque_constant_nm_a": [0.07] * 3, "resistance_ohm": [1.0] * 3,
             "inductance_h": [1e-3] * 3, "bus_voltage_v": [48.0] * 3,
             "current_limit_a": [8.0] * 3, "current_bandwidth_hz": [300.0] * 3,
             "torque_ripple_fraction": [0.05] * 3}
    tr = {k: v for k, v in _tr(backlash_deg=0.2).items() if k != "motor_side_inertia_kg_m2"}
    res = simulate(_scenario(tr, drive=drive, input=_harmonic([3.0, 2.0, 1.0], 2.0),
                             duration=1.0), None)
    jm = 60.0**2 * 1.2e-5
    p = jm * res.signals["motor_qd"] + JL * res.qd
    np.testing.assert_allclose(np.diff(p, axis=0), DT * res.tau[:-1], atol=1e-12)
    assert np.ptp(res.signals["motor_current"]) > 0.1
    assert np.any(res.signals["contact"] == 0) and np.any(res.signals["contact"] != 0)


def test_the_plant_parameters_see_the_whole_inertia():
    from workbench.models.antenna import build_plant
    from workbench.models.plant.siso import P_J
    from workbench.models.plant.transmission import T_IJH, T_IJM, T_JH

    plant = build_plant(_scenario(_tr()).config)
    np.testing.assert_allclose(plant.params[:, P_J], JL + JM)
    np.testing.assert_allclose(1 / plant.transmission[:, T_IJM], JM)
    np.testing.assert_allclose(plant.transmission[:, T_JH], JL)
    np.testing.assert_allclose(1 / plant.transmission[:, T_IJH], JL)
    assert plant.has_transmission and not build_plant(_scenario(None).config).has_transmission


# --------------------------------------------------------------------------------------------- state
def test_the_state_carries_over_between_chunks(monkeypatch):
    from workbench.sim import build

    sc = _scenario(_tr(backlash_deg=0.4), friction="stick-slip", coulomb=0.3, static=0.5,
                   input=_harmonic([1.0, 1.0, 1.0], 3.0), duration=0.6)
    whole = simulate(sc, None)
    monkeypatch.setattr(build, "CHUNK_SECONDS", 0.05)
    chunked = simulate(sc, None)
    np.testing.assert_array_equal(chunked.q, whole.q)
    for name in ("motor_q", "motor_qd", "shaft_torque", "contact"):
        np.testing.assert_array_equal(chunked.signals[name], whole.signals[name])


def test_without_a_transmission_its_columns_stay_zero():
    res = simulate(_scenario(None, input=_harmonic([1.0] * 3, 1.0), duration=0.2), None)
    for name in ("motor_q", "motor_qd", "shaft_torque", "contact"):
        assert np.all(res.signals[name] == 0.0)


# --------------------------------------------------------------------------------------------- config
@pytest.mark.parametrize(("change", "key"), [
    ({"stiffness_nm_rad": [0.0, 1.0, 1.0]}, "antenna.transmission.stiffness_nm_rad.0"),
    ({"damping_nms_rad": [1.0, -1.0, 1.0]}, "antenna.transmission.damping_nms_rad.1"),
    ({"backlash_deg": [0.1, 0.1, -0.1]}, "antenna.transmission.backlash_deg.2"),
    ({"backlash_deg": [0.1, 0.1, 180.0]}, "antenna.transmission: backlash_deg"),
    ({"stifness_nm_rad": [1.0] * 3}, "antenna.transmission.stifness_nm_rad: unknown key"),
    ({"motor_side_inertia_kg_m2": None}, "transmission.motor_side_inertia_kg_m2: required"),
    ({"modes": [{"frequency_hz": [20.0] * 3, "inertia_fraction": [0.6, 0.0, 0.0]},
                {"frequency_hz": [30.0] * 3, "inertia_fraction": [0.5, 0.0, 0.0]}]},
     "antenna.transmission: modes: the inertia_fraction of azimuth adds up to 1.1"),
    ({"modes": [{"frequency_hz": [20.0] * 3, "inertia_fraction": [1.0, 0.0, 0.0]}]},
     "antenna.transmission.modes.0.inertia_fraction.0"),
    ({"modes": [{"frequency_hz": [20.0] * 3, "inertia_fraction": [0.1] * 3}] * 3},
     "antenna.transmission.modes"),
    ({"modes": [{"frequency_hz": [20.0] * 3, "inertia_fraction": [0.1] * 3, "zeta": 0.1}]},
     "antenna.transmission.modes.0.zeta: unknown key"),
])
def test_a_bad_transmission_is_refused_naming_the_key(change, key):
    tr = _tr()
    for k, v in change.items():
        if v is None:
            del tr[k]
        else:
            tr[k] = v
    with pytest.raises(ConfigError) as err:
        _scenario(tr)
    assert key in str(err.value)
    assert "\n" not in str(err.value)


def test_a_drive_sets_the_motor_side_and_refuses_a_second_one():
    drive = {"gear_ratio": [60.0] * 3, "motor_inertia_kg_m2": [1.2e-5] * 3,
             "torque_constant_nm_a": [0.07] * 3, "resistance_ohm": [1.0] * 3,
             "inductance_h": [1e-3] * 3, "bus_voltage_v": [24.0] * 3,
             "current_limit_a": [8.0] * 3, "current_bandwidth_hz": [300.0] * 3}
    with pytest.raises(ConfigError, match="motor_side_inertia_kg_m2: with"):
        _scenario(_tr(), drive=drive)


def test_a_too_stiff_belt_for_the_step_warns():
    from workbench.errors import StabilityWarning
    from workbench.models.antenna import build_plant

    with pytest.warns(StabilityWarning, match="transmission"):
        build_plant(_scenario(_tr(stiffness_nm_rad=1e6)).config)


def test_the_resolved_config_validates_again():
    mode = {"frequency_hz": [20.0] * 3, "inertia_fraction": [0.1] * 3}
    sc = _scenario(_tr(backlash_deg=0.1) | {"modes": [mode]})
    again = scenario_from_dict(sc.resolved())
    assert again.config.antenna.transmission == sc.config.antenna.transmission


# --------------------------------------------------------------------------------------------- sensors, log
def test_a_motor_side_encoder_reads_the_motor_side():
    sc = _scenario(_tr(backlash_deg=0.4), input=_harmonic([1.0] * 3, 3.0), duration=0.5)
    data = sc.resolved()
    data["sensors"] = {"menc": {"type": "encoder", "side": "motor", "counts_per_rev":
                                [2**20] * 3}, "enc": {"type": "encoder"}}
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = simulate(scenario_from_dict(data), None)
        cpr = 2**20 / (2 * math.pi)
        np.testing.assert_allclose(res.signals["sensors.menc"],
                                   np.floor(res.signals["motor_q"] * cpr) / cpr, rtol=0,
                                   atol=1e-15)
        assert np.max(np.abs(res.signals["sensors.menc"] - res.signals["sensors.enc"])) > 1e-3
        with pytest.raises(Exception, match="sensors.menc.side"):
            simulate(scenario_from_dict({**data, "antenna": {
                k: v for k, v in data["antenna"].items() if k != "transmission"}}), None)


def test_the_log_carries_the_transmission_and_only_with_one(tmp_path):
    from workbench.io.log import read_log

    path = tmp_path / "tr.mcap"
    res = simulate(_scenario(_tr(backlash_deg=0.4), input=_harmonic([1.0] * 3, 3.0),
                             duration=0.3), path)
    topic = read_log(path).topics["/joints/transmission"]
    np.testing.assert_array_equal(topic["contact_azimuth"], res.signals["contact"][:, 0])
    np.testing.assert_array_equal(topic["motor_q_elevation"], res.signals["motor_q"][:, 2])
    assert "shaft_torque_cross_level" in topic
    plain = tmp_path / "plain.mcap"
    simulate(_scenario(None, duration=0.05), plain)
    assert "/joints/transmission" not in read_log(plain).topics
