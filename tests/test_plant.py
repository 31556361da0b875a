"""The 3×SISO plant against closed forms and an event-located scipy reference."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from workbench.errors import ParameterError
from workbench.models.plant import simulate_siso

DT = 1e-3


def viscous_closed_form(t, tau, J, b, q0=0.0, v0=0.0):
    """J v' + b v = tau with constant tau: v(t), q(t)."""
    v_inf = tau / b
    e = np.exp(-b * t / J)
    v = v_inf + (v0 - v_inf) * e
    q = q0 + v_inf * t + (v0 - v_inf) * J / b * (1.0 - e)
    return q, v


@pytest.mark.parametrize("law", ["sign", "stick-slip", "tanh"])
def test_viscous_only_matches_closed_form(law):
    steps = 3000
    J, b, tau = np.array([3.0, 2.0, 1.0]), np.array([0.2, 0.5, 1.5]), np.array([1.5, -0.7, 0.3])
    q0, v0 = np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.0, -1.0])
    q, v = simulate_siso(np.tile(tau, (steps, 1)), DT, J, b, 0.0, friction=law, q0=q0, qd0=v0)
    t = (np.arange(steps) + 1)[:, None] * DT
    q_ref, v_ref = viscous_closed_form(t, tau, J, b, q0, v0)
    np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-11)
    np.testing.assert_allclose(v, v_ref, rtol=0, atol=1e-11)


def test_stuck_axis_stays_exactly_at_rest():
    rng = np.random.default_rng(1)
    T = np.array([10.0, 4.0, 2.5])
    tau = rng.uniform(-1, 1, (5000, 3)) * T * 0.999
    q, v = simulate_siso(tau, DT, [3, 2, 1], 0.2, T, friction="stick-slip", q0=[0.3, -1.0, 2.0])
    assert np.all(v == 0.0)
    assert np.all(q == np.array([0.3, -1.0, 2.0]))


def test_breakaway_follows_closed_form():
    """From rest, a torque above T slides with net torque tau - T (closed form)."""
    J, b, T, tau = 2.0, 0.4, 10.0, 10.5
    steps = 2000
    q, v = simulate_siso(np.tile([tau, -tau, 9.99], (steps, 1)), DT, J, b, T)
    t = (np.arange(steps) + 1) * DT
    q_ref, v_ref = viscous_closed_form(t, tau - T, J, b)
    np.testing.assert_allclose(v[:, 0], v_ref, atol=1e-12)
    np.testing.assert_allclose(q[:, 0], q_ref, atol=1e-12)
    np.testing.assert_allclose(v[:, 1], -v_ref, atol=1e-12)  # symmetric
    assert np.all(v[:, 2] == 0.0)  # just below breakaway: stuck


def test_stribeck_needs_static_level_to_break_away():
    steps = 500
    tau = np.tile([11.0, 12.5, 0.0], (steps, 1))  # between Tc and Ts, above Ts, none
    q, v = simulate_siso(tau, DT, 1.0, 0.2, 10.0, friction="stribeck", T_static=12.0, width=0.01)
    assert np.all(v[:, 0] == 0.0)
    assert v[-1, 1] > 0.0
    # Once sliding fast, friction falls to the Coulomb level: acceleration (12.5 - 10 - b v)/J.
    a_end = (v[-1, 1] - v[-2, 1]) / DT
    assert a_end == pytest.approx(12.5 - 10.0 - 0.2 * v[-1, 1], rel=1e-3)


def hybrid_reference(tau_segments, seg_len, J, b, T):
    """Exact stick-slip with scipy: event-located velocity zero crossings, tight tolerance.

    The torque is constant on each segment (so both solvers see the same input).
    """
    q, v, t0 = 0.0, 0.0, 0.0
    out = []
    for tau in tau_segments:
        t_end = t0 + seg_len
        t = t0
        while t < t_end - 1e-15:
            if v == 0.0:
                if abs(tau) <= T:
                    break  # stuck for the rest of the segment
                s = np.sign(tau)
            else:
                s = np.sign(v)

            def rhs(_t, y, s=s, tau=tau):
                return [y[1], (tau - b * y[1] - T * s) / J]

            def stop(_t, y, s=s):
                return y[1] * s if abs(y[1]) > 0 else 0.0

            stop.terminal, stop.direction = True, -1
            sol = solve_ivp(rhs, (t, t_end), [q, v], method="DOP853", rtol=1e-13, atol=1e-15,
                            events=stop, dense_output=False)
            q, v = sol.y[0, -1], sol.y[1, -1]
            t = sol.t[-1]
            if sol.status == 1:  # velocity crossed zero: stop exactly
                v = 0.0
                if abs(tau) <= T:
                    break
        out.append((t_end, q, v))
        t0 = t_end
    return np.array(out)


