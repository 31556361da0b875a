"""attitude-ekf on the ten BROAD development trials (tests/data), against independent references.

- The fast path's steps against readable textbook formulas (numpy, written out here): the
  second-order Butterworth against scipy's design, the prediction against F P Fᵀ + Q, the tilt
  update (full and attitude-only) against the Joseph form, the bias in motion against scipy's
  ``lfilter`` and a least-mean-squares step.
- The benchmark: the third-party references (VQF, Madgwick) reproduce their published figures
  on the shipped trials (so the harness and the metric are BROAD's), and attitude-ekf is held to
  bounds taken from VQF's published figures — never to its own output.
- The known defect of the rest detector: a steady level yaw turn is motion, not bias.

The ten trials run once per session (module fixture).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter
from scipy.spatial.transform import Rotation

from estimators.attitude import EkfParams, ekf_attitude
from estimators.attitude.ekf_steps import _butter2, _constants, _predict, _tilt_update
from workbench.scoring.orientation import orientation_errors

DATA = Path(__file__).parent / "data"
TRIALS = {  # BROAD trial: (VQF 2.1 defaults 6D, Madgwick gain 0.033), inclination RMSE [deg]
    "03_undisturbed_slow_rotation_C": (0.420, 0.851),
    "05_undisturbed_slow_rotation_with_breaks_B": (0.353, 0.549),
    "09_undisturbed_fast_rotation_with_breaks_B": (0.874, 1.355),
    "11_undisturbed_slow_translation_B": (0.420, 1.577),
    "15_undisturbed_fast_translation_A": (0.470, 3.266),
    "18_undisturbed_fast_translation_with_breaks_B": (0.614, 3.478),
    "27_disturbed_phone_vibration_B": (0.370, 3.659),
    "31_disturbed_stationary_magnet_D": (1.141, 2.644),
    "33_disturbed_attached_magnet_2cm": (0.599, 1.270),
    "35_disturbed_attached_magnet_4cm": (0.658, 1.110),
}
VQF_MEAN = 0.592  # published mean of the ten


def _path(trial):
    if trial.startswith("05_"):
        return DATA / "imu-slow-rotation-with-breaks.csv.gz"
    return DATA / "broad-dev" / f"{trial}.csv.gz"


@pytest.fixture(scope="module")
def benchmark():
    """Inclination RMSE of attitude-ekf and VQF on the ten trials, Madgwick on two (it is slow)."""
    from estimators.attitude.reference import madgwick_attitude, vqf_attitude
    from workbench.io.imu import read_imu_csv

    out = {}
    for trial in TRIALS:
        r = read_imu_csv(_path(trial))
        figs = {"ekf": orientation_errors(ekf_attitude(r.t, r.gyro, r.accel).q, r.q_ref, r.valid),
                "vqf": orientation_errors(vqf_attitude(r.t, r.gyro, r.accel), r.q_ref, r.valid)}
        if trial[:2] in ("05", "27"):
            figs["madgwick"] = orientation_errors(madgwick_attitude(r.t, r.gyro, r.accel),
                                                  r.q_ref, r.valid)
        out[trial] = {k: v["inclination_rmse_deg"] for k, v in figs.items()}
    return out


def test_references_reproduce_their_published_figures(benchmark):
    for trial, (vqf, madgwick) in TRIALS.items():
        assert benchmark[trial]["vqf"] == pytest.approx(vqf, abs=0.0015), trial
        if "madgwick" in benchmark[trial]:
            assert benchmark[trial]["madgwick"] == pytest.approx(madgwick, abs=0.0015), trial


def test_ekf_against_vqf_published(benchmark):
    """Issue #17's target, against VQF's published figures: the mean of the ten below VQF's,
    no trial worse than 1.3× VQF's."""
    for trial, (vqf, _) in TRIALS.items():
        assert benchmark[trial]["ekf"] < 1.3 * vqf, trial
    mean = float(np.mean([benchmark[t]["ekf"] for t in TRIALS]))
    assert mean < VQF_MEAN


