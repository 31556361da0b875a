"""The runner: determinism, multirate and latency through the component slots, physics."""

from typing import Literal

import numba as nb
import numpy as np
import pytest

from workbench.components import (
    CONTROLLERS,
    SENSORS,
    STEP_SIGNATURE,
    Fields,
    Input,
    Model,
    Output,
    Spec,
    bus as B,
)
from workbench.components.schema import Section
from workbench.models.plant import simulate_siso
from workbench.scenario import load_scenario, scenario_from_dict
from workbench.sim import simulate

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


# A test sensor and a test controller, plugged in through the registries only.
class HoldConfig(Section):
    type: Literal["test-hold"] = "test-hold"
    rate_hz: float = 100.0


HOLD = Spec(state=Fields(count=1), outputs=(Output(columns=("azimuth", "step")),))
HI, HS = HOLD.I, HOLD.S


@nb.njit(STEP_SIGNATURE, cache=True)
def _hold_step(f, i, s, bus, k):
    bus[i[HI.out]] = bus[B.Q]  # sample the azimuth angle
    bus[i[HI.out] + 1] = k
    s[HS.count] += 1.0


def _build_hold(cfg, ctx):
    return Model(every=ctx.every(cfg.rate_hz))


class ConstTorqueConfig(Section):
    type: Literal["test-const"] = "test-const"
    torque_nm: float = 1.0
    latency_steps: int = 0


CONST = Spec(params=Fields(torque=1), outputs=(Output("torque", signal="tau_cmd"),))
CI, CP = CONST.I, CONST.P


@nb.njit(STEP_SIGNATURE, cache=True)
def _const_step(f, i, s, bus, k):
    bus[i[CI.torque]] = f[CP.torque]


def _build_const(cfg, ctx):
    return Model(params={"torque": cfg.torque_nm}, latency=cfg.latency_steps)


@pytest.fixture(autouse=True)
def _components(register):
    register(SENSORS, "test-hold", HoldConfig, HOLD, _hold_step, _build_hold)
    register(CONTROLLERS, "test-const", ConstTorqueConfig, CONST, _const_step, _build_const)


def base(**extra):
    data = {"duration_s": 2.0, "antenna": {"inertia_kg_m2": [1.0, 1.0, 1.0],
                                           "damping_nms": [0.1, 0.1, 0.1],
                                           "coulomb_nm": [0.0, 0.0, 0.0]}}
    data.update(extra)
    return data


def test_multirate_sensor_updates_exactly_every_ten_plant_steps():
    scenario = scenario_from_dict(base(sensors={"hold": {"type": "test-hold", "rate_hz": 100.0}},
                                       input={"kind": "harmonic", "amplitude_nm": [1, 0, 0],
                                              "frequency_hz": 1.0}))
    r = simulate(scenario)
    held = r.signals["sensors.hold"]
    steps = held[:, 1]
    assert np.all(steps % 10 == 0)
    changes = np.flatnonzero(np.diff(held[:, 0]) != 0) + 1
    assert np.all(changes % 10 == 0) and len(changes) > 150  # zero-order hold between updates
    k = np.arange(len(r.t))
    np.testing.assert_array_equal(held[:, 0], r.q[k - k % 10, 0])  # the value sampled at update


@pytest.mark.parametrize("latency", [0, 1, 7])
def test_controller_latency_delays_the_applied_torque(latency):
    scenario = scenario_from_dict(base(controller={"type": "test-const", "torque_nm": 0.5,
                                                   "latency_steps": latency}))
    r = simulate(scenario)
    applied = r.tau[:, 0]
    assert np.all(applied[:latency] == 0.0) and np.all(applied[latency:] == 0.5)
    assert np.all(r.signals["tau_cmd"][:, 0] == 0.5)


def test_same_seed_same_bits_other_seed_other_realisation():
    path = ROOT / "scenarios" / "land_vehicle.toml"
    a = simulate(load_scenario(path, ["duration_s=3"]))
    b = simulate(load_scenario(path, ["duration_s=3"]))
    c = simulate(load_scenario(path, ["duration_s=3", "seed=99"]))
    for name in a.signals:
        assert np.array_equal(a.signals[name], b.signals[name]), name
    assert np.array_equal(a.pointing_error, b.pointing_error)
    assert not np.array_equal(a.vehicle_rpy, c.vehicle_rpy)


