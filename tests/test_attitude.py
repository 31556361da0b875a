"""Attitude estimators (attitude-ekf, mahony), orientation metrics and IMU CSV import.

References are independent of the code under test: closed forms for the metrics, and simulated
IMU records whose truth is integrated with scipy's ``Rotation`` from a known angular velocity.
"""

from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from estimators.attitude import (
    EkfParams,
    bench_attitude,
    ekf_attitude,
    mahony_attitude,
    run_attitude,
    tilt_quaternion,
)
from workbench.errors import ParameterError, WorkbenchError
from workbench.io.imu import read_imu_csv
from workbench.scoring.orientation import error_angles, error_quaternion, orientation_errors

G = 9.80665
DEG = np.pi / 180
REAL = Path(__file__).resolve().parent / "data" / "imu-slow-rotation-with-breaks.csv.gz"


# ----------------------------------------------------------------------------------------------
# a simulated IMU with known truth


def wxyz(r: Rotation) -> np.ndarray:
    return r.as_quat(scalar_first=True)


def simulate(t, w_body, q0: Rotation, *, bias=(0, 0, 0), bias_rw=0.0, gyro_noise=0.0,
             accel_noise=0.0, accel_world=None, seed=0):
    """Truth q_k = q_{k-1} ⊗ Exp(w_k Δt_k) (the gyro sample k is the mean rate over the step).

    Returns t, gyro, accel, q_true (n, 4), bias (n, 3). Noise densities per √Hz.
    """
    rng = np.random.default_rng(seed)
    n = len(t)
    dt = np.diff(t, prepend=t[0] - (t[1] - t[0]))
    steps = Rotation.from_rotvec(w_body[1:] * dt[1:, None])
    q = np.empty((n, 4))
    cur = q0
    q[0] = cur.as_quat()
    for k in range(1, n):
        cur = cur * steps[k - 1]
        q[k] = cur.as_quat()
    rot = Rotation.from_quat(q)
    b = np.asarray(bias, float) + np.cumsum(
        rng.normal(0.0, 1.0, (n, 3)) * bias_rw * np.sqrt(dt)[:, None], axis=0)
    gyro = w_body + b + rng.normal(0.0, 1.0, (n, 3)) * gyro_noise / np.sqrt(dt)[:, None]
    f_world = np.tile([0.0, 0.0, G], (n, 1))
    if accel_world is not None:
        f_world = f_world + accel_world
    accel = rot.inv().apply(f_world) + \
        rng.normal(0.0, 1.0, (n, 3)) * accel_noise / np.sqrt(dt)[:, None]
    return t, gyro, accel, np.roll(q, 1, axis=1), b


def smooth_rate(t, amp_deg, seed, start=0.0):
    """A smooth body rate: three incommensurate sines per axis, zero before ``start``."""
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.05, 0.4, (3, 3))
    ph = rng.uniform(0, 2 * np.pi, (3, 3))
    w = np.stack([np.sin(2 * np.pi * f[i][None, :] * t[:, None] + ph[i]).sum(1)
                  for i in range(3)], axis=1) * amp_deg * DEG / 1.7
    ramp = np.clip((t - start) / 1.0, 0.0, 1.0)
    return w * ramp[:, None]


def inclination_deg(q_est, q_ref):
    return np.degrees(error_angles(error_quaternion(q_est, q_ref))["inclination"])


# ----------------------------------------------------------------------------------------------
# orientation metrics against closed forms


@settings(max_examples=50, deadline=None)
@given(alpha=st.floats(-3.1, 3.1), beta=st.floats(-3.1, 3.1), seed=st.integers(0, 2 ** 31))
def test_metric_heading_then_tilt_closed_form(alpha, beta, seed):
    # q_e = Rz(α) ⊗ R_h(β) (h horizontal): w² + z² = cos²(β/2) → inclination |β|, heading |α|
    h = Rotation.from_euler("z", np.random.default_rng(seed).uniform(0, 2 * np.pi)).apply([1, 0, 0])
    q_e = Rotation.from_euler("z", alpha) * Rotation.from_rotvec(beta * h)
    q_ref = Rotation.random(random_state=seed)
    ang = error_angles(error_quaternion(wxyz(q_e * q_ref), wxyz(q_ref)))
    assert ang["inclination"][0] == pytest.approx(abs(beta), abs=1e-7)
    assert ang["heading"][0] == pytest.approx(abs(alpha), abs=1e-7)