def test_stick_slip_against_event_located_solve_ivp():
    J, b, T = 1.0, 0.2, 10.0
    seg = 0.05  # torque held over 50 ms segments (50 plant steps each)
    t_seg = np.arange(0, 10.0, seg)
    tau_seg = 11.0 * np.sin(0.4 * np.pi * t_seg) + 2.0 * np.sin(3.1 * t_seg)
    ref = hybrid_reference(tau_seg, seg, J, b, T)
    n_per = int(round(seg / DT))
    tau = np.repeat(tau_seg, n_per)
    q, v = simulate_siso(np.stack([tau, tau, tau], 1), DT, J, b, T)
    ends = np.arange(1, len(tau_seg) + 1) * n_per - 1
    assert np.any(ref[:, 2] == 0.0) and np.any(ref[:, 2] != 0.0)  # both phases occur
    np.testing.assert_allclose(q[ends, 0], ref[:, 1], atol=1e-9)
    np.testing.assert_allclose(v[ends, 0], ref[:, 2], atol=1e-9)
    # stuck exactly where the reference is stuck
    assert np.array_equal(v[ends, 0] == 0.0, ref[:, 2] == 0.0)


def test_rk4_is_fourth_order_on_smooth_law():
    J, b, T, width = 1.0, 0.2, 2.0, 0.3
    horizon, seg = 2.0, 0.1
    tau_seg = 3.0 * np.sin(2.0 * np.arange(0, horizon, seg))

    def rhs(t, y):
        tau = tau_seg[min(int(t / seg + 1e-9), len(tau_seg) - 1)]
        return [y[1], (tau - b * y[1] - T * np.tanh(y[1] / width)) / J]

    # Reference: integrate segment by segment so the piecewise-constant input is exact.
    y = np.array([0.0, 0.5])
    for i in range(len(tau_seg)):
        y = solve_ivp(rhs, (i * seg, (i + 1) * seg), y, method="DOP853", rtol=1e-13,
                      atol=1e-14).y[:, -1]
    errors = []
    for h in (0.02, 0.01, 0.005):
        n = int(round(seg / h))
        tau = np.repeat(tau_seg, n)
        q, v = simulate_siso(np.stack([tau] * 3, 1), h, J, b, T, friction="tanh", width=width,
                             qd0=0.5)
        errors.append(np.hypot(q[-1, 0] - y[0], v[-1, 0] - y[1]))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.7) & (orders < 4.3)), (errors, orders)


@pytest.mark.parametrize("law", ["sign", "stick-slip", "tanh", "stribeck"])
def test_batch_equals_loop_of_single_runs_bit_for_bit(law):
    rng = np.random.default_rng(7)
    n, steps = 6, 1500
    tau = rng.normal(0, 8, (n, steps, 3))
    J = rng.uniform(0.5, 3, (n, 3))
    b = rng.uniform(0.0, 0.5, (n, 3))
    T = rng.uniform(0.0, 6, (n, 3))
    q0 = rng.normal(0, 1, (n, 3))
    kw = dict(T_static=T * 1.3, width=0.02) if law == "stribeck" else {}
    qb, vb = simulate_siso(tau, DT, J, b, T, friction=law, q0=q0,
                           **{k: (x if np.isscalar(x) else x) for k, x in kw.items()})
    for i in range(n):
        kwi = {k: (x if np.isscalar(x) else x[i]) for k, x in kw.items()}
        qi, vi = simulate_siso(tau[i], DT, J[i], b[i], T[i], friction=law, q0=q0[i], **kwi)
        assert np.array_equal(qi, qb[i]) and np.array_equal(vi, vb[i])