# ----------------------------------------------------------------------------------------------
# the steps against readable references


@pytest.mark.parametrize("tau,dt", [(2.5, 1 / 285.714), (0.5, 0.01), (3.0, 1e-3)])
def test_butterworth_coefficients_match_scipy(tau, dt):
    b0, a1, a2 = _butter2(tau, dt)
    fc = np.sqrt(2.0) / (2.0 * np.pi * tau)
    b, a = butter(2, fc, fs=1.0 / dt)
    np.testing.assert_allclose([b0, 2 * b0, b0], b, rtol=1e-9)
    np.testing.assert_allclose([1.0, a1, a2], a, rtol=1e-9, atol=1e-12)


def _random_state(seed):
    rng = np.random.default_rng(seed)
    q = Rotation.random(random_state=seed).as_quat(scalar_first=True)
    A = rng.normal(size=(6, 6)) * 0.01
    P = A @ A.T + np.diag([1e-4, 1e-4, 1e-3, 1e-6, 1e-6, 1e-6])
    return rng, q, P


def _rotmat(q):
    return Rotation.from_quat(q, scalar_first=True).as_matrix()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_predict_matches_reference(seed):
    rng, q, P = _random_state(seed)
    p = EkfParams()
    c = _constants(p.array())
    w = rng.normal(size=3) * 2.0
    dt = 0.005
    q1, P1 = q.copy(), P.copy()
    R, M, MC, T1 = (np.empty((3, 3)) for _ in range(4))
    _predict(q1, P1, R, M, MC, T1, w[0], w[1], w[2], dt, c)
    # reference: q ⊗ Exp(ω dt); F = [[I, −R dt], [0, I]] with R of the new attitude,
    # Q from the white gyro noise (+ the scale allowance) and the bias random walk
    q_ref = (Rotation.from_quat(q, scalar_first=True) * Rotation.from_rotvec(w * dt))
    Rn = q_ref.as_matrix()
    F = np.eye(6)
    F[:3, 3:] = -Rn * dt
    sg2 = p.gyro_noise ** 2 + p.gyro_scale_error ** 2 * p.gyro_scale_tau * (w @ w)
    sb2 = p.gyro_bias_rw ** 2
    Q = np.zeros((6, 6))
    Q[:3, :3] = np.eye(3) * (sg2 * dt + sb2 * dt ** 3 / 3)
    Q[:3, 3:] = -Rn * sb2 * dt ** 2 / 2
    Q[3:, :3] = Q[:3, 3:].T
    Q[3:, 3:] = np.eye(3) * sb2 * dt
    qr = q_ref.as_quat(scalar_first=True)
    np.testing.assert_allclose(q1 * np.sign(q1[0]), qr * np.sign(qr[0]), atol=1e-12)
    np.testing.assert_allclose(R, Rn, atol=1e-12)
    np.testing.assert_allclose(P1, F @ P @ F.T + Q, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("tilt_only", [False, True])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tilt_update_matches_joseph_form(seed, tilt_only):
    rng, q, P = _random_state(seed)
    y = rng.normal(size=2) * 0.01
    r = 3e-4
    q1, P1, b = q.copy(), P.copy(), np.zeros(3)
    PH, K = np.empty((6, 3)), np.empty((6, 3))
    dx, fl = np.empty(6), np.zeros(9)
    _tilt_update(q1, b, P1, PH, K, dx, fl, y[0], y[1], r, 1.0, tilt_only)
    H = np.zeros((2, 6))
    H[0, 1], H[1, 0] = -1.0, 1.0  # y ≈ (−δθy, δθx)
    S = H @ P @ H.T + r * np.eye(2)
    Kr = P @ H.T @ np.linalg.inv(S)
    if tilt_only:
        Kr[3:] = 0.0
    IKH = np.eye(6) - Kr @ H
    P_ref = IKH @ P @ IKH.T + Kr @ (r * np.eye(2)) @ Kr.T  # Joseph: valid for any gain
    dx_ref = Kr @ y
    np.testing.assert_allclose(P1, P_ref, rtol=1e-8, atol=1e-14)
    np.testing.assert_allclose(b, dx_ref[3:], atol=1e-15)
    q_ref = Rotation.from_rotvec(dx_ref[:3]) * Rotation.from_quat(q, scalar_first=True)
    qr = q_ref.as_quat(scalar_first=True)
    np.testing.assert_allclose(q1 * np.sign(q1[0]), qr * np.sign(qr[0]), atol=1e-12)


def test_steady_level_turn_is_not_taken_for_bias():
    """Issue #17's known defect: after 5 s at rest a steady level yaw turn at 0.2 rad/s passed the
    rest detector (gyro and accelerometer steady, |a| = g) and was learnt as gyro bias — 58° of
    heading after 10 s. Ideal sensors: the heading must follow the turn."""
    fs = 200.0
    t = np.arange(0, 15.0, 1 / fs)
    rate = np.where(t >= 5.0, 0.2, 0.0)
    gyro = np.column_stack([np.zeros_like(t), np.zeros_like(t), rate])
    accel = np.tile([0.0, 0.0, 9.80665], (len(t), 1))
    res = ekf_attitude(t, gyro, accel)
    yaw_true = np.concatenate([[0.0], np.cumsum(rate[1:] / fs)])
    yaw = Rotation.from_quat(res.q, scalar_first=True).as_euler("ZYX")[:, 0]
    err = np.degrees(np.abs(np.angle(np.exp(1j * (yaw - yaw_true)))))
    assert err[-1] < 0.5
    assert np.max(np.abs(res.bias[:, 2])) < 1e-3


def test_bias_in_motion_matches_reference():
    """:func:`_bias_in_motion` over a sequence against a readable version: scipy's ``lfilter``
    (the Butterworth of scipy's design, started at the steady state of the first input) on the
    rows of ``R`` and on ``R·b̂``, then the least-mean-squares step on the horizontal rows."""
    from scipy.signal import lfilter, lfilter_zi

    from estimators.attitude.ekf_steps import FL_SIZE, _bias_in_motion, _prime_bias

    rng = np.random.default_rng(4)
    p = EkfParams()
    c = _constants(p.array())
    dt, n = 0.005, 400
    w = rng.normal(size=3)
    rots = [Rotation.from_rotvec(w * dt * k + 0.3 * np.sin(0.02 * k + np.arange(3)))
            for k in range(n)]
    dxs = rng.normal(size=(n, 2)) * 1e-5
    b, P = np.array([1e-3, -2e-3, 5e-4]), np.diag([1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4])
    fl = np.zeros(FL_SIZE)
    _prime_bias(fl, rots[0].as_matrix(), b, dt, c)
    fc = np.sqrt(2.0) / (2.0 * np.pi * p.accel_lp_tau)
    bb, aa = butter(2, fc, fs=1.0 / dt)
    zi = lfilter_zi(bb, aa)
    b_ref = b.copy()
    states = None
    for k in range(1, n):
        R = rots[k].as_matrix()
        dx = np.array([dxs[k, 0], dxs[k, 1], 0.0, 0.0, 0.0, 0.0])
        _bias_in_motion(b, P, R, dx, fl, dt, c)
        x = np.r_[R[0], R[1], R[0] @ b_ref, R[1] @ b_ref]
        if states is None:
            x0 = np.r_[rots[0].as_matrix()[0], rots[0].as_matrix()[1],
                       rots[0].as_matrix()[0] @ b_ref, rots[0].as_matrix()[1] @ b_ref]
            states = [zi * v for v in x0]
        y = np.empty(8)
        for i in range(8):
            out, states[i] = lfilter(bb, aa, [x[i]], zi=states[i])
            y[i] = out[0]
        LR = y[:6].reshape(2, 3)
        e = -dxs[k] / dt + y[6:] - LR @ b_ref
        b_ref = np.clip(b_ref + dt / p.gyro_bias_motion_tau * LR.T @ e, -p.gyro_bias_max,
                        p.gyro_bias_max)
        np.testing.assert_allclose(b, b_ref, rtol=1e-9, atol=1e-15)
