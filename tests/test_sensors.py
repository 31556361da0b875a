"""Tests of workbench.sensors against independent references: Allan deviation (allantools) of long
simulated records, workbench.models.kinematics for the dish rates, finite differences of the sensor's world
position for the specific force, hand-computed error terms on constant inputs, and whole runs of
workbench.sim.simulate for rates, determinism and independence of the random streams."""

import dataclasses
import math

import numpy as np
import pytest

from workbench.components import bus as B
from workbench.errors import WorkbenchError
from workbench.models import kinematics as kin
from workbench.models.antenna import build_plant
from workbench.scenario import ConfigError, scenario_from_dict
from workbench.sensors import drive
from workbench.sensors._imu import FLICKER_FLOOR, GM_ALLAN_PEAK, GM_ALLAN_PEAK_TAU
from workbench.sensors.accelerometer import AccelerometerConfig
from workbench.sensors.compass import CompassConfig
from workbench.sensors.encoder import EncoderConfig
from workbench.sensors.gyro import GyroConfig
from workbench.sim import simulate
from workbench.sim.build import build_one

G = np.array([0.0, 0.0, -9.80665])
DEG = math.pi / 180
SC = scenario_from_dict({})


def context(plant_hz=100.0, seed=0, scenario=SC, dh=None):
    """How to build a sensor without a run; ``dh`` replaces the paper's DH table."""
    plant = build_plant(scenario.config)
    if dh is not None:
        from workbench.models.kinematics_nb import pack_dh

        arr = pack_dh(dh)
        plant = dataclasses.replace(plant, dh=dh, dh_array=arr)
    return {"scenario": scenario, "plant_hz": plant_hz, "seed": seed, "plant": plant}


def sensor(cfg, ctx, name="s"):
    """The sensor of section ``cfg``, built on its own (``ctx`` from :func:`context`)."""
    return build_one(cfg, name=f"sensors.{name}", **ctx)


def truth(n=1, q=0, qd=0, rpy=0, omega=0, alpha=0, accel=0):
    """Truth-block rows (n, TRUTH_SIZE) from constants or (n, 3) arrays."""
    rows = np.zeros((n, B.TRUTH_SIZE))
    for off, v in ((B.Q, q), (B.QD, qd), (B.VEH_RPY, rpy), (B.VEH_OMEGA, omega),
                   (B.VEH_ALPHA, alpha), (B.VEH_ACCEL, accel)):
        rows[:, off:off + 3] = v
    return rows


def once(cfg, rows, plant_hz=100.0, **kw):
    """Build a sensor and read one sample per truth row (the sensor's rate = the plant's)."""
    b = sensor(cfg, context(plant_hz, **kw))
    return drive(b, rows, len(rows), dt=1.0 / plant_hz)


def gm_allan_variance(tau, sigma, T):
    u = tau / T
    return 2 * sigma**2 / u * (1 - (3 - 4 * np.exp(-u) + np.exp(-2 * u)) / (2 * u))


# ------------------------------------------------------------------------------------------- noise
def test_gauss_markov_allan_constants():
    u = np.linspace(0.5, 5, 200001)
    adev = np.sqrt(gm_allan_variance(u, 1.0, 1.0))
    assert adev.max() == pytest.approx(GM_ALLAN_PEAK, rel=1e-9)
    assert u[adev.argmax()] == pytest.approx(GM_ALLAN_PEAK_TAU, abs=1e-4)
    assert FLICKER_FLOOR == pytest.approx(0.6643, abs=1e-4)


def oadev(y, rate, taus):
    """Overlapping Allan deviation of each column, and their RMS over the columns."""
    allantools = pytest.importorskip("allantools")
    ads = [allantools.oadev(y[:, c], rate=rate, data_type="freq", taus=taus)[1]
           for c in range(y.shape[1])]
    return np.array(ads), np.sqrt(np.mean(np.square(ads), axis=0))


