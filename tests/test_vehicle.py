"""Tests of workbench.models.vehicle against independent references: finite differences of the sampled
motion, ω from the rotation matrices (ω^ = Rᵀ·Ṙ), FFT peaks, RMS over long windows, CSV round trips."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from workbench.errors import WorkbenchError
from workbench.models import vehicle as vh
from workbench.models.kinematics import rpy_matrix

RAD = math.radians
H = 1e-4  # FD step [s]: central-difference error ~ h²·f''' ≪ tolerance, rounding ~ eps/h


def recorded_csv(tmp_path, t=None, name="track.csv", extra_cols=True):
    """A smooth known motion written to CSV; returns (path, analytic functions)."""
    t = np.arange(0.0, 20.0 + 1e-9, 0.02) if t is None else t
    roll = lambda t: 0.2 * np.sin(0.7 * t)  # noqa: E731
    pitch = lambda t: 0.1 * np.cos(0.5 * t) - 0.05  # noqa: E731
    yaw = lambda t: 2.9 + 0.4 * t  # crosses +π and wraps in the file  # noqa: E731
    path = tmp_path / name
    with path.open("w") as fh:
        fh.write("t,roll,pitch,yaw" + (",x,y,z,note" if extra_cols else "") + "\n")
        for ti in map(float, t):
            y = math.atan2(math.sin(yaw(ti)), math.cos(yaw(ti)))
            row = f"{ti!r},{float(roll(ti))!r},{float(pitch(ti))!r},{y!r}"
            if extra_cols:
                row += f",{3 * ti!r},{math.sin(ti)!r},0.5,ok"
            fh.write(row + "\n")
    return path, (roll, pitch, yaw)


def motions(tmp_path):
    """(name, built motion, window) for every profile and a few seeds."""
    out = [("static", vh.build(vh.StaticVehicle(heading_deg=30, roll_deg=5, pitch_deg=-3),
                               np.random.default_rng(0)), (0.0, 10.0))]
    extra = [{"axis": "roll", "amp_deg": 3, "period_s": 2.5}, {"axis": "heave", "amp_m": 0.3,
                                                                "period_s": 3}]
    for seed in (0, 1, 2):
        out.append((f"ship{seed}", vh.build(vh.ShipVehicle(speed_m_s=6, heading_deg=45,
                                                           extra=extra),
                                            np.random.default_rng(seed)), (0.0, 60.0)))
        out.append((f"land{seed}", vh.build(vh.LandVehicle(), np.random.default_rng(seed)),
                    (0.0, 120.0)))
    path, _ = recorded_csv(tmp_path)
    out.append(("recorded", vh.build(vh.RecordedVehicle(file=path.name, time_offset_s=1.0),
                                     np.random.default_rng(0), base_dir=tmp_path), (0.0, 18.0)))
    return out


def fd(motion, t, field):
    """Central difference of a state field at t."""
    return (getattr(motion.sample(t + H), field) - getattr(motion.sample(t - H), field)) / (2 * H)


def fd_tol(motion, t, field):
    """Tolerance from the FD truncation error, estimated by the change between steps h and 2h."""
    coarse = (getattr(motion.sample(t + 2 * H), field)
              - getattr(motion.sample(t - 2 * H), field)) / (4 * H)
    return 2 * np.abs(coarse - fd(motion, t, field)) + 1e-7 * (1 + np.abs(coarse))


# ---------------------------------------------------------------- derivatives, all profiles
@pytest.mark.parametrize("pair", [("rpy", "rpy_rate"), ("rpy_rate", "rpy_acc"),
                                  ("omega_body", "alpha_body"), ("position_world", "velocity_world"),
                                  ("velocity_world", "accel_world")])
def test_rates_are_derivatives(tmp_path, pair):
    value, rate = pair
    for name, m, (t0, t1) in motions(tmp_path):
        # Many random times plus the ends, so turn boundaries and long windows are visited.
        t = np.concatenate([np.random.default_rng(7).uniform(t0 + 3 * H, t1 - 3 * H, 400),
                            [t0 + 3 * H, t1 - 3 * H]])
        d = fd(m, t, value)
        assert np.all(np.abs(d - getattr(m.sample(t), rate)) <= fd_tol(m, t, value) + 1e-6), name


def test_omega_body_from_rotation_matrices(tmp_path):
    for name, m, (t0, t1) in motions(tmp_path):
        t = np.random.default_rng(3).uniform(t0 + 1e-3, t1 - 1e-3, 200)
        R = rpy_matrix(m.sample(t).rpy)
        R_dot = (rpy_matrix(m.sample(t + 1e-5).rpy) - rpy_matrix(m.sample(t - 1e-5).rpy)) / 2e-5
        S = np.swapaxes(R, -1, -2) @ R_dot
        w = 0.5 * np.stack([S[:, 2, 1] - S[:, 1, 2], S[:, 0, 2] - S[:, 2, 0],
                            S[:, 1, 0] - S[:, 0, 1]], axis=-1)
        np.testing.assert_allclose(m.sample(t).omega_body, w, rtol=0, atol=2e-6, err_msg=name)


def test_state_shapes_and_read_only():
    s = vh.build(vh.ShipVehicle(), np.random.default_rng(0)).sample(np.arange(5) * 0.1)
    assert s.t.shape == (5,) and all(getattr(s, f).shape == (5, 3) for f in
                                     ("rpy", "rpy_rate", "rpy_acc", "omega_body", "alpha_body",
                                      "position_world", "velocity_world", "accel_world"))
    with pytest.raises(ValueError):
        s.rpy[0, 0] = 1.0


def test_static():
    s = vh.build({"profile": "static", "heading_deg": 90, "roll_deg": 2}, np.random.default_rng(0)
                 ).sample(np.linspace(0, 5, 7))
    np.testing.assert_allclose(s.rpy, np.tile([RAD(2), 0, 0], (7, 1)), atol=1e-15)
    assert not s.rpy_rate.any() and not s.omega_body.any() and not s.accel_world.any()


# ---------------------------------------------------------------- ship
def test_ship_amplitude_period_and_heading():
    cfg = vh.ShipVehicle(heading_deg=30, heave_amp_m=2.0, heave_period_s=9.0)
    m = vh.build(cfg, np.random.default_rng(5))
    dt, T = 0.05, 3600.0
    t = np.arange(0.0, T, dt)
    s = m.sample(t)
    yaw0 = math.pi / 2 - RAD(30)
    series = [s.rpy[:, 0], s.rpy[:, 1], s.rpy[:, 2] - yaw0, s.position_world[:, 2]]
    for x, amp, period in zip(series, [RAD(25), RAD(15), RAD(8), 2.0], [8.0, 6.0, 15.0, 9.0], strict=True):
        assert np.max(np.abs(x)) == pytest.approx(amp, rel=1e-3)
        f = np.fft.rfftfreq(t.size, dt)
        assert f[np.argmax(np.abs(np.fft.rfft(x)))] == pytest.approx(1 / period, abs=2 / T)
    assert np.mean(s.rpy[:, 2]) == pytest.approx(yaw0, abs=1e-3)


def test_ship_extra_components_bounded_by_sum_and_seen_in_spectrum():
    cfg = vh.parse({"profile": "ship", "extra": [{"axis": "roll", "amp_deg": 5, "period_s": 3},
                                                 {"axis": "heave", "amp_m": 0.5, "period_s": 4}]})
    dt, T = 0.05, 3000.0
    t = np.arange(0.0, T, dt)
    s = vh.build(cfg, np.random.default_rng(1)).sample(t)
    roll = s.rpy[:, 0]
    assert np.max(np.abs(roll)) <= RAD(30) + 1e-12
    assert np.max(np.abs(roll)) > 0.9 * RAD(30)  # the two tones align somewhere over 50 min
    spec = np.abs(np.fft.rfft(roll))
    f = np.fft.rfftfreq(t.size, dt)
    top2 = np.sort(f[np.argsort(spec)[-2:]])
    np.testing.assert_allclose(top2, [1 / 8, 1 / 3], atol=2 / T)
    assert np.max(np.abs(s.position_world[:, 2])) <= 2.0 + 1e-12


def test_ship_seeded():
    t = np.linspace(0, 30, 301)
    a, b, c = (vh.build(vh.ShipVehicle(), np.random.default_rng(seed)).sample(t)
               for seed in (11, 11, 12))
    assert np.array_equal(a.rpy, b.rpy) and np.array_equal(a.position_world, b.position_world)
    assert not np.allclose(a.rpy, c.rpy)


def test_ship_course_and_speed():
    s = vh.build(vh.ShipVehicle(heading_deg=90, speed_m_s=5), np.random.default_rng(0)
                 ).sample(np.array([0.0, 10.0]))
    np.testing.assert_allclose(s.position_world[1, :2] - s.position_world[0, :2], [50, 0],
                               atol=1e-9)  # heading 090 = due East


# ---------------------------------------------------------------- land
def test_land_turn_rate_bound_and_reached():
    t = np.arange(0.0, 120.0, 0.01)
    for seed in range(4):
        yaw_rate = vh.build(vh.LandVehicle(), np.random.default_rng(seed)).sample(t).rpy_rate[:, 2]
        assert RAD(10) * 0.75 <= np.max(np.abs(yaw_rate)) <= RAD(10) * (1 + 1e-12)
        narrow = vh.LandVehicle(max_turn_rate_deg_s=30, min_turn_rate_fraction=0.9)
        yaw_rate = vh.build(narrow, np.random.default_rng(seed)).sample(t).rpy_rate[:, 2]
        assert RAD(27) * 0.999 <= np.max(np.abs(yaw_rate)) <= RAD(30) * (1 + 1e-12)
        assert np.sum(np.diff((np.abs(yaw_rate) > RAD(1)).astype(int)) == 1) >= 2  # ≥ 2 turns


def test_land_turns_both_directions_and_centripetal():
    cfg = vh.LandVehicle(speed_m_s=12, roll_rms_deg=0, pitch_rms_deg=0, vertical_accel_rms_m_s2=0)
    s = vh.build(cfg, np.random.default_rng(2)).sample(np.arange(0.0, 1000.0, 0.05))
    r = s.rpy_rate[:, 2]
    assert r.max() > RAD(5) and r.min() < -RAD(5)
    np.testing.assert_allclose(np.linalg.norm(s.accel_world, axis=1), 12 * np.abs(r), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(s.velocity_world, axis=1), 12, rtol=1e-12)
    track = np.arctan2(s.velocity_world[:, 1], s.velocity_world[:, 0])
    np.testing.assert_allclose(np.exp(1j * track), np.exp(1j * s.rpy[:, 2]), atol=1e-9)


def test_land_vibration_rms():
    cfg = vh.LandVehicle(roll_rms_deg=1.5, pitch_rms_deg=0.8, vertical_accel_rms_m_s2=2.0,
                         vibration_low_hz=1.0, vibration_high_hz=8.0, max_turn_rate_deg_s=0)
    t = np.arange(0.0, 600.0, 0.01)
    for seed in (0, 1):
        s = vh.build(cfg, np.random.default_rng(seed)).sample(t)
        rms = lambda x: np.sqrt(np.mean(x ** 2))  # noqa: E731
        assert rms(s.rpy[:, 0]) == pytest.approx(RAD(1.5), rel=0.2)
        assert rms(s.rpy[:, 1]) == pytest.approx(RAD(0.8), rel=0.2)
        assert rms(s.accel_world[:, 2]) == pytest.approx(2.0, rel=0.2)
        f = np.fft.rfftfreq(t.size, 0.01)
        power = np.abs(np.fft.rfft(s.rpy[:, 0])) ** 2
        assert np.sum(power[(f >= 1.0) & (f <= 8.0)]) > 0.999 * np.sum(power)  # band-limited


def test_land_seeded_and_chunking_bit_for_bit():
    t = np.arange(0.0, 300.0, 0.01)
    cfg = vh.LandVehicle()
    a = vh.build(cfg, np.random.default_rng(9)).sample(t)
    m = vh.build(cfg, np.random.default_rng(9))
    chunks = [m.sample(c) for c in np.array_split(t, [1, 777, 5000, 5001, 29000])]
    for field in ("rpy", "rpy_rate", "rpy_acc", "omega_body", "alpha_body", "position_world",
                  "velocity_world", "accel_world"):
        assert np.array_equal(getattr(a, field), np.concatenate([getattr(c, field) for c in chunks]))
    assert not np.allclose(a.rpy, vh.build(cfg, np.random.default_rng(10)).sample(t).rpy)


def test_land_path_follows_heading():
    cfg = vh.LandVehicle(heading_deg=0, speed_m_s=10, max_turn_rate_deg_s=0)
    s = vh.build(cfg, np.random.default_rng(0)).sample(np.array([0.0, 50.0]))
    np.testing.assert_allclose(s.position_world[:, :2], [[0, 0], [0, 500]], atol=1e-9)  # North


def test_land_beyond_horizon_is_an_error():
    m = vh.build(vh.LandVehicle(horizon_s=100), np.random.default_rng(0))
    m.sample(np.array([99.0]))
    with pytest.raises(WorkbenchError, match="horizon_s"):
        m.sample(np.array([101.0]))


# ---------------------------------------------------------------- recorded
def test_recorded_round_trip(tmp_path):
    path, (roll, pitch, yaw) = recorded_csv(tmp_path)
    m = vh.build({"profile": "recorded", "file": "track.csv"}, np.random.default_rng(0),
                 base_dir=tmp_path)
    data = np.genfromtxt(path, delimiter=",", names=True, usecols=range(7))
    s = m.sample(data["t"])
    np.testing.assert_allclose(s.rpy[:, :2], np.stack([data["roll"], data["pitch"]], -1),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.angle(np.exp(1j * s.rpy[:, 2])), data["yaw"], atol=1e-12)
    np.testing.assert_allclose(s.position_world, np.stack([data["x"], data["y"], data["z"]], -1),
                               atol=1e-12)
    assert np.all(np.abs(np.diff(s.rpy[:, 2])) < 0.1)  # unwrapped across ±π
    # Between the knots, the spline derivative is the analytic derivative up to spline error.
    t = np.linspace(1.0, 19.0, 997)
    s = m.sample(t)
    ref = np.stack([0.2 * 0.7 * np.cos(0.7 * t), -0.1 * 0.5 * np.sin(0.5 * t),
                    np.full_like(t, 0.4)], -1)
    np.testing.assert_allclose(s.rpy_rate, ref, atol=1e-6)
    np.testing.assert_allclose(s.rpy[:, :2], np.stack([roll(t), pitch(t)], -1), atol=1e-8)
    np.testing.assert_allclose(s.rpy[:, 2], yaw(t), atol=1e-8)  # unwrapped from the first sample


def test_recorded_time_offset_and_span(tmp_path):
    path, (roll, _, _) = recorded_csv(tmp_path, extra_cols=False)
    m = vh.build(vh.RecordedVehicle(file=str(path), time_offset_s=5.0), np.random.default_rng(0))
    s = m.sample(np.array([0.0, 15.0]))
    np.testing.assert_allclose(s.rpy[:, 0], roll(np.array([5.0, 20.0])), atol=1e-8)
    assert not s.position_world.any()  # no x,y,z columns
    with pytest.raises(WorkbenchError, match=r"track\.csv.*t = 15\.5"):
        m.sample(np.array([1.0, 15.5]))


@pytest.mark.parametrize("edit, match", [
    (lambda L: [L[0].replace("pitch", "pich")] + L[1:], r"track\.csv.*pitch"),
    (lambda L: L[:4] + [L[5], L[4]] + L[6:], r"track\.csv: line 6, column 't'"),
    (lambda L: L[:9] + [L[9].replace(L[9].split(",")[3], "nan")] + L[10:], r"line 10, column 'yaw'"),
    (lambda L: L[:2] + [L[2].replace(L[2].split(",")[1], "abc")] + L[3:], r"line 3, column 'roll'"),
    (lambda L: L[:1], r"no data rows"),
    (lambda L: L[:2], r"at least 2 samples"),
])
def test_recorded_bad_files(tmp_path, edit, match):
    path, _ = recorded_csv(tmp_path, extra_cols=False)
    path.write_text("\n".join(edit(path.read_text().splitlines())) + "\n")
    with pytest.raises(WorkbenchError, match=match):
        vh.build(vh.RecordedVehicle(file="track.csv"), np.random.default_rng(0), base_dir=tmp_path)


def test_recorded_missing_file_and_format(tmp_path):
    with pytest.raises(WorkbenchError, match="nope.csv.*not found"):
        vh.build(vh.RecordedVehicle(file="nope.csv"), np.random.default_rng(0), base_dir=tmp_path)
    with pytest.raises(WorkbenchError, match="unsupported"):
        vh.build(vh.RecordedVehicle(file="log.xyz"), np.random.default_rng(0), base_dir=tmp_path)


# ---------------------------------------------------------------- config
@pytest.mark.parametrize("data", [
    {"profile": "ship", "roll_amp": 25},  # unknown key (unit suffix forgotten)
    {"profile": "ship", "roll_amp_deg": "big"},  # wrong type
    {"profile": "ship", "roll_period_s": -8},  # negative period
    {"profile": "ship", "extra": [{"axis": "heave", "amp_deg": 1, "period_s": 3}]},  # wrong unit key
    {"profile": "ship", "extra": [{"axis": "sway", "amp_m": 1, "period_s": 3}]},  # unknown axis
    {"profile": "ship", "pitch_amp_deg": 60, "extra": [{"axis": "pitch", "amp_deg": 40,
                                                        "period_s": 3}]},  # gimbal lock
    {"profile": "land", "vibration_low_hz": 5, "vibration_high_hz": 2},
    {"profile": "land", "turn_gap_s": 0},
    {"profile": "land", "vibration_tones": 2.5},
    {"profile": "static", "heading_deg": float("nan")},
    {"profile": "recorded"},  # file is required
    {"profile": "boat"},
])
def test_config_errors(data):
    with pytest.raises(ValidationError):
        vh.parse(data)


def test_config_frozen_and_defaults():
    cfg = vh.parse({"profile": "ship"})
    assert (cfg.roll_amp_deg, cfg.roll_period_s, cfg.pitch_amp_deg, cfg.pitch_period_s,
            cfg.yaw_amp_deg, cfg.yaw_period_s) == (25, 8, 15, 6, 8, 15)
    with pytest.raises(ValidationError):
        cfg.roll_amp_deg = 3
    assert vh.parse({"profile": "land"}).max_turn_rate_deg_s == 10  # 0.27 g at 15 m/s


def test_the_plant_step_grid_is_the_motion_at_those_times_and_chunking_free(tmp_path):
    """``evaluate_grid`` (the wave profiles turn their phases step by step between exact knots)
    against the direct evaluation at ``k·dt`` (to 1e-12 of the field's size), and bit for bit the
    same however the steps are split (a split inside a knot interval and one on a knot)."""
    dt, k0, n = 1e-3, 3 * vh.GRID_KNOT - 77, 4 * vh.GRID_KNOT + 5
    for name, motion, _ in motions(tmp_path):
        direct = motion.evaluate((k0 + np.arange(n)) * dt)
        grid = motion.evaluate_grid(k0, n, dt)
        for a, b in zip(direct, grid, strict=True):
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * (1 + np.max(np.abs(a))),
                                       err_msg=name)
        for cut in (500, 77 + vh.GRID_KNOT):
            parts = zip(motion.evaluate_grid(k0, cut, dt), motion.evaluate_grid(k0 + cut, n - cut, dt),
                        strict=True)
            for whole, (a, b) in zip(grid, parts, strict=True):
                np.testing.assert_array_equal(np.concatenate([a, b]), whole, err_msg=name)


@pytest.mark.parametrize("profile", ["ship", "land"])
def test_rows_one_pass_equals_the_grid_and_body_rates(profile):
    """``WaveMotion.rows`` (one pass) gives the bits of the generic path — the grid samples
    packed with :func:`body_rates` — and the trigonometry is libm's of the same angles."""
    from workbench.models.vehicle import (
        ROW_ALPHA,
        ROW_MEAN_ALPHA,
        ROW_OMEGA,
        ROW_RPY,
        ROW_TRIG,
        ROW_WIDTH,
        VehicleMotion,
        body_rates,
    )

    cfg = {"profile": profile, "speed_m_s": 9.0}
    motion = vh.build(cfg, np.random.default_rng(4))
    k0, n, dt = 3000, 2500, 1e-3
    fused, generic = np.full((n, ROW_WIDTH), np.nan), np.full((n, ROW_WIDTH), np.nan)
    motion.rows(k0, n, dt, fused)
    VehicleMotion.rows(motion, k0, n, dt, generic)
    assert np.array_equal(fused, generic)
    rpy, rate, acc = motion.evaluate_grid(k0, n + 1, dt)[:3]
    w, a = zip(*(body_rates(*rpy[j, :2], *rate[j], *acc[j]) for j in (0, 1, n - 1, n)),
               strict=True)
    np.testing.assert_array_equal(fused[[0, 1, n - 1], ROW_OMEGA:ROW_OMEGA + 3],
                                  np.array(w)[:3])
    np.testing.assert_array_equal(fused[0, ROW_ALPHA:ROW_ALPHA + 3], a[0])
    np.testing.assert_allclose(fused[n - 1, ROW_MEAN_ALPHA:ROW_MEAN_ALPHA + 3],
                               (np.array(w[3]) - np.array(w[2])) / dt, rtol=0, atol=0)
    r = fused[:, ROW_RPY:ROW_RPY + 3]
    trig = fused[:, ROW_TRIG:ROW_TRIG + 6]
    np.testing.assert_allclose(trig[:, 0::2], np.sin(r), rtol=0, atol=1e-15)
    np.testing.assert_allclose(trig[:, 1::2], np.cos(r), rtol=0, atol=1e-15)
    # chunked: the same rows
    part = np.empty((n, ROW_WIDTH))
    motion.rows(k0, 1000, dt, part[:1000])
    motion.rows(k0 + 1000, n - 1000, dt, part[1000:])
    assert np.array_equal(part, fused)
