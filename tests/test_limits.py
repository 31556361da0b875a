"""The limits of [antenna.limits] (workbench.models.plant.limits, the tracker's shaping and cable
wrap) against independent references: the end-stop impacts (with stick-slip) against an
event-located ``solve_ivp`` of the hybrid ODE written out here; the acquisition slew against the
closed-form trapezoid (triangle) time of the rate and acceleration limits; the cable wrap's
unwinds on a circling vehicle, muted by the terminal's own decision; the configuration errors;
bit-identity off the stops and without limits."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from workbench.components import bus as B
from workbench.scenario import ConfigError, load_scenario, scenario_from_dict
from workbench.sim import simulate

DT = 1e-3
J = (0.9, 0.45, 0.25)


def wrap(x):
    """Angles into [−π, π)."""
    return (np.asarray(x) + math.pi) % (2 * math.pi) - math.pi


def _open_loop(limits, *, amp=(2.5, 2.0, 1.0), f=0.7, coulomb=0.2, static=None, duration=3.0,
               initial=(0.0, 0.0, 10.0), friction="stick-slip"):
    a = {"inertia_kg_m2": list(J), "damping_nms": [0.05] * 3, "coulomb_nm": [coulomb] * 3,
         "friction": friction, "base_coupling": False, "initial_deg": list(initial),
         "limits": limits}
    if static is not None:
        a["static_friction_nm"] = [static] * 3
    return scenario_from_dict({"duration_s": duration, "rates": {"plant_hz": 1.0 / DT},
                               "log": {"rate_hz": 1.0 / DT}, "antenna": a,
                               "vehicle": {"profile": "static"},
                               "input": {"kind": "harmonic", "amplitude_nm": list(amp),
                                         "frequency_hz": f, "phase_deg": [0.0, 40.0, 80.0]}})


# --------------------------------------------------------------------------------------- end stops
def _stop_reference(tau, q0, Jx, b, tc, ts, lo, hi, k, c):
    """The axis with end stops by solve_ivp (DOP853, rtol 1e-12): every stop contact, release and
    rate zero (stick or reverse) located as a terminal event; ``tau[j]`` held over step j.
    Returns the angle and rate at the sample times, the contact states and the mode changes."""

    def stop(y, s):
        if s > 0:
            return -(k * (y[0] - hi) + c * y[1])
        if s < 0:
            return -(k * (y[0] - lo) + c * y[1])
        return 0.0

    def g_hi(t, y):
        p = y[0] - hi
        return min(p, k * p + c * y[1])

    def g_lo(t, y):
        p = y[0] - lo
        return min(-p, -(k * p + c * y[1]))

    y = np.array([q0, 0.0])
    s = 0
    stuck, sf = True, 1.0
    states, contacts, changes = [], [], 0
    t0 = 0.0
    for j, u in enumerate(tau):
        states.append(y.copy())
        contacts.append(s)
        if y[1] == 0.0:  # at rest: the held torque decides, against static friction
            net = u + stop(y, s)
            stuck = abs(net) <= ts
            sf = 1.0 if net > 0 else -1.0
        t_end = (j + 1) * DT
        for _ in range(50):
            if stuck:
                break

            def rhs(t, y, s=s, sf=sf, u=u):
                return [y[1], (u + stop(y, s) - b * y[1] - sf * tc) / Jx]

            events, kinds = [], []
            if s == 0:
                events += [g_hi, g_lo]
                kinds += [("enter", 1, 1), ("enter", -1, 1)]
            else:
                events.append(g_hi if s > 0 else g_lo)
                kinds.append(("leave", 0, -1))

            def rest(t, y):
                return y[1]
            events.append(rest)
            kinds.append(("rest", 0, -sf))
            for e, kd in zip(events, kinds, strict=True):
                e.terminal, e.direction = True, kd[2]
            sol = solve_ivp(rhs, (t0, t_end), y, method="DOP853", rtol=1e-12, atol=1e-14,
                            events=events)
            y, t0 = sol.y[:, -1].copy(), sol.t[-1]
            if sol.status != 1:
                break
            changes += 1
            what, side, _ = kinds[next(i for i, te in enumerate(sol.t_events) if te.size)]
            if what == "enter":
                s = side
            elif what == "leave":
                s = 0
            else:
                y[1] = 0.0
                net = u + stop(y, s)
                stuck = abs(net) <= ts
                sf = 1.0 if net > 0 else -1.0
        t0 = t_end
    return np.array(states), np.array(contacts), changes


STOPS = {"azimuth": {"stop_deg": [-10.0, 12.0], "stop_stiffness_nm_rad": 8000.0,
                     "stop_damping_ratio": 0.3},
         "cross_level": {"stop_deg": [-30.0, 30.0], "stop_stiffness_nm_rad": 3000.0,
                         "stop_damping_ratio": 0.1},
         "elevation": {"stop_deg": [5.0, 20.0], "stop_stiffness_nm_rad": 2000.0,
                       "stop_damping_ratio": 1.0}}


@pytest.mark.parametrize(("coulomb", "static"), [(0.2, None), (0.15, 0.3)])
def test_end_stop_impacts_follow_the_event_located_solve_ivp(coulomb, static):
    """A harmonic torque drives every axis into both stops, bouncing (ζ 0.1–1) and sticking
    (stick-slip, static friction above Coulomb): the angle within 1e-6 rad of the event-located
    solve_ivp at every sample, the logged contact (from the stop torque) the reference's."""
    sc = _open_loop(STOPS, coulomb=coulomb, static=static, duration=4.0)
    res = simulate(sc, None)
    ts = coulomb if static is None else static
    for a, name in enumerate(("azimuth", "cross_level", "elevation")):
        lim = STOPS[name]
        k = lim.get("stop_stiffness_nm_rad", 5000.0)
        c = 2 * lim["stop_damping_ratio"] * math.sqrt(k * J[a])
        lo, hi = (math.radians(x) for x in lim["stop_deg"])
        q0 = math.radians(sc.config.antenna.initial_deg[a])
        ref, contact, changes = _stop_reference(res.tau[:, a], q0, J[a], 0.05, coulomb, ts, lo,
                                                hi, k, c)
        assert changes > 8, (name, changes)
        assert np.any(contact > 0) and np.any(contact < 0), name  # both stops hit
        assert np.max(np.abs(res.q[:, a] - ref[:, 0])) <= 1e-6, name
        assert np.max(np.abs(res.qd[:, a] - ref[:, 1])) <= 1e-4, name
        # the stop torque is logged in contact only, and it pushes (never pulls)
        st = res.signals["stop_torque"][:, a]
        on = st != 0.0
        assert np.mean(on == (contact != 0)) > 0.998, name
        assert np.all(st[contact > 0] <= 0.0) and np.all(st[contact < 0] >= 0.0)
        # the KPIs count the reference's contacts (its samples where a contact begins)
        began = (contact != 0) & ~np.concatenate([[False], contact[:-1] != 0])
        assert res.kpis[f"end_stop_hits_{name}"] == np.count_nonzero(began), name
        assert res.kpis[f"end_stop_time_{name}_s"] == pytest.approx(
            np.count_nonzero(contact != 0) * DT, abs=3 * DT)
        # stuck samples are exactly at rest (the elevation sticks between its stops)
        rest = ref[:, 1] == 0.0
        assert np.all(res.qd[rest, a] == 0.0), name
        if name == "elevation":
            assert np.count_nonzero(rest) > 200


