"""Designs that include the delays (#12 §6): ``workbench design`` against the simulated loop.

Independent references: the compiled closed loop itself (a sine sweep: a sinusoidal torque at the
plant input through the scenario's ``[input]``, the response fitted by least squares at the
injected frequency), the simulated base-motion response (a sinusoidal vehicle yaw, the dish's
inertial azimuth fitted the same way), and closed forms of the sensor model of
``workbench/sensors/_imu.py`` and of the exact ZOH (``scipy.linalg.expm``).

The loop is made linear for the comparison: Coulomb friction 0 with the ``sign`` law (no
stick-slip band), everything else as ``scenarios/ship_tracking.toml`` ships it (sensors, noise,
the ``kalman`` estimator, the ship's motion).
"""

import math

import numpy as np
import pytest
from scipy.linalg import expm
from sine_fit import fit_sinusoid

import workbench as wb
from controllers.common import AxisModel, Measurement, SensorPath
from controllers.report import cascade_controller, design_report, input_report, isolation
from controllers.synthesis import CascadeGains, sampled_plant
from workbench.errors import WorkbenchError

SHIP = "scenarios/ship_tracking.toml"
LINEAR = ['antenna.coulomb_nm=[0.0,0.0,0.0]', 'antenna.friction="sign"']
GYRO_4MS = ["sensors.gyro.latency_s=0.004"]
# The shipped rate loop (35 Hz) does not survive 4 ms of gyro latency (see below): slower gains
# that do (a 15 Hz rate and 3 Hz position crossover, as the cascade's design gives them for a
# gyro without latency), to measure their sensitivity peak.
SLOWER = ["controller.position_gain_per_s=17.23",
          "controller.rate_gain_nms_per_rad=[80.148,40.069,22.258]",
          "controller.rate_integral_nm_per_rad=[2987.3,1495.0,831.21]"]
SETTLE_S = 6.0  # acquisition from the stow pose (≈ 4.7 s) before the fit


def _swept_sensitivity(sets, f, axis=0, amplitude=0.3):
    """|S| at the plant input of the simulated loop at ``f``: applied torque over the injected
    one (both at the plant input, after the command's delay), in dB."""
    periods = max(20, int(math.ceil(2.0 * f)))
    amp = [0.0, 0.0, 0.0]
    amp[axis] = amplitude
    r = wb.simulate(SHIP, sets=[*sets, f"duration_s={SETTLE_S + periods / f!r}",
                                'input.kind="harmonic"', f"input.amplitude_nm={amp}",
                                f"input.frequency_hz={f!r}"])
    sel = r.t >= SETTLE_S
    tau = fit_sinusoid(r.t[sel], r.signals["tau"][sel, axis], f)
    return tau / (-1j * amplitude)  # d = A·sin(ωt) = Re(−jA·e^{jωt})


def _designed(sets, axis="azimuth"):
    return design_report(wb.load(SHIP, sets))["axes"][axis]


# ------------------------------------------------------------------------------------------
# The sampled model of the measurement chain, against closed forms

def test_the_sampled_chain_is_the_sensor_model_and_the_exact_zoh():
    """u → θ with the computation delay is the exact ZOH times z^-L; the gyro reading over the
    true rate is the _imu model's (1 − a)·z/(z − a)·z^-n; the encoder reads θ at once."""
    J, b, T = 0.9, 0.05, 1e-3
    a, n = math.exp(-2 * math.pi * 150.0 * T), 4
    meas = Measurement("sensor", "sensor", SensorPath("encoder"), SensorPath("gyro", 1, n, a))
    P = sampled_plant(AxisModel(J, b, T, 2 * T, measurement=meas, plant_dt=T))
    M = np.zeros((3, 3))
    M[0, 1], M[1, 1], M[1, 2] = 1.0, -b / J, 1.0 / J
    E = expm(M * T)
    phi, gam = E[:2, :2], E[:2, 2]
    for f in (0.3, 7.0, 40.0, 230.0):
        z = np.exp(2j * np.pi * f * T)
        G = np.linalg.solve(z * np.eye(2) - phi, gam) * z ** -2  # [θ, ω] per unit command
        r = P(z)
        assert r[0, 0] == pytest.approx(G[0], rel=1e-9)
        assert r[2, 0] == pytest.approx(G[0], rel=1e-9)  # encoder: θ
        assert r[3, 0] == pytest.approx(G[1] * (1 - a) * z / (z - a) * z ** -n, rel=1e-9)
        assert r[3, 2] == pytest.approx((1 - a) * z / (z - a) * z ** -n, rel=1e-9)  # w: gyro
        assert r[4, 1] == pytest.approx(1.0)  # a plant-input torque is applied at once


# ------------------------------------------------------------------------------------------
# Sine sweep of the compiled closed loop against the designed sensitivity