def test_allan_deviation_recovers_arw_and_bias_instability():
    # 3 h at 100 Hz, stationary base, through build → prepare → compiled step.
    arw, bi, tc = 0.14, 10.0, 30.0  # °/√h, °/h, s
    b = sensor(GyroConfig(arw_deg_per_sqrt_h=arw, bias_instability_deg_per_h=bi,
                              bias_correlation_time_s=tc), context(100.0, seed=7), "imu")
    y = np.degrees(drive(b, truth(), 3 * 3600 * 100, dt=0.01)) * 3600  # °/h
    taus = np.logspace(0, np.log10(3 * 3600 / 8), 40)
    per_axis, adev = oadev(y, 100.0, taus)
    # Angle random walk: σ(1 s) = N, with N in °/h·√s = 60·ARW[°/√h].
    np.testing.assert_allclose(per_axis[:, 0], arw * 60, rtol=0.10)
    # Bias instability: the floor of the curve once the white part N²/τ is taken out
    # (N read off the curve at 1 s), ≈ 0.664·B.
    white = adev[0] ** 2 * taus[0] / taus
    floor = np.sqrt(np.maximum(adev**2 - white, 0.0))[taus >= 10].max()
    assert floor == pytest.approx(FLICKER_FLOOR * bi, rel=0.10)


def test_allan_deviation_of_rate_random_walk():
    rrw = 3.0  # °/h/√h
    b = sensor(GyroConfig(rrw_deg_per_h_per_sqrt_h=rrw, rate_hz=1.0), context(1.0, seed=3),
                   "imu")
    y = np.degrees(drive(b, truth(), 24 * 3600, dt=1.0)) * 3600
    taus = np.array([10.0, 100.0])
    _, adev = oadev(y, 1.0, taus)
    np.testing.assert_allclose(adev, rrw / 60 * np.sqrt(taus / 3), rtol=0.10)


def test_white_noise_sigma_and_bias_terms():
    # Accelerometer: σ_d = VRW/√Δt; constant bias; run-to-run repeatability over seeds.
    cfg = AccelerometerConfig(vrw_ug_per_sqrt_hz=100.0, bias_ug=(50.0, -20.0, 0.0), rate_hz=400.0)
    y = once(cfg, truth(200000), plant_hz=400.0) - [0, 0, 9.80665]
    ug = 1e-6 * 9.80665
    np.testing.assert_allclose(y.std(axis=0), 100 * ug * math.sqrt(400), rtol=0.01)
    sigma_mean = 100 * ug * math.sqrt(400) / math.sqrt(len(y))
    np.testing.assert_allclose(y.mean(axis=0), np.array([50.0, -20.0, 0.0]) * ug,
                               atol=4 * sigma_mean)
    draws = np.array([once(GyroConfig(bias_repeatability_deg_per_h=5.0), truth(1),
                           seed=s)[0] for s in range(300)])
    assert np.degrees(draws.std()) * 3600 == pytest.approx(5.0, rel=0.10)


# -------------------------------------------------------------------------------------- kinematics
def random_attitudes(n, seed=0):
    rng = np.random.default_rng(seed)
    rpy = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi], (n, 3))
    q = rng.uniform(-np.pi, np.pi, (n, 3))
    return rpy, q


@pytest.mark.parametrize("mount", ["base", "dish"])
def test_stationary_accelerometer_measures_minus_g_for_any_attitude(mount):
    rpy, q = random_attitudes(50)
    f = once(AccelerometerConfig(mount=mount), truth(50, q=q, rpy=rpy))
    R = kin.rpy_matrix(rpy)  # world ← vehicle
    if mount == "dish":
        R = R @ kin.fkine(q)[:, :3, :3]
    expected = -np.einsum("nji,j->ni", R, G)  # R_sensor_world · (−g)
    np.testing.assert_allclose(f, expected, rtol=0, atol=1e-13)


def test_lever_arm_on_a_rotating_base():
    rng = np.random.default_rng(1)
    n = 20
    rpy, _ = random_attitudes(n, 1)
    omega, alpha = rng.normal(0, 1, (n, 3)), rng.normal(0, 2, (n, 3))
    accel = rng.normal(0, 3, (n, 3))
    r = np.array([0.5, -0.3, 1.2])
    f = once(AccelerometerConfig(lever_arm_m=tuple(r)),
             truth(n, rpy=rpy, omega=omega, alpha=alpha, accel=accel))
    Rt = np.swapaxes(kin.rpy_matrix(rpy), 1, 2)
    expected = (Rt @ (accel - G)[..., None])[..., 0] + np.cross(alpha, r) \
        + np.cross(omega, np.cross(omega, r))
    np.testing.assert_allclose(f, expected, rtol=0, atol=1e-12)