def test_one_step_into_a_stop_is_solve_ivps():
    """One plant step from free motion into the upper stop: the located split step against
    solve_ivp (the contact a terminal event, then the contact ODE) to 1e-9 rad."""
    from workbench.models.antenna import build_plant
    from workbench.models.plant import limits as L
    from workbench.models.plant.friction import STICK_SLIP

    plant = build_plant(_open_loop(STOPS).config)
    table = plant.limits
    a, Jx, b, tc, u = 2, J[2], 0.05, 0.2, 0.7
    hi, k, c = table[a, L.L_HI], table[a, L.L_K], table[a, L.L_C]
    for p0, v0 in ((-1e-4, 0.5), (-3e-4, 0.4), (-1e-5, 0.05)):
        q1, v1, s1 = L.stop_step(table, a, STICK_SLIP, hi + p0, v0, 0.0, u, Jx, b, tc, tc, 1e-3,
                                 DT)

        def rhs(t, y, on):
            f = -(k * (y[0] - hi) + c * y[1]) if on else 0.0
            return [y[1], (u + f - b * y[1] - tc) / Jx]

        def touch(t, y, on):
            return y[0] - hi
        touch.terminal, touch.direction = True, 1
        free = solve_ivp(rhs, (0.0, DT), [hi + p0, v0], args=(False,), events=touch,
                         method="DOP853", rtol=1e-13, atol=1e-15)
        assert free.status == 1
        ref = solve_ivp(rhs, (free.t[-1], DT), free.y[:, -1], args=(True,), method="DOP853",
                        rtol=1e-13, atol=1e-15).y[:, -1]
        assert s1 == 1.0
        assert abs(q1 - ref[0]) <= 1e-9
        assert abs(v1 - ref[1]) <= 1e-6