@pytest.mark.parametrize("law", ["sign", "stick-slip", "stribeck"])
def test_lanes_of_a_large_batch_are_the_single_runs_bit_for_bit(law):
    """A batch of several lane blocks (the last one partial), one broadcast torque, a base
    acceleration per run, initial rates, a torque limit and decimation: each run is its own
    single run, bit for bit, through the breakaways and stops the noise gives."""
    rng = np.random.default_rng(11)
    n, steps = 301, 400
    tau = rng.normal(0, 6, (steps, 3))
    alpha = rng.normal(0, 2, (n, steps, 3))
    J = rng.uniform(0.5, 3, (n, 3))
    T = rng.uniform(0.0, 6, (n, 3))
    qd0 = rng.normal(0, 0.3, (n, 3))
    qd0[::5] = 0.0  # some runs start at rest
    kw = dict(T_static=T * 1.3, width=0.02) if law == "stribeck" else {}
    qb, vb = simulate_siso(tau, DT, J, 0.1, T, friction=law, qd0=qd0, tau_max=8.0,
                           base_accel=alpha, decimate=3, **kw)
    assert qb.shape == (n, steps // 3, 3)
    for i in list(range(0, n, 37)) + [n - 1]:
        kwi = {k: (x if np.isscalar(x) else x[i]) for k, x in kw.items()}
        qi, vi = simulate_siso(tau, DT, J[i], 0.1, T[i], friction=law, qd0=qd0[i], tau_max=8.0,
                               base_accel=alpha[i], decimate=3, **kwi)
        assert np.array_equal(qi, qb[i]) and np.array_equal(vi, vb[i]), i


def test_broadcast_one_input_many_parameter_sets():
    tau = np.tile([2.0, 1.0, 0.5], (800, 1))
    J = np.array([[1.0, 1, 1], [2, 2, 2], [4, 4, 4]])
    q, v = simulate_siso(tau, DT, J, 0.3, 0.0)
    assert q.shape == (3, 800, 3)
    t = (np.arange(800) + 1) * DT
    for i in range(3):
        _, v_ref = viscous_closed_form(t[:, None], np.array([2.0, 1.0, 0.5]), J[i], 0.3)
        np.testing.assert_allclose(v[i], v_ref, atol=1e-11)


def test_torque_saturation_and_base_coupling():
    steps = 1000
    tau = np.tile([50.0, -50.0, 1.0], (steps, 1))
    alpha = np.tile([0.0, 0.0, 2.0], (steps, 1))  # base accelerates along elevation
    J, b = np.array([1.0, 2.0, 0.5]), 0.25
    q, v = simulate_siso(tau, DT, J, b, 0.0, tau_max=[5.0, 3.0, 100.0], base_accel=alpha)
    t = (np.arange(steps) + 1)[:, None] * DT
    net = np.array([5.0, -3.0, 1.0 - 0.5 * 2.0])  # saturated; tau - J*alpha
    _, v_ref = viscous_closed_form(t, net, J, b)
    np.testing.assert_allclose(v, v_ref, atol=1e-11)


def test_sign_law_never_rests_but_stays_within_one_step_of_zero():
    """eq. (2) literally: below T the axis cannot stick; |v| stays below (T + |tau|)·dt/J."""
    tau = np.tile([5.0, 0.0, -3.0], (2000, 1))
    q, v = simulate_siso(tau, DT, 1.0, 0.2, 10.0, friction="sign")
    assert np.max(np.abs(v)) <= (10.0 + 5.0) * DT
    assert np.all(v[:, 0] != 0.0) and np.all(v[:, 2] != 0.0)  # creeps: never at rest
    assert np.all(v[:, 1] == 0.0)  # no torque, starts at rest: sign(0) = 0 keeps it there


def test_decimate_and_out_buffers():
    rng = np.random.default_rng(3)
    tau = rng.normal(0, 12, (2, 1000, 3))
    q, v = simulate_siso(tau, DT, 1.0, 0.2, 10.0)
    qo, vo = np.zeros((2, 100, 3)), np.zeros((2, 100, 3))
    qd, vd = simulate_siso(tau, DT, 1.0, 0.2, 10.0, decimate=10, out=(qo, vo))
    assert qd.base is qo or qd is qo or np.shares_memory(qd, qo)
    assert np.array_equal(qo, q[:, 9::10]) and np.array_equal(vo, v[:, 9::10])


@pytest.mark.parametrize("kwargs, name", [
    (dict(J=0.0), "J"), (dict(J=[1, -1, 1]), "J"), (dict(b=-0.1), "b"), (dict(T=-1), "T"),
    (dict(dt=0.0), "dt"), (dict(dt=float("nan")), "dt"), (dict(J=float("nan")), "J"),
    (dict(T=[1, 1, float("nan")]), "T"), (dict(friction="coulomb"), "friction"),
    (dict(tau_max=0.0), "tau_max"), (dict(q0=[0, float("inf"), 0]), "q0"),
    (dict(tau=np.full((10, 3), np.nan)), "tau"), (dict(tau=np.zeros((10, 2))), "tau"),
    (dict(friction="stribeck"), "T_static"), (dict(T_static=5.0, T=10.0), "T_static"),
])
def test_bad_parameters_name_the_parameter(kwargs, name):
    args = dict(tau=np.zeros((10, 3)), dt=DT, J=1.0, b=0.2, T=10.0)
    args.update(kwargs)
    with pytest.raises(ParameterError, match=rf"^{name}:"):
        simulate_siso(**args)
