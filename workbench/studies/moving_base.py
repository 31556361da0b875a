"""Moving-base validation: the scenario's 3×SISO plant against the MuJoCo chain on the moving base.

1. The scenario runs in closed loop (its SISO plant, its sensors, estimators and controller); the
   torque the plant received at every step is kept.
2. That torque drives, open loop and from the same initial state, (a) the SISO plant again (the
   loop's own plant step, :func:`~workbench.models.plant.moving_base.simulate_siso`; it
   reproduces the closed loop's angles, which is checked and reported) and (b) the multibody
   chain of :mod:`workbench.models.plant.moving_base` on the scenario's vehicle motion, in
   several configurations: the *SISO-equivalent* one (every dropped term off), each dropped term
   switched on alone, and the full model.
3. Joint angles and the boresight (world, through the same DH kinematics and vehicle attitude)
   are compared: the headline is SISO − full multibody. The error budget switches the dropped
   terms on one after the other in :data:`ORDER`, each on top of the ones before, so the steps
   add up to the full model: a term's contribution is the pointing change its step makes, the
   dominant term the largest (RMS). SISO − SISO-equivalent is the floor: the harness and the SISO
   step's own discretisation.

Why the closed loop's torque: the pose, the rates and the accelerations are those of the antenna
tracking in that seaway. Open loop, small differences grow (nothing corrects them): over a whole
minute a torque difference of a few 0.01 N·m turns into tens of degrees, which says nothing about
the terms any more. So the multibody models restart from the closed loop's state every
``horizon`` seconds (default :data:`HORIZON_S`): the figures are open-loop prediction errors over
that horizon, the disturbance the controller has to reject, not the closed loop's pointing error.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workbench.errors import WorkbenchError

ORDER = ("cross_axis", "gyroscopic", "anisotropy", "products", "imbalance")
"""The order the dropped terms are switched on in (each on top of the ones before): the coupling
channels first, then the bodies' properties, so that a property is measured through every channel
that carries it (products of inertia act through the cross-axis and velocity terms alone)."""

TORQUE_STRIDE = 10
"""Steps between the samples of the torque budget."""

HORIZON_S = 1.0
"""Default open-loop horizon [s] (see the module doc)."""

DEFAULT_SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "ship_tracking.toml"


@dataclass
class MovingBase:
    """One validation: time base, the angles of every model and the JSON-ready figures."""

    t: np.ndarray
    q: dict
    boresight: dict
    figures: dict = field(default_factory=dict)


def _shown(path: Path) -> str:
    """``path`` relative to the working directory where it lies below it."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def _angle_stats(a, b) -> dict:
    from workbench.models import kinematics as kin

    e = np.degrees(kin.pointing_error(a, b))
    return {"rms_deg": float(np.sqrt(np.mean(e**2))), "max_deg": float(np.max(e))}


def _about_boresight(qa, qb, dh, boresight) -> dict:
    """The dish's turn about its boresight between two joint histories (the polarisation angle
    a pointing comparison does not see): the rotation ``R_b^T·R_a`` (dish frame, the vehicle
    attitude cancels) as a rotation vector, projected on the boresight."""
    from scipy.spatial.transform import Rotation

    from workbench.models import kinematics as kin

    Ra, Rb = kin.fkine(qa, dh)[:, :3, :3], kin.fkine(qb, dh)[:, :3, :3]
    turn = np.degrees(np.abs(Rotation.from_matrix(np.swapaxes(Rb, -1, -2) @ Ra).as_rotvec()
                             @ boresight))
    return {"rms_deg": float(np.sqrt(np.mean(turn**2))), "max_deg": float(np.max(turn))}


