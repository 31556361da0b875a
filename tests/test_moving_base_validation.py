"""Moving-base validation (workbench.models.plant.moving_base, workbench.studies.moving_base,
``workbench validate --moving-base``) against independent references: the DH kinematics, a
numpy composite inertia, today's fixed-base MuJoCo reference (another MJCF of the chain), the
closed form ``J·(q̈ + α_z) = τ`` of a rigid yaw, and a tight ``solve_ivp`` of the SISO model's
continuous-time equation."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from workbench.commands.main import main
from workbench.models import kinematics as kin, vehicle as veh
from workbench.models.antenna import build_plant
from workbench.models.plant import moving_base as mb, multibody
from workbench.models.plant.mechanism import Body, Mechanism
from workbench.models.plant.siso import P_J
from workbench.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SHIP = ROOT / "scenarios" / "ship_tracking.toml"
DT = 1e-3


def _plant(*sets):
    return build_plant(load_scenario(SHIP, list(sets)).config)


def _base(profile: dict, steps: int, dt: float = DT) -> mb.BaseMotion:
    return mb.BaseMotion.from_vehicle(veh.build(profile, np.random.default_rng(3)), steps, dt)


def _bodies(plant):
    return mb.bodies_from_siso(plant.params[:, P_J], plant.dh, plant.imbalance[:, 0],
                               plant.imbalance[:, 1:])


def test_mujoco_chain_is_the_dh_chain_and_its_isotropic_form_the_siso_axes():
    """Dish orientation = T_w·T_A (DH); the isotropic chain's M_ii = J_i at every pose and its
    base reaction = J_i·(z_i·α) with z_i the DH joint axes."""
    plant = _plant()
    rng = np.random.default_rng(0)
    J = plant.params[:, P_J]
    for terms in (mb.Terms(), mb.Terms.all()):
        model = mb.MovingBaseModel(plant.dh, _bodies(plant), terms, mount=(0.3, -0.2, 1.5))
        for _ in range(5):
            q, rpy = rng.uniform(-3, 3, 3), rng.uniform(-0.6, 0.6, 3)
            qpos_b = np.r_[rng.normal(size=3), mb.rpy_quat(rpy)]
            R = model.dish_rotation(qpos_b, q)
            assert np.abs(R - kin.total_transform(q, rpy, plant.dh)[:3, :3]).max() < 1e-13
            M, _, _, _ = model.evaluate(qpos_b, np.zeros(6), q, np.zeros(3))
            z = kin.joint_frames(q, plant.dh)[:3, :3, 2]  # z of frames 0, 1, 2: the joint axes
            assert np.abs(model.joint_axes() - z).max() < 1e-13
            if terms == mb.Terms():
                alpha = rng.normal(size=3)
                assert np.abs(np.diag(M)[6:] - J).max() < 1e-12
                assert np.abs(M[6:, 3:6] @ alpha - J * (z @ alpha)).max() < 1e-12


def _as_mechanism(plant, bodies, terms) -> Mechanism:
    """The moving-base chain at q = 0 in the fixed-base reference's own description (bodies
    aligned with the world at home, tensors and axes in world axes), built from the DH frames."""
    frames = kin.joint_frames(np.zeros(3), plant.dh)
    I = bodies.inertia(terms)
    out, prev = [], np.zeros(3)
    for k, name in enumerate(mb.NAMES):
        R_link, origin = frames[k + 1][:3, :3], frames[k][:3, 3]
        com = frames[k + 1][:3, 3] + R_link @ (bodies.com[k] if terms.imbalance else 0.0)
        out.append(Body(name, bodies.mass[k], R_link @ I[k] @ R_link.T, com - origin,
                        frames[k][:3, 2], origin - prev))
        prev = origin
    p = plant.params
    return Mechanism(tuple(out), gravity=(0.0, 0.0, -9.80665 if terms.imbalance else 0.0),
                     damping=p[:, 1], coulomb=p[:, 2])


@pytest.mark.parametrize("friction", ["sign", "stick-slip"])
def test_on_a_motionless_base_the_full_model_is_the_fixed_base_reference(friction):
    """Static vehicle, every term on (gravity on an off-axis imbalance too): the joints follow
    workbench.models.plant.multibody.simulate_multibody of the same chain at rest."""
    plant = _plant(f"antenna.friction={friction!r}", "antenna.body_mass_kg=[2.0, 3.0, 5.0]",
                   "antenna.body_com_m=[[0.01, 0.0, 0.0], [0.0, 0.02, 0.0], [0.0, 0.0, 0.03]]")
    bodies, terms = _bodies(plant), mb.Terms.all()
    steps = 1500
    t = np.arange(steps) * DT
    tau = np.stack([0.6 * np.sin(3 * t), 1.2 * np.cos(2 * t), 1.5 + 0.5 * np.sin(5 * t)], 1)
    base = _base({"profile": "static"}, steps)
    q0 = np.array([0.1, -0.2, 0.4])
    model = mb.MovingBaseModel(plant.dh, bodies, terms)
    q, qd = mb.simulate_multibody(model, base, tau, plant.params, plant.law, q0, np.zeros(3))
    # the static vehicle's yaw is π/2 (heading 0 = North): turn the reference's world with it
    yaw = base.rpy[0, 2]
    mech = _as_mechanism(plant, bodies, terms)
    Rz = kin.rpy_matrix(np.array([0.0, 0.0, yaw]))
    mech = Mechanism(mech.bodies, gravity=Rz.T @ mech.gravity, damping=mech.damping,
                     coulomb=mech.coulomb)
    q_ref, qd_ref = multibody.simulate_multibody(mech, tau, DT, friction=friction, q0=q0)
    assert np.abs(q[1:] - q_ref).max() < 1e-9
    assert np.abs(qd[1:] - qd_ref).max() < 1e-7
    assert np.abs(q[-1] - q0).max() > 0.05  # the axes did move


def test_a_rigid_yaw_follows_the_closed_form():
    """Cross-level and elevation held by their friction, pure base yaw: the whole antenna turns
    about the azimuth axis, J_zz·(q̈ + α_z) = τ, with J_zz the composite inertia about z (numpy,
    from the bodies and the DH frames): q = τt²/(2J_zz) − (ψ(t) − ψ(0) − ψ̇(0)·t)."""
    plant = _plant("antenna.coulomb_nm=[0.0, 500.0, 500.0]", "antenna.damping_nms=[0.0, 0.0, 0.0]",
                   "antenna.torque_limit_nm=[1000.0, 1000.0, 1000.0]")
    bodies = _bodies(plant)
    steps, tau0 = 2000, 0.3
    profile = {"profile": "ship", "roll_amp_deg": 0.0, "pitch_amp_deg": 0.0, "yaw_amp_deg": 8.0,
               "yaw_period_s": 3.0, "heave_amp_m": 0.0}
    base = _base(profile, steps)
    tau = np.tile([tau0, 0.0, 0.0], (steps, 1))
    q0 = np.array([0.0, 0.4, 1.0])
    frames = kin.joint_frames(q0, plant.dh)
    I = bodies.inertia(mb.Terms.all())
    J_zz = sum(frames[k + 1][:3, :3] @ I[k] @ frames[k + 1][:3, :3].T for k in range(3))[2, 2]
    t = np.arange(steps + 1) * DT
    yaw, rate = base.rpy[::2, 2], veh.build(profile, np.random.default_rng(3)).sample(t).rpy_rate
    closed = tau0 * t**2 / (2 * J_zz) - (yaw - yaw[0] - rate[0, 2] * t)
    terms = mb.Terms(True, True, True, True, False)  # (imbalance: none configured)
    model = mb.MovingBaseModel(plant.dh, bodies, terms)
    q, _ = mb.simulate_multibody(model, base, tau, plant.params, plant.law, q0, np.zeros(3))
    assert abs(J_zz - plant.params[0, P_J]) > 0.01  # the full bodies differ from the SISO J
    assert np.abs(q[:, 0] - closed).max() < 1e-10
    assert np.abs(q[:, 1:] - q0[1:]).max() < 1e-12
    assert np.abs(closed).max() > 0.1
    # the SISO plant (J = J_0) on the same base: the same closed form with its own inertia, but
    # the step's mean acceleration held over the step: each step's angle is off by at most
    # dt³·max|α̇|/12, so the run by t·dt²·max|α̇|/12
    qs, _ = mb.simulate_siso(plant, base, tau, q0, np.zeros(3))
    siso = tau0 * t**2 / (2 * plant.params[0, P_J]) - (yaw - yaw[0] - rate[0, 2] * t)
    jerk = math.radians(8.0) * (2 * math.pi / 3.0) ** 3
    assert np.abs(qs[:, 0] - siso).max() < t[-1] * DT**2 * jerk / 12


def _siso_ode(plant, motion, tau):
    """The SISO model's continuous-time equation J_i(q̈_i + z_i(q)·α(t)) = τ_i − b_i q̇_i
    (no Coulomb friction), z from the DH kinematics, α from the vehicle profile."""
    p = plant.params
    J, b = p[:, P_J], p[:, 1]

    def rhs(t, x):
        alpha = motion.sample(np.array([t])).alpha_body[0]
        z = kin.joint_frames(x[:3], plant.dh)[:3, :3, 2]
        return np.r_[x[3:], (tau - b * x[3:]) / J - z @ alpha]
    return rhs


def test_the_siso_equivalent_chain_is_the_siso_equation_and_the_loop_step_converges_to_it():
    plant = _plant("antenna.coulomb_nm=[0.0, 0.0, 0.0]", "antenna.friction='sign'")
    profile = {"profile": "ship"}
    motion = veh.build(profile, np.random.default_rng(3))
    steps, tau0 = 2000, np.array([0.3, -0.2, 0.1])
    base = _base(profile, steps)
    x0 = np.array([0.2, 0.1, 0.6, 0.0, 0.0, 0.0])
    model = mb.MovingBaseModel(plant.dh, _bodies(plant), mb.Terms())
    q, _ = mb.simulate_multibody(model, base, np.tile(tau0, (steps, 1)), plant.params,
                                 plant.law, x0[:3], x0[3:])
    t = np.arange(steps + 1) * DT
    ref = solve_ivp(_siso_ode(plant, motion, tau0), (0, t[-1]), x0, t_eval=t, rtol=1e-12,
                    atol=1e-13, method="DOP853").y[:3].T
    assert np.abs(q - ref).max() < 1e-9
    assert np.abs(ref - x0[:3]).max() > 0.05
    # the loop's step holds the coupling at the step's start pose: first order in dt
    errors = []
    for dt in (DT, DT / 2):
        n = int(round(t[-1] / dt))
        qs, _ = mb.simulate_siso(plant, _base(profile, n, dt), np.tile(tau0, (n, 1)), x0[:3],
                                 x0[3:])
        errors.append(np.abs(qs[-1] - ref[-1]).max())
    assert 1.8 < errors[0] / errors[1] < 2.2
    assert errors[0] < 1e-3


@pytest.fixture(scope="module")
def short_ship():
    from workbench.studies import moving_base as mbv

    return mbv.run(SHIP, duration=4.0, horizon=1.0).figures


def test_the_budget_of_a_ship_run_explains_the_full_model(short_ship):
    fig = short_ship
    assert fig["siso_replay_max_diff_rad"] < 1e-12  # the replay is the closed loop's plant
    assert set(fig["budget"]) == {"cross_axis", "gyroscopic", "anisotropy", "products",
                                  "imbalance"}
    rms = {n: b["rms_deg"] for n, b in fig["budget"].items()}
    assert all(v >= 0.0 for v in rms.values())
    assert fig["budget"]["imbalance"]["max_deg"] < 1e-9  # ship_tracking is balanced
    # telescoping: the full model's deviation is at most the sum of the steps (triangle), and
    # the harness floor (SISO vs its multibody equivalent) is small against it
    full = fig["full_vs_equivalent"]["rms_deg"]
    assert full <= sum(rms.values()) * (1 + 1e-9)
    assert fig["siso_equivalent_diff"]["rms_deg"] < 0.05 * full
    assert abs(fig["pointing_diff"]["rms_deg"] - full) <= fig["siso_equivalent_diff"]["rms_deg"]
    assert fig["dominant_term"] == max(rms, key=rms.get)
    assert fig["steps"] == 4000 and fig["horizon_s"] == 1.0
    assert set(fig["torque_budget"]) == set(fig["budget"]) == set(fig["polarisation_budget"])
    assert fig["dominant_torque_term"] in fig["budget"]
    assert max(fig["torque_budget"]["imbalance"]["max_nm"]) < 1e-9


def test_cli_json(capsys):
    assert main(["validate", "--moving-base", str(SHIP), "--duration", "1", "--horizon", "0.5",
                 "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    assert fig["horizon_s"] == 0.5 and fig["duration_s"] == 1.0
    assert fig["dominant_term"] in fig["budget"]
    assert {"pointing_diff", "joint_rms_diff_rad", "siso_equivalent_diff", "seconds",
            "polarisation_diff", "torque_budget", "dominant_polarisation_term"} <= set(fig)


@pytest.mark.parametrize("argv, needle", [
    (["validate", "--moving-base", "no/such.toml"], "no/such.toml"),
    (["validate", "--moving-base", "--friction", "sign"], "--friction"),
    (["validate", "--horizon", "1"], "--horizon"),
    (["validate", "--moving-base", "--whole-run", "--horizon", "1"], "--horizon"),
    (["validate", "--moving-base", "--horizon", "-1"], "--horizon"),
    (["validate", "--moving-base", "--set", "antenna.inertia_kg_m2=[0.2, 0.45, 0.25]",
      "--duration", "0.1"], "antenna.inertia_kg_m2"),
    (["validate", "--moving-base", "--bogus"], "--bogus"),
])
def test_cli_errors_are_one_line(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and needle in err and "\n" not in err


def test_generic_bodies_are_rigid_bodies():
    """Every configuration's tensors are physical (MuJoCo and the mechanism check accept them),
    and the products are what the principal-axis tilt gives."""
    plant = _plant()
    bodies = _bodies(plant)
    for terms in (mb.Terms(), mb.Terms.all(), mb.Terms(products=True)):
        for I in bodies.inertia(terms):
            w = np.linalg.eigvalsh(I)
            assert w[0] > 0 and w[0] + w[1] >= w[2]
    tilt = math.radians(mb.TILT_DEG)
    j2 = plant.params[2, P_J]
    p = np.abs(bodies.products[2]).max()  # reflector: (1.6 − 1)·j·sin·cos between u and w
    assert p == pytest.approx(0.6 * j2 * math.sin(tilt) * math.cos(tilt), rel=1e-12)


def test_the_imbalance_of_the_chain_is_the_siso_imbalance_torque_on_a_moving_base():
    """At rest on the joints, under the ship's motion with a lever arm: the multibody model's
    extra holding torque for off-axis masses (with gravity) is minus the SISO model's imbalance
    torque (workbench.models.plant.imbalance, itself checked against MuJoCo at rest)."""
    from workbench.models.plant.imbalance import imbalance_torques

    plant = _plant("antenna.body_mass_kg=[4.0, 6.0, 20.0]", "antenna.mount_position_m=[1.0, -2.0, 8.0]",
                   "antenna.body_com_m=[[0.01, 0.02, 0.0], [0.0, 0.02, -0.01], [0.003, 0.0, 0.05]]")
    bodies = _bodies(plant)
    base = _base({"profile": "ship", "speed_m_s": 7.0}, 400)
    on, off = (mb.MovingBaseModel(plant.dh, bodies, mb.Terms(imbalance=i), plant.mount)
               for i in (True, False))
    rng = np.random.default_rng(5)
    for i in rng.integers(0, 800, 6):
        q = rng.uniform(-2, 2, 3)
        h = [model.torque(base.qpos[i], base.qvel[i], base.qacc[i], q, np.zeros(3), np.zeros(3))
             for model in (on, off)]
        tau = imbalance_torques(plant.dh_array, q[0], q[1], q[2], base.rpy[i], base.qacc[i, :3],
                                base.qvel[i, 3:], base.qacc[i, 3:], plant.mount, plant.imbalance)
        assert np.abs(h[0] - h[1] + np.array(tau)).max() < 1e-12
        assert np.abs(tau).max() > 0.1


def test_the_full_chain_on_a_moving_base_obeys_euler_about_the_axes_point():
    """Newton–Euler in numpy, independent of MuJoCo: with balanced bodies every centre of mass
    sits on the point where the three axes meet, so joint i's torque is z_i · Σ_{k≥i} dH_k/dt,
    H_k = I_k ω_k the bodies' angular momenta (world; central differences along the multibody
    trajectory). This checks every velocity term (the base's rate included) and the inertia."""
    plant = _plant("antenna.coulomb_nm=[0.0, 0.0, 0.0]", "antenna.damping_nms=[0.0, 0.0, 0.0]",
                   "antenna.friction='sign'")
    bodies = _bodies(plant)
    terms = mb.Terms(True, True, True, True, False)
    profile = {"profile": "ship", "roll_period_s": 4.0}
    steps, tau0 = 1000, np.array([0.4, -0.3, 0.2])
    base = _base(profile, steps)
    model = mb.MovingBaseModel(plant.dh, bodies, terms)
    q, qd = mb.simulate_multibody(model, base, np.tile(tau0, (steps, 1)), plant.params,
                                  plant.law, np.array([0.3, 0.2, 0.7]), np.array([0.5, -0.4, 0.6]))
    s = veh.build(profile, np.random.default_rng(3)).sample(np.arange(steps + 1) * DT)
    Rw = kin.rpy_matrix(s.rpy)
    frames = kin.joint_frames(q, plant.dh)
    z = np.einsum("nab,nkb->nka", Rw, frames[:, :3, :3, 2])  # joint axes, world
    I = bodies.inertia(terms)
    H = np.zeros((steps + 1, 3, 3))
    omega = np.einsum("nab,nb->na", Rw, s.omega_body)
    for k in range(3):
        omega = omega + z[:, k] * qd[:, k:k + 1]
        R = Rw @ frames[:, k + 1, :3, :3]
        H[:, k] = np.einsum("nab,bc,ndc,nd->na", R, I[k], R, omega)
    dH = (H[2:] - H[:-2]) / (2 * DT)
    torque = np.stack([np.einsum("na,na->n", z[1:-1, i], dH[:, i:].sum(axis=1))
                       for i in range(3)], axis=1)
    assert np.abs(torque - tau0).max() < 1e-5
    assert np.abs(qd).max() > 0.5
    # the model's inverse dynamics at those states (q̈ by the same central differences)
    for n in (100, 500, 900):
        qdd = (qd[n + 1] - qd[n - 1]) / (2 * DT)
        tau = model.torque(base.qpos[2 * n], base.qvel[2 * n], base.qacc[2 * n], q[n], qd[n], qdd)
        assert np.abs(tau - torque[n - 1]).max() < 1e-5


def test_the_turn_about_the_boresight_is_the_polarisation_angle():
    """A pure turn of the dish about its boresight (from the DH chain: rotate the dish frame about
    its z and solve the joint angles that give it) shows in the polarisation figure, not in the
    pointing one."""
    from scipy.optimize import least_squares

    from workbench.studies.moving_base import _about_boresight

    dh = kin.DHParams.paper()
    q = np.array([[0.3, 0.2, 0.7]])
    R = kin.fkine(q[0], dh)[:3, :3]
    turn = math.radians(0.8)
    target = R @ kin.rpy_matrix(np.array([0.0, 0.0, turn]))  # about the dish z (boresight)
    sol = least_squares(lambda x: (kin.fkine(x, dh)[:3, :3] - target).ravel(), q[0], xtol=1e-15,
                        ftol=1e-15, gtol=1e-15)
    fig = _about_boresight(sol.x[None], q, dh, np.array([0.0, 0.0, 1.0]))
    assert fig["rms_deg"] == pytest.approx(0.8, rel=1e-6)
    b = kin.boresight(np.stack([q[0], sol.x]), np.zeros(3), dh)
    assert kin.pointing_error(b[0], b[1]) < 1e-7


def test_an_imbalanced_scenario_keeps_its_imbalance_in_the_siso_equivalent():
    """With an imbalance configured the SISO plant models it (point masses on a mast): it is no
    dropped term, and the SISO-equivalent chain (with its imbalanced twin) still agrees."""
    from workbench.studies import moving_base as mbv

    fig = mbv.run(SHIP, duration=2.0, sets=[
        "antenna.body_mass_kg=[5.0, 8.0, 20.0]", "antenna.mount_position_m=[0.0, 0.0, 10.0]",
        "antenna.body_com_m=[[0.0, 0.0, 0.0], [0.0, 0.002, 0.0], [0.0, 0.0, 0.003]]"]).figures
    assert "imbalance" not in fig["budget"]
    assert fig["siso_replay_max_diff_rad"] < 1e-12
    assert fig["siso_equivalent_diff"]["rms_deg"] < 0.05 * fig["full_vs_equivalent"]["rms_deg"]


def test_measured_tensors_split_into_the_isotropic_chain_anisotropy_and_products():
    plant = _plant()
    J = plant.params[:, P_J]
    rng = np.random.default_rng(8)
    A = rng.normal(size=(3, 3, 3)) * 0.02
    tensors = np.array([j * np.eye(3) + a @ a.T for j, a in zip((0.45, 0.2, 0.25), A, strict=True)])
    b = mb.bodies_from_tensors(J, plant.dh, tensors)
    assert np.abs(b.inertia(mb.Terms.all()) - tensors).max() < 1e-15
    assert np.abs(b.isotropic - np.array([0.45, 0.2, 0.25])[:, None, None] * np.eye(3)).max() < 1e-15
    # the own joint axis u = (0, sin α, cos α) carries no products with the other axes
    for k in range(3):
        u = np.array([0.0, math.sin(plant.dh.alpha[k]), math.cos(plant.dh.alpha[k])])
        assert abs(u @ b.products[k] @ u) < 1e-15
        assert abs(u @ b.anisotropy[k] @ u - (u @ tensors[k] @ u - b.isotropic[k, 0, 0])) < 1e-15
    generic = _bodies(plant)
    again = mb.bodies_from_tensors(J, plant.dh, generic.inertia(mb.Terms.all()))
    assert np.abs(again.products - generic.products).max() < 1e-15
