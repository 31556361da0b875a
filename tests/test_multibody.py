"""Mechanism and MuJoCo multibody reference, checked against independent references only.

References: the closed-form mass matrix and Coriolis terms of the Tab. 1 chain (derived by hand
below), closed-form solutions of ``J q̈ + b q̇ (+ T) = τ``, energy conservation, and a plain numpy
RK4 of the hand-derived equations of motion. Never the code's own output.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from workbench.errors import ParameterError
from workbench.models.plant.mechanism import Body, Mechanism, paper_tab1, siso_inertias
from workbench.models.plant.multibody import (
    NativeSimulator,
    build_model,
    karnopp_band,
    mass_matrix,
    mjcf,
    simulate_multibody,
    simulate_native,
)

DT = 1e-3


def tab1(**changes) -> Mechanism:
    return dataclasses.replace(paper_tab1(), **changes)


def with_body(mech: Mechanism, index: int, **changes) -> Mechanism:
    bodies = list(mech.bodies)
    bodies[index] = dataclasses.replace(bodies[index], **changes)
    return dataclasses.replace(mech, bodies=tuple(bodies))


# Hand derivation for Tab. 1 (all CoMs on the azimuth axis, inertias eye(3)): the elevation body's
# angular velocity is ω = q̇1·y + q̇2·R1·x + q̇3·R1·R2·z, and y·R1·R2·z = −sin q2, x ⟂ y, x ⟂ R2·z.
def M_closed(q):
    s2 = math.sin(q[1])
    return np.array([[3.0, 0.0, -s2], [0.0, 2.0, 0.0], [-s2, 0.0, 1.0]])


def bias_closed(q, v):
    # Christoffel terms of T = ½ q̇ᵀ M(q2) q̇ with ∂M13/∂q2 = −cos q2.
    c2 = math.cos(q[1])
    return np.array([-c2 * v[1] * v[2], c2 * v[0] * v[2], -c2 * v[0] * v[1]])


def sine_torque(steps, amplitude=11.0):
    t = np.arange(steps) * DT
    return np.repeat((amplitude * np.sin(0.4 * np.pi * t))[:, None], 3, axis=1)


# --------------------------------------------------------------------------- mechanism


def test_siso_inertias_of_tab1():
    np.testing.assert_allclose(siso_inertias(paper_tab1()), [3.0, 2.0, 1.0], rtol=0, atol=1e-15)


def test_siso_inertias_hand_computed_offsets():
    # Elevation CoM 0.1 m off its (z) axis, mass 2, inertia diag(0.1, 0.2, 0.3):
    #   J3 = 0.3 + 2·0.1²; cross-level (x axis through (0, 0.4, 0)): distance² of that CoM is
    #   0.0 (x offset is along the axis) → + I_xx = 0.1; azimuth (y axis): distance² = 0.1².
    mech = with_body(paper_tab1(), 2, mass=2.0, inertia=np.diag([0.1, 0.2, 0.3]),
                     com=(0.1, 0.0, 0.0))
    J = siso_inertias(mech)
    np.testing.assert_allclose(J, [1 + 1 + 0.2 + 2 * 0.01, 1 + 0.1, 0.3 + 2 * 0.01], atol=1e-14)


def test_siso_inertias_equal_mujoco_diagonal_at_home():
    np.testing.assert_allclose(siso_inertias(paper_tab1()),
                               np.diag(mass_matrix(build_model(paper_tab1()), np.zeros(3))),
                               rtol=0, atol=1e-12)
    # A general chain (offset CoMs and joints, full inertias, tilted axes): MuJoCo is independent.
    rng = np.random.default_rng(1)
    bodies = []
    for k, name in enumerate(("azimuth", "cross_level", "elevation")):
        R, _ = np.linalg.qr(rng.normal(size=(3, 3)))  # random principal axes
        inertia = R @ np.diag(rng.uniform(1.0, 2.0, 3)) @ R.T  # moments in [1, 2]: A + B > C
        bodies.append(Body(name, rng.uniform(0.5, 2.0), inertia,
                           rng.normal(scale=0.2, size=3), rng.normal(size=3),
                           rng.normal(scale=0.3, size=3) if k else np.zeros(3)))
    mech = Mechanism(tuple(bodies), (0, -9.81, 0), 0.2, 10.0)
    np.testing.assert_allclose(siso_inertias(mech),
                               np.diag(mass_matrix(build_model(mech), np.zeros(3))), rtol=1e-12)


def test_mechanism_is_immutable_and_hashable():
    a, b = paper_tab1(), paper_tab1()
    assert a == b and hash(a) == hash(b)
    assert a != tab1(coulomb=5.0)
    with pytest.raises(ValueError):
        a.bodies[0].inertia[0, 0] = 5.0
    np.testing.assert_allclose(Body("x", 1, np.eye(3), 0, (0, 2, 0), 0).joint_axis, [0, 1, 0])


@pytest.mark.parametrize("index, changes, field", [
    (1, dict(mass=-1.0), "mechanism.bodies[1].mass"),
    (0, dict(mass=float("nan")), "mechanism.bodies[0].mass"),
    (2, dict(inertia=[[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]), "mechanism.bodies[2].inertia"),
    (0, dict(inertia=np.diag([1.0, -1.0, 1.0])), "mechanism.bodies[0].inertia"),
    (1, dict(inertia=np.diag([1.0, 1.0, 3.0])), "mechanism.bodies[1].inertia"),
    (1, dict(inertia=np.eye(2)), "mechanism.bodies[1].inertia"),
    (2, dict(joint_axis=(0, 0, 0)), "mechanism.bodies[2].joint_axis"),
    (1, dict(joint_pos=(0, float("inf"), 0)), "mechanism.bodies[1].joint_pos"),
    (0, dict(com=(1, 2)), "mechanism.bodies[0].com"),
    (2, dict(name="azimuth"), "mechanism.bodies[2].name"),
])
def test_bad_body_parameters_name_the_field(index, changes, field):
    with pytest.raises(ParameterError, match=field.replace("[", r"\[").replace("]", r"\]")):
        with_body(paper_tab1(), index, **changes)


@pytest.mark.parametrize("changes, field", [
    (dict(damping=-0.1), "mechanism.damping"),
    (dict(coulomb=[10.0, float("nan"), 10.0]), "mechanism.coulomb"),
    (dict(coulomb=[1.0, 2.0]), "mechanism.coulomb"),
    (dict(gravity=(0, float("inf"), 0)), "mechanism.gravity"),
    (dict(bodies=paper_tab1().bodies[:2]), "mechanism.bodies"),
])
def test_bad_mechanism_parameters_name_the_field(changes, field):
    with pytest.raises(ParameterError, match=field):
        tab1(**changes)


def test_bad_simulation_arguments():
    mech, tau = paper_tab1(), np.zeros((10, 3))
    for kwargs, field in [(dict(friction="viscous"), "friction"), (dict(dt=0.0), "dt"),
                          (dict(friction="stribeck"), "T_static"),
                          (dict(friction="stick-slip", T_static=5.0), "T_static")]:
        with pytest.raises(ParameterError, match=field):
            simulate_multibody(mech, tau, **kwargs)
    with pytest.raises(ParameterError, match="tau"):
        simulate_multibody(mech, np.zeros((10, 2)))
    with pytest.raises(ParameterError, match="tau"):
        simulate_native(build_model(mech, native_friction=True), np.full((3, 3), np.nan))


# --------------------------------------------------------------------------- generated model


def test_mjcf_structure():
    root = ET.fromstring(mjcf(paper_tab1(), dt=2e-3, native_friction=True))
    option = root.find("option")
    assert option.get("integrator") == "RK4" and float(option.get("timestep")) == 2e-3
    assert option.find("flag").get("contact") == "disable"
    az = root.find("worldbody/body")
    cl = az.find("body")
    el = cl.find("body")
    assert [b.get("name") for b in (az, cl, el)] == ["azimuth", "cross_level", "elevation"]
    np.testing.assert_array_equal([float(x) for x in cl.get("pos").split()], [0, 0.4, 0])
    for body, axis in ((az, [0, 1, 0]), (cl, [1, 0, 0]), (el, [0, 0, 1])):
        joint = body.find("joint")
        np.testing.assert_array_equal([float(x) for x in joint.get("axis").split()], axis)
        assert (float(joint.get("damping")), float(joint.get("frictionloss"))) == (0.2, 10.0)
        assert float(joint.get("armature")) == 0.0 and body.find("geom") is None
    motors = root.findall("actuator/motor")
    assert [float(m.get("gear")) for m in motors] == [1.0] * 3
    assert all(m.get("ctrllimited") is None for m in motors)
    model = build_model(paper_tab1())
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert not np.any(model.dof_damping) and not np.any(model.dof_frictionloss)


def test_mass_matrix_matches_closed_form():
    model = build_model(paper_tab1())
    for q in np.random.default_rng(0).uniform(-np.pi, np.pi, size=(25, 3)):
        np.testing.assert_allclose(mass_matrix(model, q), M_closed(q), rtol=0, atol=1e-12)


def test_bias_forces_match_closed_form_and_gravity_vanishes():
    model = build_model(paper_tab1())
    data = mujoco.MjData(model)
    rng = np.random.default_rng(2)
    for _ in range(25):
        q, v = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3)
        data.qpos[:], data.qvel[:] = q, 0.0
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(data.qfrc_bias, 0.0, atol=1e-12)  # no gravity torque
        data.qvel[:] = v
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(data.qfrc_bias, bias_closed(q, v), atol=1e-12)
    # …and not because gravity is missing: move the elevation CoM 0.1 m along x (mass 2):
    # torque about z is r × F = 0.1·(−9.81·2), so the bias (= −generalised gravity) is +1.962.
    model = build_model(with_body(paper_tab1(), 2, mass=2.0, com=(0.1, 0, 0)))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qfrc_bias, [0.0, 0.0, 1.962], atol=1e-12)


# --------------------------------------------------------------------------- accuracy path


@pytest.mark.parametrize("axis, J", [(0, 3.0), (2, 1.0)])
def test_viscous_only_matches_closed_form(axis, J):
    mech, b, torque = tab1(coulomb=0.0), 0.2, 1.7
    steps = 2000
    tau = np.zeros((steps, 3))
    tau[:, axis] = torque  # q2 stays at 0, so the coupling term −sin q2 stays 0
    q, qd = simulate_multibody(mech, tau, friction="sign")
    t = np.arange(1, steps + 1) * DT  # row k is the state after step k
    decay = np.exp(-b * t / J)
    np.testing.assert_allclose(qd[:, axis], torque / b * (1 - decay), rtol=0, atol=1e-9)
    np.testing.assert_allclose(q[:, axis], torque / b * (t - J / b * (1 - decay)), atol=1e-9)
    others = [i for i in range(3) if i != axis]
    assert np.all(q[:, others] == 0.0) and np.all(qd[:, others] == 0.0)


def test_kinetic_energy_conserved_without_friction():
    mech = tab1(coulomb=0.0, damping=0.0)
    q0, qd0 = np.array([0.3, -0.8, 1.1]), np.array([0.7, -1.1, 1.3])
    q, qd = simulate_multibody(mech, np.zeros((2000, 3)), q0=q0, qd0=qd0)
    energy = np.array([0.5 * v @ M_closed(x) @ v for x, v in zip(q, qd, strict=True)])
    e0 = 0.5 * qd0 @ M_closed(q0) @ qd0
    assert np.abs(energy / e0 - 1).max() < 1e-9
    assert np.ptp(q[:, 1]) > 1.0  # the coupled motion was really exercised


def _rk4_closed_form(tau, q0, v0, b, T, width):
    """Plain numpy RK4 of the hand-derived EOM with viscous + tanh friction (the reference)."""
    def accel(q, v, u):
        return np.linalg.solve(M_closed(q), u - bias_closed(q, v) - b * v - T * np.tanh(v / width))
    q, v = np.array(q0, float), np.array(v0, float)
    out_q, out_v = np.empty_like(tau), np.empty_like(tau)
    for k, u in enumerate(tau):
        k1q, k1v = v, accel(q, v, u)
        k2q, k2v = v + 0.5 * DT * k1v, accel(q + 0.5 * DT * k1q, v + 0.5 * DT * k1v, u)
        k3q, k3v = v + 0.5 * DT * k2v, accel(q + 0.5 * DT * k2q, v + 0.5 * DT * k2v, u)
        k4q, k4v = v + DT * k3v, accel(q + DT * k3q, v + DT * k3v, u)
        q = q + DT / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + DT / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        out_q[k], out_v[k] = q, v
    return out_q, out_v


def test_coupled_dynamics_with_friction_match_hand_derived_model():
    # Smooth law (tanh wide enough for RK4 to resolve) so both integrations are comparable.
    mech = tab1(coulomb=2.0)
    tau = sine_torque(3000, amplitude=4.0) * [1.0, 1.3, -0.9]
    q0, v0 = [0.2, 0.9, -0.4], [0.5, 0.3, -0.7]
    q, qd = simulate_multibody(mech, tau, friction="tanh", width=0.3, q0=q0, qd0=v0)
    q_ref, qd_ref = _rk4_closed_form(tau, q0, v0, 0.2, 2.0, 0.3)
    np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(qd, qd_ref, rtol=0, atol=1e-10)


def test_stick_slip_stop_matches_closed_form():
    # Azimuth coasting from v0 against b and T: v(t) = (v0 + T/b)·e^{−bt/J} − T/b until it stops
    # at t* = (J/b)·ln(1 + b·v0/T), then it must stay stuck (no torque, no chatter).
    J, b, T, v0 = 3.0, 0.2, 10.0, 2.0
    t_stop = J / b * math.log(1 + b * v0 / T)
    q_stop = J / b * (v0 + T / b) * (1 - math.exp(-b * t_stop / J)) - T / b * t_stop
    q, qd = simulate_multibody(paper_tab1(), np.zeros((1500, 3)), friction="stick-slip",
                               qd0=(v0, 0, 0))
    t = np.arange(1, 1501) * DT
    moving = t < t_stop - 2 * DT
    v_ref = (v0 + T / b) * np.exp(-b * t / J) - T / b
    np.testing.assert_allclose(qd[moving, 0], v_ref[moving], atol=1e-9)
    after = t > t_stop + 0.05
    np.testing.assert_allclose(q[after, 0], q_stop, atol=1e-6)
    assert np.abs(qd[after, 0]).max() < 1e-12
    assert np.all(q[:, 1:] == 0.0)


def test_stiction_holds_below_static_level_and_breaks_above():
    mech = paper_tab1()
    tau = np.tile([6.0, -9.9, 9.5], (1000, 1))
    q, qd = simulate_multibody(mech, tau, friction="stick-slip")
    assert np.abs(q).max() < 1e-12 and np.abs(qd).max() < 1e-12
    tau = np.tile([10.5, 0.0, -11.5], (1000, 1))
    q, _ = simulate_multibody(mech, tau, friction="stribeck", T_static=11.0)
    assert q[-1, 0] == 0.0 and q[-1, 2] < -1e-3  # held below T_s, slides above it
    assert np.all(karnopp_band(mech, DT) > 1e-4)


def test_passive_callback_is_restored(monkeypatch):
    def sentinel(m, d):
        pass
    previous = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(sentinel)
    try:
        simulate_multibody(paper_tab1(), np.zeros((5, 3)), friction="stick-slip")
        assert mujoco.get_mjcb_passive() is sentinel

        def broken(m, d):
            raise RuntimeError("boom")
        monkeypatch.setattr(mujoco, "mj_step", broken)
        with pytest.raises(RuntimeError, match="boom"):
            simulate_multibody(paper_tab1(), np.zeros((5, 3)))
        assert mujoco.get_mjcb_passive() is sentinel
    finally:
        mujoco.set_mjcb_passive(previous)


# --------------------------------------------------------------------------- speed path


def test_native_viscous_only_matches_closed_form_and_accuracy_path():
    mech = tab1(coulomb=0.0)
    model = build_model(mech, native_friction=True)
    tau = np.zeros((2000, 3))
    tau[:, 0] = 1.7
    q, qd = simulate_native(model, tau)
    t = np.arange(1, 2001) * DT
    np.testing.assert_allclose(qd[:, 0], 1.7 / 0.2 * (1 - np.exp(-0.2 * t / 3.0)), atol=1e-9)
    # Coupled, Tab. 1 torques: MuJoCo's own damping = the callback's −b·q̇.
    tau = sine_torque(5000)
    q, qd = simulate_native(model, tau, q0=(0.1, 0.5, -0.2), qd0=(0.3, -0.2, 0.1))
    q_ref, qd_ref = simulate_multibody(mech, tau, friction="sign", q0=(0.1, 0.5, -0.2),
                                       qd0=(0.3, -0.2, 0.1))
    assert np.ptp(q[:, 1]) > 0.5
    np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-10)
    np.testing.assert_allclose(qd, qd_ref, rtol=0, atol=1e-10)


def test_native_frictionloss_holds_axes_below_coulomb_level():
    model = build_model(paper_tab1(), native_friction=True)
    tau = np.tile([6.0, -9.0, 9.5], (2000, 1))
    q, qd = simulate_native(model, tau)
    q_free, _ = simulate_native(build_model(tab1(coulomb=0.0), native_friction=True), tau)
    # frictionloss is a soft constraint: a held axis creeps (≈0.01 rad/s at 95 % of T with
    # MuJoCo's default solref/solimp), but it travels < 1 % of the frictionless distance.
    assert np.all(np.abs(q[-1]) < 0.01 * np.abs(q_free[-1]))
    assert np.abs(qd[-1]).max() < 0.02 and np.abs(q_free[-1]).min() > 1.0


def test_native_simulator_reuse_is_deterministic_and_row_convention():
    model = build_model(paper_tab1(), native_friction=True)
    sim = NativeSimulator(model)
    tau = sine_torque(500) * 2
    a = simulate_native(model, tau, qd0=0.5, simulator=sim)
    b = simulate_native(model, tau, qd0=0.5, simulator=sim)
    np.testing.assert_array_equal(a[0], b[0])
    # Row k is the state after step k: compare with a hand-written mj_step loop.
    data = mujoco.MjData(model)
    data.qvel[:] = 0.5
    for k in range(3):
        data.ctrl[:] = tau[k]
        mujoco.mj_step(model, data)
        np.testing.assert_allclose(a[0][k], data.qpos, atol=1e-9)
    with pytest.raises(ParameterError, match="simulator"):
        simulate_native(build_model(paper_tab1(), native_friction=True), tau, simulator=sim)