def closed_loop_torque(scenario):
    """Run ``scenario`` in closed loop, recording every plant step; returns the result."""
    from workbench.sim import simulate

    cfg = scenario.config
    sc = scenario.with_overrides([f"log.rate_hz={float(cfg.rates.plant_hz)!r}"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the scenario's own warnings belong to `workbench run`
        return simulate(sc, None, keep=True)


def run(scenario_path=None, duration: float | None = None, horizon: float | None = HORIZON_S, *,
        sets=(), bodies=None) -> MovingBase:
    """The moving-base validation of a scenario (default ``scenarios/ship_tracking.toml``).

    Parameters
    ----------
    scenario_path : path-like, optional
        The scenario; its antenna, DH geometry, vehicle motion (seeded), rates and closed loop.
    duration : float, optional
        Simulated seconds (default the scenario's ``duration_s``).
    horizon : float or None
        Open-loop prediction horizon [s]: every ``horizon`` seconds the multibody models restart
        from the closed loop's state (``None``: one open-loop run over the whole duration).
    sets : iterable of str
        Scenario overrides (``key.path=value``, as ``--set``).
    bodies : workbench.models.plant.moving_base.Bodies, optional
        Measured bodies instead of the generic ones derived from the SISO inertias.
    """
    from workbench.models import kinematics as kin, vehicle as veh
    from workbench.models.antenna import build_plant
    from workbench.models.plant import moving_base as mb
    from workbench.models.plant.siso import P_J
    from workbench.scenario import load_scenario
    from workbench.sim.build import rng_for

    wall0 = time.perf_counter()
    path = Path(DEFAULT_SCENARIO if scenario_path is None else scenario_path)
    overrides = list(sets) + ([] if duration is None else [f"duration_s={float(duration)!r}"])
    if duration is not None and not (np.isfinite(duration) and duration > 0):
        raise WorkbenchError(f"--duration: must be a positive number of seconds, got {duration}")
    if horizon is not None and not (np.isfinite(horizon) and horizon > 0):
        raise WorkbenchError(f"--horizon: must be a positive number of seconds, got {horizon}")
    sc = load_scenario(path, overrides)
    cfg = sc.config
    plant = build_plant(cfg)
    if plant.has_drive:
        raise WorkbenchError(f"{path}: antenna.drive: the moving-base validation compares rigid "
                             f"axes driven by their torque; remove [antenna.drive] (--set "
                             f"-antenna.drive)")
    dt = 1.0 / cfg.rates.plant_hz
    loop = closed_loop_torque(sc)
    steps = loop.tau.shape[0]  # row k: the state at t_k and the torque over step k
    if steps < 10:
        raise WorkbenchError(f"{path}: duration_s: the run has {steps} steps, need at least 10")
    tau = loop.tau[:steps]
    q0, qd0 = loop.q[0], loop.qd[0]
    motion = veh.build(cfg.vehicle, rng_for(cfg.seed, "vehicle"), base_dir=sc.base_dir)
    base = mb.BaseMotion.from_vehicle(motion, steps, dt)
    t = np.arange(steps + 1) * dt
    rpy = base.rpy[::2]

    q = {"siso": mb.simulate_siso(plant, base, tau, q0, qd0)[0]}
    replay = float(np.max(np.abs(q["siso"][:steps] - loop.q)))
    generic = bodies is None
    if generic:
        bodies = mb.bodies_from_siso(plant.params[:, P_J], plant.dh, plant.imbalance[:, 0],
                                     plant.imbalance[:, 1:])
    # With an imbalance in the scenario the SISO plant models it: it is then no dropped term.
    terms = [n for n in ORDER if not (n == "imbalance" and plant.has_imbalance)]
    on = {"imbalance": plant.has_imbalance}
    configs = {"siso_equivalent": mb.Terms(**on)}
    for n in terms:  # cumulative: each term on top of the ones before it
        on[n] = True
        configs[n] = mb.Terms(**on)
    every = steps if horizon is None else max(1, int(round(horizon / dt)))
    resync = (every, loop.q, loop.qd)
    # the torque each configuration needs along the closed loop's own trajectory (q̈ by central
    # differences), sampled every TORQUE_STRIDE steps
    ks = np.arange(1, steps - 1, TORQUE_STRIDE)
    qdd = (loop.qd[ks + 1] - loop.qd[ks - 1]) / (2.0 * dt)
    torque = {}
    for name, tm in configs.items():
        model = mb.MovingBaseModel(plant.dh, bodies, tm, plant.mount)
        q[name] = mb.simulate_multibody(model, base, tau, plant.params, plant.law, q0, qd0,
                                        resync=resync)[0]
        torque[name] = np.array([model.torque(base.qpos[2 * k], base.qvel[2 * k],
                                              base.qacc[2 * k], loop.q[k], loop.qd[k], a)
                                 for k, a in zip(ks, qdd, strict=True)])
    q["full"] = q[terms[-1]]
    bs = {name: kin.boresight(qq, rpy, plant.dh, plant.boresight) for name, qq in q.items()}

    ref = bs["siso_equivalent"]
    steps_before = ["siso_equivalent"] + terms[:-1]
    budget = {n: _angle_stats(bs[n], bs[prev]) for n, prev in zip(terms, steps_before, strict=True)}
    polarisation = {n: _about_boresight(q[n], q[prev], plant.dh, plant.boresight)
                    for n, prev in zip(terms, steps_before, strict=True)}
    torque_budget = {}
    for n, prev in zip(terms, steps_before, strict=True):
        d = torque[n] - torque[prev]
        torque_budget[n] = {"rms_nm": np.sqrt(np.mean(d**2, axis=0)).tolist(),
                            "max_nm": np.max(np.abs(d), axis=0).tolist()}
    dq = q["siso"] - q["full"]
    figures = {
        "scenario": _shown(path),
        "duration_s": steps * dt,
        "dt_s": dt,
        "steps": steps,
        "horizon_s": every * dt,
        "closed_loop_pointing_error_rms_deg": float(loop.kpis["pointing_error_rms_deg"]),
        "siso_replay_max_diff_rad": replay,
        "pointing_diff": _angle_stats(bs["siso"], bs["full"]),
        "joint_rms_diff_rad": np.sqrt(np.mean(dq**2, axis=0)).tolist(),
        "joint_max_diff_rad": np.max(np.abs(dq), axis=0).tolist(),
        "siso_equivalent_diff": _angle_stats(bs["siso"], ref),
        "full_vs_equivalent": _angle_stats(bs["full"], ref),
        "budget": budget,
        "dominant_term": max(budget, key=lambda n: budget[n]["rms_deg"]),
        "dominant_polarisation_term": max(polarisation, key=lambda n: polarisation[n]["rms_deg"]),
        "dominant_torque_term": max(torque_budget,
                                    key=lambda n: np.linalg.norm(torque_budget[n]["rms_nm"])),
        "polarisation_budget": polarisation,
        "polarisation_diff": _about_boresight(q["siso"], q["full"], plant.dh, plant.boresight),
        "torque_budget": torque_budget,
        "torque_rms_nm": np.sqrt(np.mean(tau**2, axis=0)).tolist(),
        "budget_order": terms,
        "generic_bodies": generic,
        "seconds": time.perf_counter() - wall0,
    }
    return MovingBase(t=t, q=q, boresight=bs, figures=figures)