@pytest.mark.parametrize("angle_deg", [0.5, 10.0, 90.0, 179.0])
def test_metric_pure_heading_and_pure_tilt(angle_deg):
    a = angle_deg * DEG
    q_ref = Rotation.random(5, random_state=1)
    heading = orientation_errors(wxyz(Rotation.from_euler("z", a) * q_ref), wxyz(q_ref))
    assert heading["inclination_rmse_deg"] == pytest.approx(0.0, abs=1e-6)
    assert heading["heading_rmse_deg"] == pytest.approx(angle_deg, rel=1e-9)
    assert heading["total_rmse_deg"] == pytest.approx(angle_deg, rel=1e-9)
    tilt = orientation_errors(wxyz(Rotation.from_rotvec([a * 0.6, a * 0.8, 0]) * q_ref),
                              wxyz(q_ref))
    assert tilt["heading_rmse_deg"] == pytest.approx(0.0, abs=1e-6)
    assert tilt["inclination_rmse_deg"] == pytest.approx(angle_deg, rel=1e-9)
    assert tilt["total_rmse_deg"] == pytest.approx(angle_deg, rel=1e-9)


def test_metric_counts_valid_finite_samples_only():
    q_ref = Rotation.random(6, random_state=2)
    errs = np.array([1.0, 2.0, 3.0, 4.0, 50.0, 60.0])  # tilt errors in degrees
    q_est = Rotation.from_rotvec(np.outer(errs * DEG, [1, 0, 0])) * q_ref
    ref = wxyz(q_ref)
    ref[3] = np.nan  # lost reference
    valid = np.array([1, 1, 1, 1, 0, 0], bool)  # the last two are not counted
    out = orientation_errors(wxyz(q_est), ref, valid)
    assert out["samples"] == 3
    assert out["inclination_rmse_deg"] == pytest.approx(np.sqrt(np.mean(errs[:3] ** 2)))
    # a constant heading offset only shows in heading/total, and align_heading removes it
    off = wxyz(Rotation.from_euler("z", 30 * DEG) * Rotation.from_quat(q_est.as_quat()))
    raw = orientation_errors(off, ref, valid)
    aligned = orientation_errors(off, ref, valid, align_heading=True)
    assert raw["inclination_rmse_deg"] == pytest.approx(out["inclination_rmse_deg"])
    assert raw["heading_rmse_deg"] == pytest.approx(30.0, abs=0.1)
    assert aligned["heading_rmse_deg"] < 0.1
    assert orientation_errors(off, ref, np.zeros(6, bool))["samples"] == 0


# ----------------------------------------------------------------------------------------------
# tilt from a stationary accelerometer


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2 ** 31))
def test_tilt_initialisation_exact_for_any_attitude(seed):
    r = Rotation.random(random_state=seed)
    f = r.inv().apply([0, 0, G])
    q0 = tilt_quaternion(f)
    up = Rotation.from_quat(q0[0], scalar_first=True).inv().apply([0, 0, 1])
    assert np.arctan2(np.linalg.norm(np.cross(up, f)), up @ f) < 1e-12  # same gravity direction
    assert inclination_deg(q0, wxyz(r))[0] < 1e-5  # (acos near 1 limits the metric's precision)
    yaw = Rotation.from_quat(q0[0], scalar_first=True).as_euler("ZYX")[0]
    assert abs(yaw) < 1e-9 or abs(abs(yaw) - np.pi) < 1e-9  # heading 0 (ZYX yaw)


@pytest.mark.parametrize("name", ["attitude-ekf", "mahony"])
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_stationary_filters_converge_to_exact_tilt(name, seed):
    r = Rotation.random(random_state=seed) if seed else Rotation.from_euler("x", 179 * DEG)
    t = np.arange(0, 60, 0.01)
    # a constant gyro bias and a misleading start: the first 0.1 s show a tilt 5° off
    _, gyro, accel, q_true, _ = simulate(t, np.zeros((len(t), 3)), r, bias=[0.3 * DEG, -0.2 * DEG,
                                                                           0.1 * DEG])
    wrong = (Rotation.from_rotvec([5 * DEG, 0, 0]) * r).inv().apply([0, 0, G])
    accel[t < 0.1] = wrong
    q, _ = run_attitude(name, t, gyro, accel)
    assert inclination_deg(q[-1:], q_true[-1:])[0] < 1e-3


