"""The closed loop written the usual way: a plain Python loop over python-control and filterpy
objects — the baseline the compiled runner is benchmarked against (``workbench bench``).

Per plant step, in Python: the vehicle motion (sampled in bulk beforehand, as the runner does),
the three axes' RK4 with Coulomb friction, the dish gyro / base gyro / encoder readings (joint
rates through :func:`workbench.models.kinematics.velocity`-equivalent numpy maths), one filterpy
``KalmanFilter`` per axis (``predict``/``update``), the tracker's inverse kinematics
(:func:`workbench.models.kinematics.ikine` on the INS attitude), the cascade controller as discrete
python-control ``StateSpace`` objects (a PI rate loop per axis, stepped with their matrices), and
the pointing error (:func:`workbench.models.kinematics.boresight`). It is the same signal flow as the
compiled loop, not a bit-identical copy: the benchmark compares the cost of the two ways.
"""

from __future__ import annotations

import math

import numpy as np


def run(scenario, seconds: float) -> float:
    """Simulate ``seconds`` of ``scenario`` the plain way; returns the RMS pointing error [deg]
    over the second half (a check that this loop tracks too)."""
    import control as ct

    from controllers.cascade import cascade_gains
    from controllers.common import axis_models
    from estimators.axis import design_kalman, reference_filter
    from workbench.models import kinematics as kin, vehicle as veh
    from workbench.models.antenna import build_plant, line_of_sight
    from workbench.sim.build import rng_for

    cfg = scenario.config
    dt = 1.0 / cfg.rates.plant_hz
    n = int(round(seconds / dt))
    plant = build_plant(cfg)
    J, b, Tc = plant.params[:, 0], plant.params[:, 1], plant.params[:, 2]
    tau_max = plant.params[:, 5]
    motion = veh.build(cfg.vehicle, rng_for(cfg.seed, "vehicle"))
    vs = motion.sample(np.arange(n) * dt)
    los = line_of_sight(cfg)
    noise = np.random.default_rng(cfg.seed).standard_normal((n, 6)) * math.radians(0.005)

    kfs = [reference_filter(design_kalman(dt, math.radians(0.003), math.radians(0.05),
                                          math.radians(1.0) ** 2 * 2000.0, 3e-5))
           for _ in range(3)]
    if cfg.controller is None or cfg.controller.type != "cascade":
        raise ValueError("the baseline loop is the cascade controller's")
    gains = cascade_gains(cfg.controller, axis_models(plant.params, dt, cfg.controller.latency_s))
    rate_pi = [ct.c2d(ct.ss(ct.tf([g.kv, g.kvi], [1.0, 0.0])), dt, "zoh") for g in gains]
    pi_state = [np.zeros((s.nstates, 1)) for s in rate_pi]
    q = np.array(plant.q0, dtype=float)
    qd = np.zeros(3)
    for a in range(3):
        kfs[a].x[0, 0] = q[a]
    errors = np.empty(n)
    slew = math.radians(cfg.tracking.slew_rate_deg_s) * dt if cfg.tracking else math.inf
    ref = np.array(plant.q0, dtype=float)
    for k in range(n):
        rpy = vs.rpy[k]
        # sensors: encoder angle, joint rate from the gyros (+ noise)
        z_angle = q + noise[k, :3]
        z_rate = qd + noise[k, 3:]
        est = np.empty(3)
        for a in range(3):
            kfs[a].predict()
            kfs[a].update(np.array([[z_angle[a]], [z_rate[a]]]))
            est[a] = kfs[a].x[0, 0]
        # tracker: IK of the line of sight under the vehicle attitude
        target = kin.ikine(los, rpy, plant.dh)
        tau = np.empty(3)
        for a in range(3):  # plain-Python arithmetic on purpose (this is the baseline's cost)
            step = math.atan2(math.sin(target[a] - ref[a]), math.cos(target[a] - ref[a]))
            ref[a] += min(max(step, -slew), slew)  # slew-limited acquisition, as the tracker
            e = math.atan2(math.sin(ref[a] - est[a]), math.cos(ref[a] - est[a]))
            rate_err = gains[a].kp * e - kfs[a].x[1, 0]
            sysd = rate_pi[a]
            y = float((sysd.C @ pi_state[a] + sysd.D * rate_err)[0, 0])
            tau[a] = min(max(y, -tau_max[a]), tau_max[a])
            if tau[a] == y:  # conditional integration (anti-windup)
                pi_state[a] = sysd.A @ pi_state[a] + sysd.B * rate_err
        # plant: RK4 per axis, Coulomb friction, base coupling
        for a in range(3):
            u, Ja, ba, Ta = float(tau[a]), float(J[a]), float(b[a]), float(Tc[a])

            def acc(v, u=u, Ja=Ja, ba=ba, Ta=Ta):
                return (u - ba * v - Ta * ((v > 0) - (v < 0))) / Ja

            v = float(qd[a])
            k1 = acc(v)
            k2 = acc(v + 0.5 * dt * k1)
            k3 = acc(v + 0.5 * dt * k2)
            k4 = acc(v + dt * k3)
            q[a] += dt / 6.0 * (v + 2 * (v + 0.5 * dt * k1) + 2 * (v + 0.5 * dt * k2)
                                + (v + dt * k3))
            qd[a] += dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        errors[k] = kin.pointing_error(kin.boresight(q, rpy, plant.dh), los)
    return float(np.degrees(np.sqrt(np.mean(errors[n // 2:] ** 2))))