@pytest.mark.slow
def test_a_sine_sweep_reproduces_the_designed_sensitivity_peak_with_4ms_of_gyro_latency():
    """ship_tracking with 4 ms of dish-gyro latency (and the default one-sample computation
    delay, the kalman estimator's lag): the simulated |S| at the plant input equals the designed
    one within 1 dB around the crossover and at the designed peak; a design blind to the gyro
    latency misses that peak by more than the tolerance."""
    sets = [*LINEAR, *GYRO_4MS, *SLOWER]
    ax = _designed(sets)
    loop = ax["input"]
    peak_db, peak_hz = loop.sensitivity_peak_db, loop.sensitivity_peak_hz
    assert math.isfinite(peak_db) and 5.0 < peak_hz < 40.0
    S = loop.base  # closed loop r, w, d → θ, τ: S = τ/d
    T = S.dt
    swept = {}
    for f in (0.6 * peak_hz, 0.85 * peak_hz, peak_hz, 1.2 * peak_hz):
        sim = abs(_swept_sensitivity(sets, f))
        des = abs(complex(S(np.exp(2j * np.pi * f * T))[1, 2]))
        swept[f] = 20 * math.log10(sim)
        assert swept[f] == pytest.approx(20 * math.log10(des), abs=1.0), f"at {f:.3g} Hz"
    assert max(swept.values()) == pytest.approx(peak_db, abs=1.0)
    assert swept[peak_hz] == pytest.approx(peak_db, abs=1.0)
    # The same gains analysed without the gyro's latency predict another loop.
    m = ax["isolation_model"][0]
    rate = m.measurement.rate
    blind = AxisModel(m.J, m.b, m.T, m.delay_s, m.tau_max, m.coulomb, m.name,
                      Measurement(m.measurement.angle_from, m.measurement.rate_from,
                                  m.measurement.angle, SensorPath(rate.name, rate.every, 0,
                                                                  rate.lowpass),
                                  m.measurement.base, m.measurement.estimator), m.plant_dt)
    g = ax["gains"]
    gains = CascadeGains(g["position_gain_per_s"], g["position_integral_per_s2"],
                         g["rate_gain_nms_per_rad"], g["rate_integral_nm_per_rad"])
    blind_loop = input_report(blind, cascade_controller(blind, gains))
    assert abs(blind_loop.sensitivity_peak_db - peak_db) > 1.0
    assert abs(blind_loop.phase_margin_deg - loop.phase_margin_deg) > 5.0
    blind_at_peak = abs(complex(blind_loop.base(np.exp(2j * np.pi * peak_hz * T))[1, 2]))
    assert abs(20 * math.log10(blind_at_peak) - swept[peak_hz]) > 1.0


@pytest.mark.slow
def test_the_shipped_loop_has_its_designed_sensitivity_peak():
    """As shipped (Coulomb friction off): the one-sample computation delay and the kalman
    estimator's lag in the design; the simulated |S| within 1 dB of the designed one at its
    peak and on either side (a design without the estimator's lag puts the peak at 90 Hz).

    The ship's motion stays: it dithers the encoder's quantisation (0.0055°), which a 0.3 N·m
    injection at 30–60 Hz alone would not cross (the dish moves a fraction of a count)."""
    loop = _designed(LINEAR)["input"]
    S = loop.base
    for k in (0.7, 1.0, 1.4):
        f = k * loop.sensitivity_peak_hz
        sim = 20 * math.log10(abs(_swept_sensitivity(LINEAR, f)))
        des = 20 * math.log10(abs(complex(S(np.exp(2j * np.pi * f * S.dt))[1, 2])))
        assert sim == pytest.approx(des, abs=1.0), f"at {f:.3g} Hz"
        if k == 1.0:
            assert sim == pytest.approx(loop.sensitivity_peak_db, abs=1.0)


@pytest.mark.slow
def test_the_shipped_rate_loop_with_4ms_of_gyro_latency_is_designed_unstable_and_oscillates():
    """The shipped gains (a 35 Hz rate loop; given explicitly, as the default design made them
    for a gyro without latency) and 4 ms of gyro latency: the design says unstable (negative
    phase margin at the plant input, no finite |S| peak); the simulated loop, still vehicle,
    settles into a torque oscillation held by the saturation, where without the latency the
    torque is tiny."""
    still = [*LINEAR, "vehicle.roll_amp_deg=0.0", "vehicle.pitch_amp_deg=0.0",
             "vehicle.yaw_amp_deg=0.0", "vehicle.heave_amp_m=0.0", "duration_s=8.0",
             "controller.position_gain_per_s=45.35",
             "controller.rate_gain_nms_per_rad=[227.34,113.67,63.15]",
             "controller.rate_integral_nm_per_rad=[8339.1,4173.3,2320.4]"]
    late, fine = _designed([*still, *GYRO_4MS])["input"], _designed(still)["input"]
    assert late.phase_margin_deg < 0.0 and math.isinf(late.sensitivity_peak_db)
    assert fine.phase_margin_deg > 20.0 and math.isfinite(fine.sensitivity_peak_db)
    rms = {}
    for name, sets in (("late", [*still, *GYRO_4MS]), ("fine", still)):
        r = wb.simulate(SHIP, sets=sets)
        sel = r.t >= 7.0
        rms[name] = float(np.sqrt(np.mean(r.signals["tau"][sel, 0] ** 2)))
    assert rms["late"] > 2.0 and rms["late"] > 20.0 * rms["fine"]