def test_dish_gyro_equals_kinematics():
    rng = np.random.default_rng(2)
    n = 40
    rpy, q = random_attitudes(n, 2)
    rpy_rate, qd = rng.normal(0, 0.5, (n, 3)), rng.normal(0, 1.0, (n, 3))
    omega_v = kin.euler_rates_to_body(rpy, rpy_rate)
    w = once(GyroConfig(mount="dish"), truth(n, q=q, qd=qd, rpy=rpy, omega=omega_v))
    R_world_dish = kin.total_transform(q, rpy)[:, :3, :3]
    world = kin.angular_velocity_world(q, qd, rpy, rpy_rate)
    np.testing.assert_allclose(w, (np.swapaxes(R_world_dish, 1, 2) @ world[..., None])[..., 0],
                               rtol=0, atol=1e-12)
    # and the relative part alone is kinematics.velocity's dish-frame rate
    w_rel = once(GyroConfig(mount="dish"), truth(n, q=q, qd=qd))
    np.testing.assert_allclose(w_rel, kin.velocity(q, qd)[0], rtol=0, atol=1e-12)
    base = once(GyroConfig(), truth(n, q=q, qd=qd, rpy=rpy, omega=omega_v))
    np.testing.assert_allclose(base, omega_v, rtol=0, atol=0)


def test_earth_rate_on_a_level_gyro():
    sc = scenario_from_dict({"site": {"latitude_deg": 45.0}})
    w = once(GyroConfig(earth_rate=True), truth(1, rpy=(0, 0, 0.3)), scenario=sc)[0]
    expected = kin.rpy_matrix([0, 0, 0.3]).T @ (7.292115e-5 * np.array([0, 1, 1]) / math.sqrt(2))
    np.testing.assert_allclose(w, expected, rtol=1e-12)


def test_dish_accelerometer_matches_differentiated_position():
    """General DH chain (non-zero a, d), moving vehicle and joints, a lever arm on the dish."""
    dh = kin.DHParams(a=np.array([0.1, 0.2, 0.05]), d=np.array([0.4, 0.1, -0.05]),
                      alpha=np.array([np.pi / 4, -np.pi / 2, np.pi / 2]),
                      offset=np.array([np.pi / 2, np.pi / 2, -np.pi / 4]))
    lever = np.array([0.3, -0.2, 0.5])  # dish frame

    def rpy(t): return np.stack([0.2 * np.sin(0.7 * t), 0.1 * np.cos(0.5 * t), 0.3 + 0.2 * t], -1)
    def rpy_rate(t): return np.stack([0.14 * np.cos(0.7 * t), -0.05 * np.sin(0.5 * t),
                                      0.2 + 0 * t], -1)
    def pos(t): return np.stack([np.sin(t), 0.5 * np.cos(0.3 * t), 0.2 * np.sin(2 * t)], -1)
    def acc(t): return np.stack([-np.sin(t), -0.045 * np.cos(0.3 * t), -0.8 * np.sin(2 * t)], -1)
    def q(t): return np.stack([0.5 * np.sin(1.1 * t), 0.3 * np.sin(0.9 * t) + 0.1,
                               0.8 + 0.2 * np.sin(1.3 * t)], -1)
    def qd(t): return np.stack([0.55 * np.cos(1.1 * t), 0.27 * np.cos(0.9 * t),
                                0.26 * np.cos(1.3 * t)], -1)
    def omega(t): return kin.euler_rates_to_body(rpy(t), rpy_rate(t))

    def sensor_world(t):
        T = kin.fkine(q(t), dh)
        p_vehicle = T[..., :3, 3] + T[..., :3, :3] @ lever
        return pos(t) + (kin.rpy_matrix(rpy(t)) @ p_vehicle[..., None])[..., 0]

    dt = 1e-4
    t = np.arange(20000) * dt
    h = 1e-5
    rows = truth(len(t), q=q(t), qd=qd(t), rpy=rpy(t), omega=omega(t),
                 alpha=(omega(t + h) - omega(t - h)) / (2 * h), accel=acc(t))
    b = sensor(AccelerometerConfig(mount="dish", lever_arm_m=tuple(lever),
                                                rate_hz=1e4), context(1e4, dh=dh), "acc")
    f = drive(b, rows, len(t), dt=dt)
    idx = np.arange(100, len(t), 997)
    tk, H = t[idx], 1e-3
    a_ref = (sensor_world(tk + H) - 2 * sensor_world(tk) + sensor_world(tk - H)) / H**2
    R = kin.rpy_matrix(rpy(tk)) @ kin.fkine(q(tk), dh)[..., :3, :3]
    f_ref = (np.swapaxes(R, 1, 2) @ (a_ref - G)[..., None])[..., 0]
    # q̈ is a backward difference over one sensor period: error ~ Δt/2·q⃛·|r| ≈ 2e-5 m/s²
    np.testing.assert_allclose(f[idx], f_ref, rtol=0, atol=1e-4)


