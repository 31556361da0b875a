"""Per-axis Kalman and complementary filters against filterpy, chi-square bounds, closed forms."""

import numpy as np
import pytest
from scipy.stats import chi2

from estimators.axis import (
    complementary_gain,
    complementary_run,
    design_kalman,
    kalman_run,
    kalman_step,
    reference_filter,
)

DT = 1e-3


def design():
    return design_kalman(DT, angle_noise=np.radians(0.01), rate_noise=np.radians(0.05),
                         accel_psd=1.0, bias_walk=np.radians(0.01))


def test_fast_path_equals_filterpy_step_by_step():
    d = design()
    rng = np.random.default_rng(0)
    n = 3000
    t = np.arange(n) * DT
    truth = 0.3 * np.sin(2 * np.pi * 0.7 * t)
    angle = truth + rng.normal(0, np.radians(0.01), n)
    rate = np.gradient(truth, DT) + np.radians(0.5) + rng.normal(0, np.radians(0.05), n)
    kf = reference_filter(d, x0=[angle[0], 0.0, 0.0])
    x = np.array([angle[0], 0.0, 0.0])
    P = d.P0.copy()
    worst = 0.0
    for k in range(n):
        kf.predict()
        kf.update(np.array([[angle[k]], [rate[k]]]))
        kalman_step(x, P, d.F, d.Q, d.H, d.R, angle[k], rate[k])
        worst = max(worst, np.max(np.abs(x - kf.x[:, 0])), np.max(np.abs(P - kf.P)))
    assert worst < 1e-9
    # the whole-record kernel is the same recursion
    xs, vs = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    A = np.stack([angle] * 3, 1)
    W = np.stack([rate] * 3, 1)
    kalman_run(d.F, d.Q, d.H, d.R, d.P0, A, W, xs, vs)
    np.testing.assert_allclose(xs[-1, 1], x, atol=1e-12)
    assert abs(x[2] - np.radians(0.5)) < np.radians(0.05)  # the gyro bias is found


def test_nees_within_chi_square_bounds_over_monte_carlo():
    """On the filter's own linear model, the average NEES is consistent with chi2(3)."""
    d = design_kalman(0.01, angle_noise=0.002, rate_noise=0.01, accel_psd=0.5, bias_walk=0.002,
                      initial_bias_std=0.01, initial_angle_std=0.002)
    runs, steps = 40, 300
    Lq = np.linalg.cholesky(d.Q + 1e-18 * np.eye(3))
    Lr = np.linalg.cholesky(d.R)
    L0 = np.linalg.cholesky(d.P0)
    nees = np.zeros(steps)
    for seed in range(runs):
        rng = np.random.default_rng(seed)
        xt = L0 @ rng.standard_normal(3)
        x, P = np.zeros(3), d.P0.copy()
        for k in range(steps):
            xt = d.F @ xt + Lq @ rng.standard_normal(3)
            z = d.H @ xt + Lr @ rng.standard_normal(2)
            kalman_step(x, P, d.F, d.Q, d.H, d.R, z[0], z[1])
            e = x - xt
            nees[k] += e @ np.linalg.solve(P, e)
    mean = nees.sum() / (runs * steps)
    lo, hi = chi2.ppf([0.005, 0.995], 3 * runs * steps) / (runs * steps)
    assert lo < mean < hi, (mean, lo, hi)


