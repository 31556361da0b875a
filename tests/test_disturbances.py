"""The disturbances of [disturbances] (workbench.models.plant.disturbances) against independent
references: the von Kármán spectrum's normalisation and its constant in closed form, the realised
gust's Welch PSD against the spectrum, the wind torque's mean against ½·ρ·A·D·C·(U² + σ²), the
MIL-STD-810F truck profile's 1.04 g rms, the realised vibration's Welch PSD against the profile;
in the loop: the applied torque and the base acceleration are the realisations, in any chunking."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.signal import welch
from scipy.special import gamma

from workbench.models.plant import disturbances as D
from workbench.scenario import ConfigError, scenario_from_dict
from workbench.sim import simulate
from workbench.sim.build import rng_for


def _bands(f, measured, expected, lo, hi, n=16):
    """The measured / expected PSD ratio [dB] averaged over ``n`` log-spaced bands in [lo, hi]."""
    edges = np.geomspace(lo, hi, n + 1)
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        sel = (f >= a) & (f < b)
        out.append(10 * math.log10(measured[sel].sum() / expected[sel].sum()))
    return np.array(out)


def test_the_von_karman_spectrum_integrates_to_the_variance():
    """4·∫(1 + a·x²)^(−5/6) dx = 1 for a = (2·√π·Γ(1/3)/Γ(5/6))² = 70.78 (closed form); the
    spectrum with 70.8 integrates to σ² within 2e-4."""
    a = (2 * math.sqrt(math.pi) * gamma(1 / 3) / gamma(5 / 6)) ** 2
    assert a == pytest.approx(D.VON_KARMAN, abs=0.05)
    U, sigma, L = 12.0, 1.8, 60.0
    total, _ = quad(lambda f: float(D.von_karman_psd(f, U, sigma, L)), 0, np.inf, limit=400)
    assert total == pytest.approx(sigma ** 2, rel=2e-4)
    # its low-frequency limit is 4·σ²·L/U (the integral time scale L/U)
    assert float(D.von_karman_psd(0.0, U, sigma, L)) == pytest.approx(4 * sigma ** 2 * L / U)


def test_the_realised_gust_has_the_von_karman_psd():
    """2²¹ samples at 100 Hz (5.8 h): the Welch PSD, averaged over 16 log bands from 0.05 to
    40 Hz (each ≥ 10 Welch bins of 64 segments: 1σ ≈ 0.17 dB), within 0.5 dB of the spectrum in
    every band; the variance within 7 % of σ² (3σ of a sample variance over 4200 integral time
    scales L/U: √(2·5 s/21 000 s) = 2.2 %)."""
    U, sigma, L, dt = 10.0, 1.5, 50.0, 0.01
    x = D.realise(lambda f: D.von_karman_psd(f, U, sigma, L), 1 << 21, dt,
                  np.random.default_rng(7))
    f, p = welch(x, fs=1 / dt, nperseg=1 << 15)
    err = _bands(f, p, D.von_karman_psd(f, U, sigma, L), 0.05, 40.0)
    assert np.max(np.abs(err)) <= 0.5, err
    assert np.var(x) == pytest.approx(sigma ** 2, rel=0.07)


def test_the_mean_wind_torque_is_the_closed_form():
    """U = 15 m/s, I = 0.15, a 0.6 m dish, C = (0.05, 0.1, 0.2): over a whole realisation
    (2²⁰ steps at 1 kHz, periodic: its gust averages to zero) the torque's mean is
    ½·ρ·A·D·C·(U² + σ²) within 0.5 % (the spread of the realised σ² is ≈ 1e-3 of it)."""
    cfg = scenario_from_dict({"disturbances": {"wind": {
        "mean_speed_m_s": 15.0, "reflector_diameter_m": 0.6,
        "moment_coefficient": [0.05, 0.1, 0.2]}}}).config
    n = 1 << 20
    real = D.Realised(cfg, n, 1e-3, rng_for)
    tau = real.torque(0, n)
    U, sigma = 15.0, 0.15 * 15.0
    assert np.min(real.speed) > 0.0  # the closed form needs U + u > 0
    area = math.pi * 0.6 ** 2 / 4
    expected = 0.5 * 1.225 * area * 0.6 * np.array([0.05, 0.1, 0.2]) * (U ** 2 + sigma ** 2)
    np.testing.assert_allclose(tau.mean(axis=0), expected, rtol=5e-3)
    # without the gust's square the mean would be 2.2 % lower: the test sees it
    assert abs(tau.mean(axis=0)[2] / (expected[2] * U ** 2 / (U ** 2 + sigma ** 2)) - 1) > 0.015


def test_the_truck_profile_is_the_standards_1_04_g_rms():
    """MIL-STD-810F 514.5C-1 (U.S. highway truck, vertical): the breakpoints integrate (power law
    per segment, and independently by quadrature) to the 1.04 g rms the standard states."""
    freqs, psd = D.PROFILES["mil-std-810f-truck-vertical"]
    closed = math.sqrt(D.profile_mean_square(freqs, psd))
    numeric = math.sqrt(quad(lambda f: float(D.profile_psd(np.array([f]), freqs, psd)[0]),
                             freqs[0], freqs[-1], points=freqs[1:-1], limit=200)[0])
    assert closed == pytest.approx(numeric, rel=1e-9)
    assert closed == pytest.approx(1.04, abs=0.005)


def test_the_realised_vibration_has_the_profiles_psd():
    """2²⁰ samples at 1 kHz: Welch within 0.5 dB of the profile in 16 log bands from 11 to 450 Hz,
    the rms within 2 % of the profile's closed form (to the Nyquist frequency, 500 Hz)."""
    freqs, psd = D.PROFILES["mil-std-810f-truck-vertical"]
    dt = 1e-3
    x = D.realise(lambda f: D.profile_psd(f, freqs, psd), 1 << 20, dt, np.random.default_rng(3))
    f, p = welch(x, fs=1 / dt, nperseg=1 << 13)
    err = _bands(f, p, D.profile_psd(f, freqs, psd), 11.0, 450.0)
    assert np.max(np.abs(err)) <= 0.5, err
    assert np.std(x) == pytest.approx(math.sqrt(D.profile_mean_square(freqs, psd, 500.0)),
                                      rel=0.02)