def test_off_the_stops_the_axis_is_the_free_axis_bit_for_bit():
    """Stops never reached: the trajectory is the one without [antenna.limits], bit for bit."""
    far = {n: {"stop_deg": [-170.0, 170.0]} for n in ("azimuth", "cross_level", "elevation")}
    free = simulate(_open_loop(None, amp=(0.5, 0.4, 0.3)), None)
    stopped = simulate(_open_loop(far, amp=(0.5, 0.4, 0.3)), None)
    assert np.ptp(free.q, axis=0).min() > 0.02  # the axes do move
    assert np.array_equal(free.q, stopped.q) and np.array_equal(free.qd, stopped.qd)
    assert np.all(stopped.signals["stop_torque"] == 0.0)


def test_a_stop_too_stiff_for_the_plant_step_warns():
    from workbench.errors import StabilityWarning
    from workbench.models.antenna import build_plant

    stiff = {"elevation": {"stop_deg": [5.0, 90.0], "stop_stiffness_nm_rad": 1e7,
                           "stop_damping_ratio": 0.5}}
    with pytest.warns(StabilityWarning, match="elevation end stop"):
        build_plant(_open_loop(stiff).config)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        build_plant(_open_loop(STOPS).config)


# ------------------------------------------------------------------------------- rate, acceleration
def _trapezoid_time(d, v, a):
    """The time of a rest-to-rest move over ``d`` at most ``v`` fast and ``a`` hard."""
    d = abs(d)
    return d / v + v / a if d >= v * v / a else 2.0 * math.sqrt(d / a)


def _station(limits, *, slew=90.0, duration=8.0):
    sc = load_scenario("scenarios/static_station.toml")
    data = sc.resolved()
    data["duration_s"] = duration
    data["antenna"]["initial_deg"] = [0.0, 0.0, 10.0]
    data["antenna"]["limits"] = limits
    data["tracking"]["slew_rate_deg_s"] = slew
    return scenario_from_dict(data, "static_station")


def test_the_acquisition_slew_takes_the_trapezoid_time():
    """From the stow pose to a fixed target, each axis's reference arrives at the closed-form
    time of its rate and acceleration limits (azimuth: a trapezoid, 40 °/s and 100 °/s²;
    elevation: a triangle, 60 °/s and 50 °/s²) within 3 ms (three tracker periods), its rate and
    acceleration never above the limits; the true axes follow (within 0.2° 0.5 s later, their
    peak rates within 5 % of the limits)."""
    lim = {"azimuth": {"rate_limit_deg_s": 40.0, "accel_limit_deg_s2": 100.0},
           "elevation": {"rate_limit_deg_s": 60.0, "accel_limit_deg_s2": 50.0,
                         "stop_deg": [5.0, 90.0]}}
    res = simulate(_station(lim), None)
    cols = res.columns["tracker"]
    tr = res.signals["tracker"]
    t = res.t
    for a, name, v, acc in ((0, "azimuth", 40.0, 100.0), (2, "elevation", 60.0, 50.0)):
        target = tr[:, cols.index(f"target_{name}")]
        assert np.ptp(target) == 0.0  # a fixed target (installed attitude, fixed geometry)
        d = wrap(target[0] - res.q_ref[0, a])
        expected = _trapezoid_time(math.degrees(d), v, acc)
        on = np.abs(wrap(target - res.q_ref[:, a])) < 1e-9
        arrive = t[np.flatnonzero(on)[0]]
        assert on[np.flatnonzero(on)[0]:].all()  # it stays there
        assert abs(arrive - expected) <= 3e-3, (name, arrive, expected)
        rate = tr[:, cols.index(f"rate_{name}")]
        assert np.max(np.abs(rate)) <= math.radians(v) * (1 + 1e-12)
        assert np.max(np.abs(np.diff(rate))) / DT <= math.radians(acc) * (1 + 1e-9)
        if d * d / math.radians(acc) > math.radians(v):  # the trapezoid reaches its rate
            assert np.max(np.abs(rate)) == pytest.approx(math.radians(v), rel=1e-12)
        late = t >= arrive + 0.5
        assert np.max(np.abs(wrap(res.q[late, a] - target[late]))) <= math.radians(0.2), name
        assert np.max(np.abs(res.qd[:, a])) <= 1.05 * math.radians(v), name