def test_complementary_passes_the_gyro_above_and_the_encoder_below_crossover():
    fc = 1.0
    a = complementary_gain(fc, DT)
    n = 20000
    t = np.arange(n) * DT
    for f in (0.05, 20.0):  # below the crossover the encoder dominates, above the gyro
        truth = 0.01 * np.sin(2 * np.pi * f * t)
        # the rate the filter's Euler step integrates exactly (a perfect gyro, no lag)
        rate = np.concatenate([[0.0], np.diff(truth)]) / DT
        enc_error = 0.002 * np.sin(2 * np.pi * f * t + 1.0)  # a disturbance on the encoder only
        out = np.empty((n, 3, 3))
        A = np.stack([truth + enc_error] * 3, 1)
        complementary_run(A, np.stack([rate] * 3, 1), a, DT, 0.0, out)
        err = out[n // 2:, 0, 0] - truth[n // 2:]
        gain = np.std(err) / np.std(enc_error[n // 2:])
        # first-order blend: the encoder error passes with |1 / (1 + j f/fc)|
        expected = 1 / np.hypot(1, f / fc)
        assert gain == pytest.approx(expected, rel=0.05), (f, gain, expected)


def test_complementary_bias_integrator_removes_a_constant_gyro_bias():
    n = 60000
    bias = np.radians(0.3)
    out = np.empty((n, 3, 3))
    A = np.zeros((n, 3))
    W = np.full((n, 3), bias)
    complementary_run(A, W, complementary_gain(0.5, DT), DT, 0.5, out)
    assert out[-1, 0, 2] == pytest.approx(bias, rel=1e-3)
    assert abs(out[-1, 0, 0]) < 1e-6


def test_frozen_gain_is_the_steady_state_gain_of_the_riccati_equation():
    """The covariance recursion freezes only once converged: the gain it freezes at is the
    steady-state Kalman gain from scipy's discrete algebraic Riccati solver, and filtering a
    long record (freeze included) still equals filterpy's time-varying filter."""
    from scipy.linalg import solve_discrete_are

    from estimators.axis import STEADY_STEPS, STEADY_TOL, kalman_covariance_flat

    d = design_kalman(1e-3, np.radians(0.003), np.radians(0.05), np.radians(1.0) ** 2 * 2.0,
                      np.radians(0.002))
    P, K = d.P0.ravel().copy(), np.empty(6)
    flat = [m.ravel().copy() for m in (d.F, d.Q, d.H, d.R)]
    steady, k = 0, 0
    while steady < STEADY_STEPS:
        steady = steady + 1 if kalman_covariance_flat(P, *flat, K) <= STEADY_TOL else 0
        k += 1
    Pp = solve_discrete_are(d.F.T, d.H.T, d.Q, d.R)  # predicted covariance at steady state
    K_ref = Pp @ d.H.T @ np.linalg.inv(d.H @ Pp @ d.H.T + d.R)
    np.testing.assert_allclose(K.reshape(3, 2), K_ref, rtol=1e-7)
    assert 1000 < k < 60000  # it did run the recursion until converged, and did converge

    n = k + 3000  # past the freeze
    rng = np.random.default_rng(3)
    t = np.arange(n) * 1e-3
    angle = 0.2 * np.sin(2 * np.pi * 0.3 * t) + rng.normal(0, np.radians(0.003), n)
    rate = 0.2 * 2 * np.pi * 0.3 * np.cos(2 * np.pi * 0.3 * t) + rng.normal(0, 1e-3, n)
    xs, vs = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    kalman_run(d.F, d.Q, d.H, d.R, d.P0, np.stack([angle] * 3, 1), np.stack([rate] * 3, 1), xs, vs)
    kf = reference_filter(d, x0=[angle[0], 0.0, 0.0])
    worst = 0.0
    for j in range(n):
        kf.predict()
        kf.update(np.array([[angle[j]], [rate[j]]]))
        if j % 7 == 0 or j > n - 10:
            worst = max(worst, np.max(np.abs(xs[j, 2] - kf.x[:, 0])))
    assert worst < 1e-9


@pytest.mark.parametrize("dt, psd", [(1e-3, 1.0), (5e-3, 0.3), (0.02, 7.0)])
def test_process_noise_is_the_discrete_white_noise_model_of_the_psd(dt, psd):
    """Q of (angle, rate) is filterpy's Q_discrete_white_noise with the per-step variance q/T of
    a white acceleration of PSD ``accel_psd`` [rad²/s³]: its rate entry is q·T, as the exact
    (Van Loan) discretisation's, at any filter rate."""
    from filterpy.common import Q_continuous_white_noise, Q_discrete_white_noise

    Q = design_kalman(dt, angle_noise=1e-4, rate_noise=1e-3, accel_psd=psd, bias_walk=1e-4).Q
    np.testing.assert_array_equal(Q[:2, :2], Q_discrete_white_noise(dim=2, dt=dt, var=psd / dt))
    exact = Q_continuous_white_noise(dim=2, dt=dt, spectral_density=psd)
    np.testing.assert_allclose(Q[1, 1], exact[1, 1], rtol=1e-12)  # the rate's growth per step
    np.testing.assert_allclose(Q[0, 1], exact[0, 1], rtol=1e-12)