def test_chunking_does_not_change_the_result(monkeypatch):
    path = ROOT / "scenarios" / "ship_tracking.toml"
    ref = simulate(load_scenario(path, ["duration_s=4"]))
    monkeypatch.setattr("workbench.sim.build.CHUNK_SECONDS", 0.37)
    other = simulate(load_scenario(path, ["duration_s=4"]))
    for name in ref.signals:
        assert np.array_equal(ref.signals[name], other.signals[name]), name


def test_open_loop_run_equals_the_plant_api():
    """The runner's paper_validation case against simulate_siso on the same ZOH torque."""
    scenario = load_scenario(ROOT / "scenarios" / "paper_validation.toml", ["duration_s=5"])
    r = simulate(scenario)
    t = np.arange(5000) * 1e-3
    tau = np.repeat((11 * np.sin(0.4 * np.pi * t))[:, None], 3, 1)
    q, qd = simulate_siso(tau, 1e-3, [3.0, 2.0, 1.0], 0.2, 10.0, friction="sign")
    # runner rows are the state at t_k (before step k); simulate_siso rows after step k
    np.testing.assert_array_equal(r.q[1:], q[:-1])
    np.testing.assert_array_equal(r.tau, tau)


def test_base_coupling_keeps_a_frictionless_azimuth_inertially_fixed():
    """Pure yaw motion, no friction: q1'' = -yaw'' so q1 = -(yaw - yaw0 - yaw_rate0·t)."""
    vehicle = {"profile": "ship", "roll_amp_deg": 0.0, "pitch_amp_deg": 0.0, "yaw_amp_deg": 8.0,
               "yaw_period_s": 4.0, "heave_amp_m": 0.0}
    data = base(vehicle=vehicle, duration_s=4.0)
    data["antenna"]["damping_nms"] = [0.0, 0.0, 0.0]
    r = simulate(scenario_from_dict(data))
    yaw = r.vehicle_rpy[:, 2]
    rate0 = r.signals["vehicle_omega"][0, 2]
    expected = -(yaw - yaw[0] - rate0 * r.t)
    # The step-mean base acceleration makes the drift second order in dt (a sample at the step
    # start would be off by ~7e-4 rad here).
    np.testing.assert_allclose(r.q[:, 0], expected, atol=1e-7)


def test_pointing_error_of_a_dish_pointed_by_ikine_is_zero():
    from workbench.models import kinematics as kin

    data = base(site={"latitude_deg": 49.2, "longitude_deg": 16.6},
                satellite={"longitude_deg": 13.0}, duration_s=0.5)
    los = kin.line_of_sight_world(np.radians(49.2), np.radians(16.6), 0.0, np.radians(13.0))
    q = kin.ikine(los, [0.0, 0.0, np.pi / 2])  # static vehicle heading north: yaw = 90°
    data["antenna"]["initial_deg"] = np.degrees(q).tolist()
    data["antenna"]["coulomb_nm"] = [1.0, 1.0, 1.0]  # stays put (stick-slip)
    r = simulate(scenario_from_dict(data))
    assert np.max(r.pointing_error) < 1e-9
    assert r.kpis["time_within_0_2deg_fraction"] == 1.0


def test_recorded_torque_input_is_held_between_samples(tmp_path):
    table = tmp_path / "tau.csv"
    table.write_text("t,tau_azimuth,tau_cross_level,tau_elevation\n"
                     "0.0,1.0,0.0,-1.0\n0.25,2.0,0.5,0.0\n0.5,0.0,0.0,0.0\n")
    data = base(duration_s=0.7, input={"kind": "recorded", "file": str(table)})
    r = simulate(scenario_from_dict(data))
    t = r.t
    expect = np.where((t < 0.25)[:, None], [1.0, 0.0, -1.0],
                      np.where((t < 0.5)[:, None], [2.0, 0.5, 0.0], 0.0))
    np.testing.assert_array_equal(r.tau, expect)


def test_simulate_many_equals_separate_runs_bit_for_bit():
    """The batch kernel of sweeps shares the vehicle motion and sensor noise of points with the
    same realisation; every point's KPIs still equal a separate run of that scenario exactly, and
    a point with another seed gets its own realisation."""
    from pathlib import Path

    from workbench.sim import simulate_many

    path = Path(__file__).resolve().parents[1] / "scenarios" / "ship_tracking.toml"
    sets = [[], ["controller.design.position_crossover_hz=5"],
            ["controller.design.rate_crossover_hz=25"], ["seed=9"],
            ["estimator.type=complementary"]]
    scenarios = [load_scenario(path, ["duration_s=3"] + s) for s in sets]
    batch = simulate_many(scenarios)
    alone = [simulate(sc, keep=False).kpis for sc in scenarios]
    assert batch == alone
    # the points really differ (the gains matter), and the seed changes the realisation
    rms = [k["pointing_error_rms_all_deg"] for k in batch]
    assert len(set(rms)) == len(rms)