# ----------------------------------------------------------------------------------------------
# synthetic rotation with known truth


def rotation_case(seed, rest=10.0, duration=70.0, fs=200.0):
    rng = np.random.default_rng(seed)
    dt = (1 + rng.uniform(-0.2, 0.2, int(duration * fs))) / fs  # jittered sampling
    t = np.cumsum(dt)
    w = smooth_rate(t, 60.0, seed, start=rest)
    bias = np.array([0.4, -0.3, 0.25]) * DEG
    q0 = Rotation.from_euler("ZYX", [0.0, 0.2, -0.3])
    return simulate(t, w, q0, bias=bias, gyro_noise=0.007 * DEG, accel_noise=250e-6 * G,
                    seed=seed) + (t >= rest + 1.0,)


@pytest.mark.parametrize("seed", [0, 1])
def test_synthetic_rotation_accuracy_and_bias(seed):
    t, gyro, accel, q_true, bias, moving = rotation_case(seed)
    ekf = ekf_attitude(t, gyro, accel)
    mah = mahony_attitude(t, gyro, accel)
    e_ekf = orientation_errors(ekf.q, q_true, moving)["inclination_rmse_deg"]
    e_mah = orientation_errors(mah.q, q_true, moving)["inclination_rmse_deg"]
    assert e_ekf < 0.1
    assert e_mah < 0.5
    # the EKF's bias estimate converges to the true (constant) bias, all three axes
    assert np.all(np.abs(ekf.bias[-1] - bias[-1]) < 0.01 * DEG)
    assert np.all(np.sqrt(ekf.cov_diag[-1, 3:]) < 0.02 * DEG)


@pytest.mark.slow
def test_bias_converges_in_motion_without_rest():
    # no rest at all: the bias is observable only through the accelerometer as the sensor turns;
    # the defaults allow for 1.5 % gyro scale error, so this is slower than at rest
    t, gyro, accel, q_true, bias, moving = rotation_case(3, rest=0.0, duration=240.0)
    res = ekf_attitude(t, gyro, accel)
    err = np.abs(res.bias - bias)
    sd = np.sqrt(res.cov_diag[:, 3:])
    assert np.all(err[-1] < 0.25 * err[0])
    assert np.all(err[-1] < 3 * sd[-1]) and np.all(sd[-1] < 0.25 * sd[0])
    assert orientation_errors(res.q, q_true, moving)["inclination_rmse_deg"] < 0.5


def test_heading_aiding_hook():
    t, gyro, accel, q_true, _, moving = rotation_case(4)
    yaw = Rotation.from_quat(q_true, scalar_first=True).as_euler("ZYX")[:, 0]
    heading = np.where(np.arange(len(t)) % 20 == 0, yaw, np.nan)  # a 10 Hz compass
    off = Rotation.from_euler("z", 40 * DEG)  # the unaided filter starts at heading 0
    true_shifted = wxyz(off * Rotation.from_quat(q_true, scalar_first=True))
    plain = orientation_errors(ekf_attitude(t, gyro, accel).q, true_shifted, moving)
    yaw_shifted = Rotation.from_quat(true_shifted, scalar_first=True).as_euler("ZYX")[:, 0]
    aided = ekf_attitude(t, gyro, accel, heading=np.where(np.isnan(heading), np.nan, yaw_shifted))
    err = orientation_errors(aided.q, true_shifted, moving)
    assert plain["heading_rmse_deg"] > 30.0
    assert err["heading_rmse_deg"] < 1.0 and err["inclination_rmse_deg"] < 0.2


# ----------------------------------------------------------------------------------------------
# covariance consistency (NEES) on a linear-ish case