# ------------------------------------------------------------------------------------- error terms
W = np.array([0.1, -0.2, 0.3])  # rad/s


def test_scale_factor_and_misalignment():
    y = once(GyroConfig(scale_factor_ppm=(100, -200, 300)), truth(1, omega=W))[0]
    np.testing.assert_allclose(y, W * (1 + np.array([100, -200, 300]) * 1e-6), rtol=1e-15)
    th = 2e-3
    y = once(GyroConfig(misalignment_mrad=(0, 0, 2)), truth(1, omega=W))[0]
    Rz = np.array([[math.cos(th), -math.sin(th), 0], [math.sin(th), math.cos(th), 0], [0, 0, 1]])
    np.testing.assert_allclose(y, Rz.T @ W, rtol=1e-14)
    m = ((0, 1, -2), (3, 0, 4), (-5, 6, 0))
    y = once(GyroConfig(misalignment_mrad=m), truth(1, omega=W))[0]
    np.testing.assert_allclose(y, (np.eye(3) + 1e-3 * np.array(m)) @ W, rtol=1e-14)


def test_saturation_and_quantisation():
    w = np.array([3.0, -3.0, 0.5])
    y = once(GyroConfig(range_deg_s=100.0), truth(1, omega=w))[0]
    np.testing.assert_array_equal(y, [100 * DEG, -100 * DEG, 0.5])
    res = 0.01 * DEG
    y = once(GyroConfig(resolution_deg_s=0.01), truth(1, omega=W))[0]
    np.testing.assert_allclose(y / res, np.round(W / res), rtol=0, atol=1e-9)
    assert np.all(np.abs(y - W) <= res / 2)
    y = once(AccelerometerConfig(range_g=0.5, resolution_ug=1000.0),
             truth(1))[0]
    np.testing.assert_allclose(y, [0, 0, 0.5 * 9.80665], atol=1e-15)


def test_bandwidth_step_response_time_constant():
    fc, rate = 5.0, 1000.0
    step = np.zeros((400, 3))
    step[100:] = 1.0
    y = once(GyroConfig(bandwidth_hz=fc, rate_hz=rate), truth(400, omega=step),
             plant_hz=rate)[:, 0]
    n = np.arange(300)
    a = math.exp(-2 * math.pi * fc / rate)
    np.testing.assert_array_equal(y[:100], 0.0)
    np.testing.assert_allclose(y[100:], 1 - a ** (n + 1), rtol=0, atol=1e-14)
    t63 = (np.argmax(y[100:] >= 1 - math.exp(-1)) + 1) / rate  # first sample past 63.2 %
    assert abs(t63 - 1 / (2 * math.pi * fc)) <= 1 / rate


@pytest.mark.parametrize("lat", [1, 3])
def test_latency_shifts_by_whole_samples(lat):
    rows = truth(300, omega=np.sin(np.arange(300)[:, None] * [0.05, 0.07, 0.11]))
    noise = {"arw_deg_per_sqrt_h": 0.5, "bias_instability_deg_per_h": 20.0}
    y0 = once(GyroConfig(**noise), rows)
    y = once(GyroConfig(latency_s=lat / 100.0, **noise), rows)
    np.testing.assert_array_equal(y[lat:], y0[:-lat])
    np.testing.assert_array_equal(y[:lat], np.broadcast_to(y0[0], (lat, 3)))