def test_streamed_estimate_kpis_equal_the_statistics_of_the_per_sample_errors():
    """The estimate KPIs come from running sums kept chunk by chunk; they equal the statistics of
    the whole-run error arrays (numpy, :func:`workbench.scoring.kpi.estimate_kpis`)."""
    from pathlib import Path

    from workbench.scoring.kpi import estimate_kpis

    path = Path(__file__).resolve().parents[1] / "scenarios" / "ship_tracking.toml"
    r = simulate(load_scenario(path, ["duration_s=12"]), keep=True)
    est = r.signals["estimator"]
    ang = (est[:, 0:3] - r.q + np.pi) % (2 * np.pi) - np.pi
    ref = estimate_kpis({"estimator.angle": ang, "estimator.rate": est[:, 3:6] - r.qd})
    assert set(ref) <= set(r.kpis)
    for key, value in ref.items():
        assert r.kpis[key] == pytest.approx(value, rel=1e-9, abs=1e-15), key


def test_any_number_of_sensors_runs_and_each_has_its_topic(tmp_path):
    """Six sensors (the old loop had four slots) and two estimators: every one is a stage, every
    sensor's samples are in the log under its own topic."""
    from workbench.io.log import read_log

    sensors = {"gyro": {"type": "gyro", "mount": "dish", "rate_hz": 1000.0},
               "base": {"type": "gyro", "mount": "base", "rate_hz": 1000.0},
               "encoder": {"type": "encoder"},
               "acc": {"type": "accelerometer", "rate_hz": 200.0},
               "ahrs": {"type": "ahrs", "rate_hz": 100.0},
               "compass": {"type": "compass", "rate_hz": 10.0}}
    scenario = scenario_from_dict(base(
        sensors=sensors, estimator={"type": "kalman", "base_gyro": "base"},
        estimators={"cf": {"type": "complementary", "base_gyro": "base"}}))
    log = tmp_path / "six.mcap"
    with pytest.warns(UserWarning, match="nothing in the loop reads this sensor"):
        r = simulate(scenario, log)
    topics = read_log(log).topics
    for name in sensors:
        assert f"/sensors/{name}" in topics
        assert len(topics[f"/sensors/{name}"]["time_ns"]) == len(r.t)
    assert {"/estimators/cf", "/estimator", "/estimators/cf/error"} <= set(topics)
    # both estimators scored against the same truth, each under its own name
    assert r.kpis["estimator_angle_rmse_azimuth_deg"] < 0.01
    assert r.kpis["estimators_cf_angle_rmse_azimuth_deg"] < 0.01
    # the encoder reading is what both estimators were given: the same floor of the same angle
    np.testing.assert_array_equal(r.signals["sensors.encoder"],
                                  np.floor(r.q * 65536 / (2 * np.pi)) * 2 * np.pi / 65536)


class PeekConfig(Section):
    type: Literal["test-peek"] = "test-peek"
    ideal: bool = False


PEEK = Spec(inputs=(Input("angle", 3, "q"),), outputs=(Output("torque", signal="tau_cmd"),))


PI = PEEK.I


@nb.njit(STEP_SIGNATURE, cache=True)
def _peek_step(f, i, s, bus, k):
    for a in range(3):
        bus[i[PI.torque] + a] = 0.0 * bus[i[PI.angle] + a]


def _build_peek(cfg, ctx):
    return Model(ideal="test: a controller on the true angles" if cfg.ideal else None)


def test_only_sensors_read_the_truth_unless_an_ideal_mode_says_so(register, tmp_path):
    """A controller wired to the true joint angles is refused; in an ideal-sensor mode it runs and
    its log says which component reads the truth and why."""
    from workbench.errors import WorkbenchError
    from workbench.io.log import read_log

    register(CONTROLLERS, "test-peek", PeekConfig, PEEK, _peek_step, _build_peek)
    with pytest.raises(WorkbenchError, match=r"controller\.angle: controller 'test-peek' reads "
                                             r"the truth \(q\)"):
        simulate(scenario_from_dict(base(controller={"type": "test-peek"})), keep=False)
    log = tmp_path / "ideal.mcap"
    simulate(scenario_from_dict(base(controller={"type": "test-peek", "ideal": True})), log,
             keep=False)
    assert read_log(log).metadata["ideal"] == {"controller": "test: a controller on the true "
                                                             "angles"}