@pytest.mark.slow
def test_ekf_nees_consistent_over_monte_carlo():
    fs, duration, seeds = 100.0, 40.0, 40
    t = np.arange(0.0, duration, 1 / fs)
    p = EkfParams(gyro_scale_error=0.0, reject_disturbances=False, rest_detection=False,
                  gyro_bias_rw=2e-4)
    stride = 200
    nees = []
    for seed in range(seeds):
        rng = np.random.default_rng(100 + seed)
        w = smooth_rate(t, 5.0, seed)  # small motion: the linearisation is good
        q0 = Rotation.from_euler("ZYX", [0.0, *rng.uniform(-0.3, 0.3, 2)])  # heading 0
        _, gyro, accel, q_true, b = simulate(
            t, w, q0, bias=rng.normal(0, p.gyro_bias_init, 3), bias_rw=p.gyro_bias_rw,
            gyro_noise=p.gyro_noise, accel_noise=p.accel_noise, seed=seed)
        res = ekf_attitude(t, gyro, accel, p, cov_stride=stride)
        late = t[res.cov_index] >= 10.0  # after the initial tilt prior is forgotten
        k, cov = res.cov_index[late], res.cov[late]
        # error state of the filter: q_true = Exp(δθ) ⊗ q_est (world frame), δb = b − b_est
        dtheta = (Rotation.from_quat(q_true[k], scalar_first=True) *
                  Rotation.from_quat(res.q[k], scalar_first=True).inv()).as_rotvec()
        e = np.hstack([dtheta, b[k] - res.bias[k]])
        nees.append(np.einsum("ki,kij,kj->k", e, np.linalg.inv(cov), e))
    nees = np.array(nees)
    anees = nees.mean(axis=0)  # average over seeds, per time
    lo, hi = chi2.ppf([0.025, 0.975], 6 * seeds) / seeds
    assert lo < anees.mean() < hi
    assert np.mean((anees > lo) & (anees < hi)) >= 0.85


# ----------------------------------------------------------------------------------------------
# rejection of non-gravity accelerations


def test_acceleration_bursts_are_rejected():
    fs = 200.0
    t = np.arange(0.0, 80.0, 1 / fs)
    w = smooth_rate(t, 10.0, 7, start=5.0)
    burst = np.zeros((len(t), 3))
    for start in np.arange(10.0, 75.0, 10.0):  # 3 m/s² for 1 s, horizontal, changing direction
        on = (t >= start) & (t < start + 1.0)
        burst[on] = 3.0 * np.array([np.cos(start), np.sin(start), 0.0])
    _, gyro, accel, q_true, _ = simulate(t, w, Rotation.from_euler("ZYX", [0, 0.1, 0.2]),
                                         bias=[0.2 * DEG, 0.1 * DEG, -0.1 * DEG],
                                         gyro_noise=0.01 * DEG, accel_noise=300e-6 * G,
                                         accel_world=burst, seed=7)
    with_rejection = inclination_deg(run_attitude("attitude-ekf", t, gyro, accel)[0], q_true)
    without = inclination_deg(run_attitude("attitude-ekf", t, gyro, accel,
                                           {"reject_disturbances": False})[0], q_true)
    bound = 1.0
    assert with_rejection[t > 2].max() < bound
    assert without[t > 2].max() > 3 * bound


# ----------------------------------------------------------------------------------------------
# the real recording (BROAD trial 05, CC BY 4.0; see tests/data/README.md)


def test_real_recording_beats_madgwick(record_property):
    rec = read_imu_csv(REAL)
    assert rec.q_ref is not None and rec.valid is not None
    out = {}
    for name in ("attitude-ekf", "mahony"):
        q, _ = run_attitude(name, rec.t, rec.gyro, rec.accel)  # defaults, not fitted
        out[name] = orientation_errors(q, rec.q_ref, rec.valid)
        for key in ("inclination_rmse_deg", "heading_rmse_deg", "total_rmse_deg"):
            record_property(f"{name}.{key}", round(out[name][key], 4))
    print("\nreal recording:", {n: {k: round(v, 3) for k, v in e.items()} for n, e in out.items()})
    assert out["attitude-ekf"]["samples"] == 29132
    assert out["attitude-ekf"]["inclination_rmse_deg"] < 0.55  # Madgwick's published figure
    # the README's Mahony figure (pip ahrs 0.4, default gains: 0.53°) cross-checks both our
    # Mahony and the BROAD metric
    assert out["mahony"]["inclination_rmse_deg"] == pytest.approx(0.53, abs=0.02)


# ----------------------------------------------------------------------------------------------
# CSV import and input errors

HEADER = "t,gx,gy,gz,ax,ay,az,qw,qx,qy,qz,valid"


def write(path, lines, gz=False):
    text = "\n".join(lines) + "\n"
    if gz:
        with gzip.open(path, "wt") as fh:
            fh.write(text)
    else:
        path.write_text(text)
    return path