def test_the_cascade_rate_reference_is_bounded_by_the_axis_rate_limit():
    """The cascade's ω_ref is clipped at the axis's rate_limit_deg_s (and at its own key's)."""
    from controllers.cascade import CascadeConfig, cascade_law
    from workbench.models.antenna import build_plant

    sc = _station({"azimuth": {"rate_limit_deg_s": 40.0}})
    plant = build_plant(sc.config)
    law = cascade_law(CascadeConfig(rate_limit_deg_s=50.0), plant.params, DT, 1, 1, "none",
                      None, [40.0, None, 70.0])
    assert law.rate_limit == pytest.approx(np.radians([40.0, 50.0, 50.0]))
    law = cascade_law(CascadeConfig(), plant.params, DT, 1, 1, "none")
    assert np.all(np.isinf(law.rate_limit))


# --------------------------------------------------------------------------------------- cable wrap
@pytest.fixture(scope="module")
def circling():
    sc = load_scenario("scenarios/cable_wrap.toml", ["duration_s=45"])
    return sc, simulate(sc, None)


def test_a_circling_vehicle_unwinds_the_cable_wrap_muted(circling):
    """The vehicle turns at 12 °/s for 45 s: two unwinds. The true azimuth never leaves the wrap
    (±270°, plus the tracking error); each unwind is decided as the reference reaches 270°; the
    terminal is muted on every sample of an unwind, from at most one monitor period (5 ms) after
    the decision; 47 CFR 25.222 holds; the KPIs count the unwinds and the muted time."""
    sc, res = circling
    t = res.t
    cols = res.columns["tracker"]
    active = res.signals["tracker"][:, cols.index("unwind_active")] >= 1.0
    starts = np.flatnonzero(active & ~np.concatenate([[False], active[:-1]]))
    assert starts.size == 2
    assert res.kpis["unwind_count"] == 2
    az = np.degrees(res.q[:, 0])
    assert np.max(np.abs(az)) <= 270.5
    for j in starts:
        assert 269.0 <= abs(math.degrees(res.q_ref[j - 1, 0])) <= 270.0
        # the reference goes the long way round (back through 360°, less the target's own
        # motion meanwhile) against its way before, and ends on the target, within the wrap
        end = j + int(np.argmin(active[j:]))
        turn = math.degrees(res.q_ref[end, 0] - res.q_ref[j - 1, 0])
        before = res.q_ref[j - 1, 0] - res.q_ref[j - 1001, 0]
        assert 180.0 < abs(turn) < 360.0 and turn * before < 0.0
        target = res.signals["tracker"][end, cols.index("target_azimuth")]
        assert abs(wrap(target - res.q_ref[end, 0])) <= math.radians(0.06)
        assert abs(math.degrees(res.q_ref[end, 0])) < 270.0 - 90.0
        assert np.all(res.transmit[j + 5:end] == 0)  # muted from its next decision on
    assert res.kpis["cfr25222_pass"] is True
    assert res.kpis["cfr25222_violations"] == 0
    # the unwind KPIs against a plain count of the logged samples
    assert res.kpis["unwind_time_s"] == pytest.approx(np.count_nonzero(active) * 1e-3, abs=1e-9)
    muted = 0
    for j in starts:
        end = j + int(np.argmin(active[j:]))
        back = end + int(np.argmax(res.transmit[end:] > 0))
        muted += np.count_nonzero(res.transmit[j:back] == 0)
    assert res.kpis["unwind_muted_s"] == pytest.approx(muted * 1e-3, abs=1e-9)
    assert res.kpis["unwind_muted_s"] >= res.kpis["unwind_time_s"]
    # between the unwinds the terminal tracks (and transmits)
    tracking = (~active) & (t > 6.0) & (res.transmit == 1)
    assert np.degrees(np.max(res.pointing_error[tracking])) < 0.2