# ------------------------------------------------------------------------------------------
# Base-motion isolation against the simulated vehicle motion

QUIET = ["sensors.encoder.counts_per_rev=[16777216,16777216,16777216]",
         *(f"sensors.{g}.{k}=0.0" for g in ("gyro", "base") for k in
           ("arw_deg_per_sqrt_h", "bias_instability_deg_per_h", "bias_repeatability_deg_per_h")),
         *(f"sensors.ahrs.{k}=0.0" for k in ("noise_deg", "heading_noise_deg", "drift_deg",
                                              "heading_drift_deg"))]
RAW_INS = ['tracking.attitude="ahrs"', "tracking.rate_hz=200.0"]


@pytest.mark.slow
@pytest.mark.parametrize("case", [
    ["sensors.ahrs.latency_s=0.01", 'controller.feedforward="vehicle"'],
    ['controller.feedforward="none"', 'controller.base_gyro="base"'],
], ids=["ins-10ms-vehicle-feedforward", "no-feedforward"])
def test_the_designed_isolation_is_the_simulated_one(case):
    """A 5° vehicle yaw at 0.5 Hz (about the azimuth axis), noise-free sensors, the INS used
    raw at 200 Hz: the dish's inertial azimuth error over the yaw (fitted at 0.5 Hz) equals the
    designed isolation within 0.5 dB."""
    f = 0.5
    sets = [*LINEAR, *QUIET, *RAW_INS, *case, "vehicle.roll_amp_deg=0.0",
            "vehicle.pitch_amp_deg=0.0", "vehicle.heave_amp_m=0.0", "vehicle.yaw_amp_deg=5.0",
            f"vehicle.yaw_period_s={1 / f!r}", "duration_s=28.0"]
    ax = _designed(sets)
    m = ax["isolation_model"]
    designed = float(isolation(m[0], m[1], m[2], m[3], [f], *m[4:])[0])
    assert ax["isolation"]["isolation_db"][2] == pytest.approx(designed)  # 0.5 Hz, as printed
    r = wb.simulate(SHIP, sets=sets)
    sel = r.t >= 8.0
    yaw = fit_sinusoid(r.t[sel], np.unwrap(r.signals["vehicle_rpy"][sel, 2]), f)
    q = fit_sinusoid(r.t[sel], np.unwrap(r.q[sel, 0]), f)
    assert abs(yaw) == pytest.approx(math.radians(5.0), rel=1e-3)
    simulated = 20 * math.log10(abs(1.0 + q / yaw))  # inertial azimuth = joint + vehicle yaw
    assert simulated == pytest.approx(designed, abs=0.5)
    assert designed < -15.0


def test_the_isolation_sees_the_ins_latency():
    """10 ms of INS latency costs isolation: more than 10 dB at 0.5 Hz, with the vehicle-rate
    feed-forward (the reference lags the vehicle by the latency)."""
    base = [*LINEAR, *RAW_INS, 'controller.feedforward="vehicle"']
    late = _designed([*base, "sensors.ahrs.latency_s=0.01"])["isolation"]["isolation_db"]
    fine = _designed(base)["isolation"]["isolation_db"]
    assert late[2] > fine[2] + 10.0


# ------------------------------------------------------------------------------------------
# The command

def test_design_prints_the_chain_the_plant_input_loop_and_the_isolation(tmp_path, capsys):
    from workbench.commands.design import main

    png = tmp_path / "design.png"
    assert main(SHIP, axis="az", plot=png, sets=GYRO_4MS) == 0
    text = capsys.readouterr().out
    assert "computation delay 1 ms (one sample)" in text
    assert "gyro (1000 Hz, latency 4 ms)" in text
    assert "broken at the plant input, all loops closed" in text and "UNSTABLE" in text
    assert "base-motion isolation: none (the closed loop is unstable)" in text
    assert png.stat().st_size > 20_000
    assert main(SHIP, axis="az") == 0
    text = capsys.readouterr().out
    assert "gyro (1000 Hz)" in text and "UNSTABLE" not in text
    line = next(x for x in text.splitlines() if "base-motion isolation" in x)
    assert all(f"dB at {f:g} Hz" in line for f in (0.1, 0.2, 0.5, 1.0))
    assert main(SHIP, axis="el", as_json=True, sets=["controller.latency_s=0"]) == 0
    import json

    data = json.loads(capsys.readouterr().out)
    assert data["latency_s"] == 0.0
    el = data["axes"]["elevation"]
    assert el["plant_input_loop"]["sensitivity_peak_db"] > 0.0
    assert el["isolation"]["frequency_hz"] == [0.1, 0.2, 0.5, 1.0]


def test_a_latency_that_is_not_whole_samples_is_a_one_line_error():
    with pytest.raises(WorkbenchError, match=r"sensors\.gyro\.latency_s"):
        design_report(wb.load(SHIP, ["sensors.gyro.latency_s=0.0015"]))