def test_encoder_quantisation_and_offset():
    rng = np.random.default_rng(4)
    q = rng.uniform(-7, 7, (500, 3))
    cpr = np.array([4096, 1000, 360])
    off = np.array([10.0, -35.5, 0.25])
    res = 2 * np.pi / cpr
    y = once(EncoderConfig(counts_per_rev=tuple(cpr), offset_deg=tuple(off)),
             truth(500, q=q))
    counts = y / res
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-9)
    err = q + np.radians(off) - y
    assert np.all(err >= -1e-12) and np.all(err < res + 1e-12)
    np.testing.assert_array_equal(y, np.floor((q + np.radians(off)) * (cpr / (2 * np.pi))) * res)
    yi = once(EncoderConfig(kind="incremental", counts_per_rev=tuple(cpr)),
              truth(500, q=q))
    np.testing.assert_array_equal(yi[0], 0.0)
    c = np.floor(q * (cpr / (2 * np.pi)))
    np.testing.assert_allclose(yi, (c - c[0]) * res, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------------------- compass
def test_compass_heading_of_vehicle_and_dish():
    rpy, q = random_attitudes(30, 5)
    y = once(CompassConfig(rate_hz=100), truth(30, rpy=rpy, q=q))
    np.testing.assert_allclose(y[:, 0], kin.wrap_angle(rpy[:, 2]), atol=1e-12)
    np.testing.assert_array_equal(y[:, 1], 1.0)
    y = once(CompassConfig(rate_hz=100, mount="dish"), truth(30, rpy=rpy, q=q))
    bs = kin.boresight(q, rpy)
    np.testing.assert_allclose(y[:, 0], np.arctan2(bs[:, 1], bs[:, 0]), atol=1e-12)


def test_compass_noise_and_dropouts():
    n = 100000
    cfg = CompassConfig(rate_hz=10, noise_deg=2.0, dropout_fraction=0.3, dropout_mean_s=2.0,
                        dropout_windows_s=((100.0, 200.0),))
    y = once(cfg, truth(n, rpy=(0, 0, 1.0)), plant_hz=10.0)
    t = np.arange(n) / 10.0
    valid = y[:, 1] == 1
    assert not valid[(t >= 100) & (t < 200)].any()
    out = valid[t >= 200]
    assert 1 - out.mean() == pytest.approx(0.3, abs=0.02)
    starts = np.flatnonzero(np.diff(out.astype(int)) == -1)
    ends = np.flatnonzero(np.diff(out.astype(int)) == 1)
    ends = ends[ends > starts[0]][:len(starts) - 1]
    assert np.mean(ends - starts[:len(ends)]) / 10.0 == pytest.approx(2.0, rel=0.1)
    assert np.degrees(np.std(y[valid, 0] - 1.0)) == pytest.approx(2.0, rel=0.02)
    held = np.flatnonzero(~valid[1:]) + 1  # a dropped sample holds the previous reading
    np.testing.assert_array_equal(y[held, 0], y[held - 1, 0])


# -------------------------------------------------------------------------------------------- runs
IMU = {"type": "gyro", "rate_hz": 100, "arw_deg_per_sqrt_h": 0.5,
       "bias_instability_deg_per_h": 20.0, "bias_correlation_time_s": 0.5,
       "rrw_deg_per_h_per_sqrt_h": 50.0, "mount": "dish"}


def run(sensors, seed=0, duration=2.0, **extra):
    return simulate(scenario_from_dict({"duration_s": duration, "seed": seed, "sensors": sensors,
                                        **extra}))


def test_gyro_at_100_hz_updates_every_10_plant_steps():
    res = run({"imu": IMU}, duration=1.0, rates={"plant_hz": 1000.0})
    g = res.signals["sensors.imu"]
    assert g.shape == (1000, 3)
    changed = np.flatnonzero(np.any(np.diff(g, axis=0) != 0, axis=1)) + 1
    np.testing.assert_array_equal(changed, np.arange(10, 1000, 10))


def test_runs_are_deterministic_and_streams_independent(monkeypatch):
    others = {"acc": {"type": "accelerometer", "vrw_ug_per_sqrt_hz": 80.0},
              "hdg": {"type": "compass", "noise_deg": 1.0, "dropout_fraction": 0.2}}
    a = run({"imu": IMU, **others}, seed=5)
    b = run({"imu": IMU, **others}, seed=5)
    for name in ("sensors.imu", "sensors.acc", "sensors.hdg"):
        np.testing.assert_array_equal(a.signals[name], b.signals[name])
    alone = run({"imu": IMU}, seed=5)
    more = run({"enc": {"type": "encoder"}, "imu2": IMU, "imu": IMU}, seed=5)
    np.testing.assert_array_equal(alone.signals["sensors.imu"], a.signals["sensors.imu"])
    np.testing.assert_array_equal(more.signals["sensors.imu"], a.signals["sensors.imu"])
    assert not np.array_equal(more.signals["sensors.imu2"], a.signals["sensors.imu"])
    assert not np.array_equal(run({"imu": IMU}, seed=6).signals["sensors.imu"],
                              a.signals["sensors.imu"])
    monkeypatch.setattr("workbench.sim.build.CHUNK_SECONDS", 0.137)
    c = run({"imu": IMU, **others}, seed=5)
    for name in ("sensors.imu", "sensors.acc", "sensors.hdg"):
        np.testing.assert_array_equal(c.signals[name], a.signals[name])


def test_offline_chunking_and_order():
    cfg = GyroConfig(**{k: v for k, v in IMU.items() if k != "type"})
    one = drive(sensor(cfg, context(1000.0), "g"), truth(), 5000, dt=1e-3)
    parts = drive(sensor(cfg, context(1000.0), "g"), truth(), 5000, dt=1e-3, chunk=333)
    np.testing.assert_array_equal(one, parts)
    b = sensor(cfg, context(1000.0), "g")
    with pytest.raises(RuntimeError, match="in order"):
        b.prepare(100, 50)
    with pytest.raises(RuntimeError, match="noise rows"):  # a chunk longer than it was made for
        b.prepare(0, 20_000)


# ------------------------------------------------------------------------------------------ config
@pytest.mark.parametrize("section, fragment", [
    ({"type": "gyro", "arw_deg_per_sqrt_hr": 0.1}, "sensors.imu.arw_deg_per_sqrt_hr: unknown key"),
    ({"type": "gyro", "arw_deg_per_sqrt_h": -0.1}, "sensors.imu.arw_deg_per_sqrt_h"),
    ({"type": "accelerometer", "vrw_ug_per_sqrt_hz": -1}, "sensors.imu.vrw_ug_per_sqrt_hz"),
    ({"type": "gyro", "mount": "mast"}, "sensors.imu."),  # config.py words this as a bad type
    ({"type": "gyro", "misalignment_mrad": [[1, 0, 0], [0, 0, 0], [0, 0, 0]]}, "diagonal"),
    ({"type": "encoder", "counts_per_rev": [0, 10, 10]}, "counts_per_rev"),
    ({"type": "compass", "dropout_fraction": 1.0}, "dropout_fraction"),
    ({"type": "compass", "dropout_windows_s": [[5, 2]]}, "start < end"),
    ({"type": "sonar"}, "unknown sensor 'sonar'"),
])
def test_config_errors(section, fragment):
    with pytest.raises(ConfigError) as exc:
        scenario_from_dict({"sensors": {"imu": section}})
    assert fragment in str(exc.value)


@pytest.mark.parametrize("section, fragment", [
    ({"type": "gyro", "rate_hz": 300.0}, "sensors.imu.rate_hz"),
    ({"type": "gyro", "rate_hz": 100.0, "latency_s": 0.015}, "sensors.imu.latency_s"),
    ({"type": "compass", "rate_hz": 10.0, "dropout_fraction": 0.9, "dropout_mean_s": 0.01},
     "sensors.imu.dropout_mean_s"),
])
def test_build_errors_name_the_key(section, fragment):
    with pytest.raises(WorkbenchError, match=fragment.replace(".", r"\.")):
        run({"imu": section}, duration=0.1)


def test_ahrs_noise_drift_bias_and_latency():
    """The AHRS output: truth delayed by the latency, turned by the bias rotation (tilt about the
    level axes, heading about the vertical; scipy's rotations as the reference), plus noise of
    the stated σ."""
    from scipy.spatial.transform import Rotation

    from workbench.scenario import scenario_from_dict

    base = {"duration_s": 60.0, "vehicle": {"profile": "ship", "heave_amp_m": 0.0}}
    exact = dict(base, sensors={"att": {"type": "ahrs", "rate_hz": 100.0, "latency_s": 0.03,
                                        "bias_deg": [0.1, -0.2, 0.3]}})
    r = simulate(scenario_from_dict(exact))
    out, rpy = r.signals["sensors.att"], r.vehicle_rpy
    k = np.arange(len(r.t))
    sample = k - k % 10  # held between 100 Hz samples
    delayed = np.maximum(sample - 30, 0)  # 3 samples of latency
    true = Rotation.from_euler("ZYX", rpy[delayed][:, ::-1])
    yaw = rpy[delayed, 2]
    tilt = np.radians([0.1, -0.2])  # about the level axes: the heading frame turned to world
    tilt_world = np.c_[np.cos(yaw) * tilt[0] - np.sin(yaw) * tilt[1],
                       np.sin(yaw) * tilt[0] + np.cos(yaw) * tilt[1], np.zeros_like(yaw)]
    heading = Rotation.from_rotvec([0.0, 0.0, np.radians(0.3)])  # about the vertical
    expect_rot = heading * Rotation.from_rotvec(tilt_world) * true
    expect = expect_rot.as_euler("ZYX")[:, ::-1]
    np.testing.assert_allclose(out[30:, :2], expect[30:, :2], atol=1e-12)
    np.testing.assert_allclose(kin.wrap_angle(out[30:, 2] - expect[30:, 2]), 0.0, atol=1e-12)
    assert np.abs(out[30:] - rpy[delayed][30:] - np.radians([0.1, -0.2, 0.3])).max() > 1e-4, \
        "on a rolling ship the bias rotation is not a constant added to the Euler angles"

    noisy = dict(base, sensors={"att": {"type": "ahrs", "rate_hz": 100.0, "noise_deg": 0.05,
                                        "heading_noise_deg": 0.2, "drift_deg": 0.0}})
    r = simulate(scenario_from_dict(noisy))
    err = np.degrees(r.signals["sensors.att"][::10] - r.vehicle_rpy[::10])
    err[:, 2] = (err[:, 2] + 180) % 360 - 180
    # the ship rolls ±25°: Euler-angle errors are the rotation's, not the datasheet's σ per axis;
    # their RMS over the record still comes within a few per cent of it (test_ahrs.py: exactly)
    np.testing.assert_allclose(np.std(err, axis=0), [0.05, 0.05, 0.2], rtol=0.08)


@pytest.mark.parametrize("knot", [1, 10, 7])
def test_the_compiled_noise_is_numpys_draws_of_the_three_terms(knot):
    """:func:`draw_noise` against the terms written out in numpy from the same streams: white
    ``σ·n + bias`` every sample; the Gauss–Markov recursion from its stationary start and the
    random walk from 0 at every ``knot``-th sample, linear in between; and chunked (the carried
    states, a chunk starting between knots) the same as one chunk."""
    from workbench.sensors._imu import draw_noise

    sw, phi, drive, sgm, step, bias = 0.3, 0.99, 0.05, 0.7, 0.02, np.array([1.0, -2.0, 0.5])
    m = 500
    knots = -(-m // knot) + 1  # the knots at and after the samples
    white = np.random.default_rng(7).spawn(3)[0].standard_normal((m, 3))
    u = np.random.default_rng(7).spawn(3)[1].standard_normal((knots + 1, 3))
    v = np.random.default_rng(7).spawn(3)[2].standard_normal((knots, 3))
    g = np.empty((knots, 3))
    g[0] = sgm * u[0]
    for n in range(1, knots):
        g[n] = phi * g[n - 1] + drive * u[n]
    r = np.vstack([np.zeros(3), np.cumsum(step * v, axis=0)])[:knots]
    j = np.arange(m)
    n, w = j // knot, (j % knot / knot)[:, None]
    expected = (sw * white + bias + g[n] + w * (g[n + 1] - g[n]) + r[n] + w * (r[n + 1] - r[n]))
    for cut in (m, 123):
        streams = np.random.default_rng(7).spawn(3)
        gm, rw, rows = np.zeros(6), np.zeros(6), np.empty((m, 3))
        draw_noise(*streams, sw, bias, phi, drive, sgm, True, gm, step, rw, knot, 0, rows[:cut])
        if cut < m:
            draw_noise(*streams, sw, bias, phi, drive, sgm, False, gm, step, rw, knot, cut,
                       rows[cut:])
        np.testing.assert_allclose(rows, expected, rtol=0, atol=1e-12)
    only_white = np.empty((m, 3))
    draw_noise(np.random.default_rng(7).spawn(3)[0], None, None, sw, bias, phi, drive, sgm, True,
               np.zeros(6), step, np.zeros(6), knot, 0, only_white)
    np.testing.assert_array_equal(only_white, sw * white + bias)