def test_no_terminal_stage_reads_the_truth(circling):
    """The unwind is the terminal's decision: no stage but the sensors reads a truth signal."""
    from workbench.sim.build import build_stages

    sc, _ = circling
    _, _, _, stages = build_stages(sc)
    for st in stages:
        if st.kind == "sensor":
            continue
        for sig in st.inputs.values():
            assert sig.slot.name not in B.TRUTH, (st.where, sig.slot.name)
    monitor = next(st for st in stages if st.kind == "monitor")
    assert monitor.inputs["unwind"].slot.name == "tracker"


# ----------------------------------------------------------------------------------- configuration
@pytest.mark.parametrize(("limits", "message"), [
    ({"elevation": {"stop_degs": [5.0, 90.0]}},
     "antenna.limits.elevation.stop_degs: unknown key"),
    ({"elevation": {"stop_deg": [90.0, 5.0]}}, "stop_deg: the upper stop"),
    ({"azimuth": {"cable_wrap_deg": 90.0}}, "antenna.limits.azimuth.cable_wrap_deg"),
    ({"elevation": {"cable_wrap_deg": 270.0}}, "antenna.limits.elevation.cable_wrap_deg"),
    ({"cross_level": {"rate_limit_deg_s": 0.0}}, "antenna.limits.cross_level.rate_limit_deg_s"),
    ({"azimuth": {"accel_limit_deg_s2": -5.0}}, "antenna.limits.azimuth.accel_limit_deg_s2"),
    ({"elevation": {"stop_deg": [15.0, 90.0]}}, "the start pose initial_deg (10) is outside"),
    ({"elevation": {"stop_deg": [5.0, 90.0], "stop_damping_ratio": True}}, "a boolean"),
    ({"pan": {}}, "antenna.limits.pan: unknown key"),
])
def test_bad_limits_are_one_line_naming_the_key(limits, message):
    with pytest.raises(ConfigError) as err:
        _open_loop(limits)
    text = str(err.value)
    assert message in text, text
    assert "\n" not in text.strip(), text


def test_stops_with_a_transmission_are_refused():
    with pytest.raises(ConfigError, match="limits.elevation.stop_deg: end stops with"):
        scenario_from_dict({"antenna": {"initial_deg": [0.0, 0.0, 10.0],
                                        "limits": {"elevation": {"stop_deg": [5.0, 90.0]}},
                                        "transmission": {"stiffness_nm_rad": [1e4] * 3,
                                                         "motor_side_inertia_kg_m2": [0.04] * 3}}})


def test_a_bad_limit_on_the_command_line_exits_2():
    out = subprocess.run([sys.executable, "-m", "workbench", "run", "scenarios/cable_wrap.toml",
                          "--no-log", "--set", "antenna.limits.azimuth.cable_wrap_deg=120"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    lines = [x for x in out.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "antenna.limits.azimuth.cable_wrap_deg" in lines[0], out.stderr


def test_limits_are_off_by_default():
    """The paper's case and the shipped scenarios but cable_wrap have no limits: no stops in the
    plant, the tracker's reference unbounded in acceleration."""
    from workbench.models.antenna import build_plant

    for name in ("paper_validation", "ship_tracking", "static_station"):
        sc = load_scenario(f"scenarios/{name}.toml")
        assert sc.config.antenna.limits is None
        assert not build_plant(sc.config).has_stops
    assert "unwind_count" not in simulate(load_scenario("scenarios/static_station.toml",
                                                        ["duration_s=1"]), None).kpis