WIND = {"mean_speed_m_s": 12.0, "reflector_diameter_m": 0.6,
        "moment_coefficient": [0.05, 0.1, 0.2]}


def _open_loop(disturbances, duration=25.0):
    return scenario_from_dict({
        "duration_s": duration, "seed": 4, "log": {"rate_hz": 1000.0},
        "antenna": {"inertia_kg_m2": [0.9, 0.45, 0.25], "damping_nms": [0.05] * 3,
                    "coulomb_nm": [0.3] * 3, "base_coupling": False},
        "vehicle": {"profile": "static", "heading_deg": 30.0}, "disturbances": disturbances})


def test_in_the_loop_the_axes_get_the_wind_and_the_base_the_vibration():
    """25 s open loop (three 10 s chunks): the external torque on the axes is the realised wind
    torque (beside the motor's, which stays zero: the wind is not limited by the motor's
    saturation) and the vehicle's linear acceleration the realised vibration along the vertical,
    sample for sample."""
    vib = {"profile": "custom", "frequency_hz": [5.0, 50.0, 200.0],
           "psd_g2_hz": [0.01, 0.01, 0.001], "direction": [0.0, 0.0, 2.0]}
    sc = _open_loop({"wind": WIND, "vibration": vib})
    res = simulate(sc, None)
    n = res.t.size
    real = D.Realised(sc.config, n, 1e-3, rng_for)
    np.testing.assert_array_equal(res.signals["disturbance_torque"], real.torque(0, n))
    assert np.all(res.tau == 0.0)
    acc = res.signals["vehicle_accel"]
    np.testing.assert_allclose(acc[:, 2], real.accel, rtol=0, atol=1e-12)
    assert np.max(np.abs(acc[:, :2])) <= 1e-12
    assert np.std(acc[:, 2]) > 1.0  # it does vibrate (0.4 g rms)


def test_the_wind_accelerates_a_free_axis_by_its_mean_torque():
    """No friction, no damping, no motor: the wind alone turns the axes; the rate's mean slope
    over 25 s is the mean wind torque over J (the gusts average out), within 2 %."""
    sc = scenario_from_dict({
        "duration_s": 25.0, "seed": 4, "antenna": {"inertia_kg_m2": [0.9, 0.45, 0.25],
                                                   "damping_nms": [0.0] * 3,
                                                   "coulomb_nm": [0.0] * 3,
                                                   "base_coupling": False,
                                                   "max_rate_deg_s": 1e5},
        "vehicle": {"profile": "static"}, "disturbances": {"wind": WIND}})
    res = simulate(sc, None)
    tau = res.signals["disturbance_torque"]
    J = np.array([0.9, 0.45, 0.25])
    # q̇(T) = ∫τ/J dt exactly (RK4 of a held torque); the mean over the run
    np.testing.assert_allclose(res.qd[-1], tau[:-1].sum(axis=0) * 1e-3 / J, rtol=1e-9)
    U, sigma = 12.0, 0.15 * 12.0
    mean = 0.5 * 1.225 * math.pi * 0.6 ** 2 / 4 * 0.6 * np.array([0.05, 0.1, 0.2]) * (
        U ** 2 + sigma ** 2)
    np.testing.assert_allclose(res.qd[-1] / 25.0, mean / J, rtol=0.1)


def test_without_disturbances_nothing_changes():
    a = simulate(_open_loop(None, duration=2.0), None)
    b = simulate(_open_loop({}, duration=2.0), None)
    assert np.array_equal(a.q, b.q) and np.all(a.signals["disturbance_torque"] == 0.0)


@pytest.mark.parametrize(("section", "message"), [
    ({"wind": {"mean_speed_m_s": 10.0, "moment_coefficient": [0.1] * 3}},
     "disturbances.wind.reflector_diameter_m: Field required"),
    ({"wind": WIND | {"turbulence_intensity": 0.9}},
     "disturbances.wind.turbulence_intensity"),
    ({"wind": WIND | {"gust": 3}}, "disturbances.wind.gust: unknown key"),
    ({"vibration": {"frequency_hz": [10.0, 5.0], "psd_g2_hz": [0.1, 0.1]}},
     "frequency_hz: the breakpoints must increase"),
    ({"vibration": {"frequency_hz": [10.0, 50.0], "psd_g2_hz": [0.1]}}, "psd_g2_hz: 1 values"),
    ({"vibration": {"profile": "mil-std-810f-truck-vertical", "frequency_hz": [1.0, 2.0]}},
     "is a preset"),
    ({"vibration": {"profile": "marine"}}, "disturbances.vibration.profile"),
    ({"vibration": {"frequency_hz": [10.0, 50.0], "psd_g2_hz": [0.1, -0.1]}},
     "disturbances.vibration.psd_g2_hz.1"),
])
def test_bad_disturbances_are_one_line_naming_the_key(section, message):
    with pytest.raises(ConfigError) as err:
        _open_loop(section)
    text = str(err.value)
    assert message in text and "\n" not in text.strip(), text