def test_read_imu_csv_roundtrip(tmp_path):
    rows = [HEADER, "0.00,0.1,0.2,0.3,0,0,9.8,nan,nan,nan,nan,0",
            "0.01,0.1,0.2,0.3,0,0,9.8,1,0,0,0,1", "0.02,0.1,0.2,0.3,0,0.1,9.8,0.6,0.8,0,0,1"]
    rec = read_imu_csv(write(tmp_path / "imu.csv.gz", rows, gz=True))
    assert rec.gyro.shape == (3, 3) and rec.accel[2, 1] == 0.1
    assert np.isnan(rec.q_ref[0]).all() and rec.q_ref[2, 1] == 0.8
    assert rec.valid.tolist() == [False, True, True]
    bare = read_imu_csv(write(tmp_path / "bare.csv", ["t,gx,gy,gz,ax,ay,az", "0,0,0,0,0,0,9.8"]))
    assert bare.q_ref is None and bare.valid is None


@pytest.mark.parametrize("rows, match", [
    (["t,gx,gy,ax,ay,az", "0,0,0,0,0,9.8"], "missing column 'gz'"),
    ([HEADER, "0.0,0,0,0,0,0,9.8,1,0,0,0,1", "0.02,0,0,0,0,0,9.8,1,0,0,0,1",
      "0.01,0,0,0,0,0,9.8,1,0,0,0,1"], r"line 4, column 't'.*time does not increase"),
    ([HEADER, "0.0,0,0,0,0,0,9.8,1,0,0,0,1", "0.01,0,nan,0,0,0,9.8,1,0,0,0,1"],
     r"line 3, column 'gy'.*not finite"),
    ([HEADER, "0.0,0,0,0,0,0,9.8,1,0,0,0,1", "0.01,0,x,0,0,0,9.8,1,0,0,0,1"],
     r"line 3, column 'gy'"),
    (["t,gx,gy,gz,ax,ay,az,qw,qx,qy", "0,0,0,0,0,0,9.8,1,0,0"], "missing column 'qz'"),
])
def test_read_imu_csv_errors_name_line_and_column(tmp_path, rows, match):
    with pytest.raises(WorkbenchError, match=match) as info:
        read_imu_csv(write(tmp_path / "bad.csv", rows))
    assert "\n" not in str(info.value)


def test_estimator_input_errors():
    t = np.arange(10) * 0.01
    gyro, accel = np.zeros((10, 3)), np.tile([0, 0, G], (10, 1))
    with pytest.raises(WorkbenchError, match="unknown attitude estimator 'madgwick'"):
        run_attitude("madgwick", t, gyro, accel)
    with pytest.raises(ParameterError, match="unknown parameter 'kp'"):
        run_attitude("attitude-ekf", t, gyro, accel, {"kp": 1.0})
    with pytest.raises(ParameterError, match="gyro_noise"):
        EkfParams(gyro_noise=-1.0)
    with pytest.raises(WorkbenchError, match="strictly increasing"):
        run_attitude("mahony", t[::-1], gyro, accel)
    bad = gyro.copy()
    bad[4, 1] = np.nan
    with pytest.raises(WorkbenchError, match="gyro is not finite at sample 4"):
        run_attitude("attitude-ekf", t, bad, accel)


def test_bench_attitude_runs():
    # a smoke test: speed is measured by `workbench bench`, never asserted in a test
    assert bench_attitude("attitude-ekf", n=2000, repeats=1) > 0


def test_qexp_series_matches_sine_and_cosine():
    """The small-angle branch of ``_qexp`` against numpy's sine and cosine of the half angle, on
    both sides of its switch-over and down to a gyro step's 10⁻⁸ rad."""
    from estimators.attitude.quaternion import SERIES_ANGLE, _qexp

    rng = np.random.default_rng(3)
    for angle in np.concatenate([np.geomspace(1e-12, 0.05, 400), [SERIES_ANGLE * (1 - 1e-12)]]):
        axis = rng.standard_normal(3)
        v = angle * axis / np.linalg.norm(axis)
        a = np.linalg.norm(v)
        ref = np.concatenate([[np.cos(a / 2)], np.sin(a / 2) / a * v])
        np.testing.assert_allclose(_qexp(*v), ref, rtol=4e-16, atol=1e-300)
