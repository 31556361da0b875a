"""3D attitude from gyroscope + accelerometer: a multiplicative EKF (``attitude-ekf``) and Mahony.

Both process a whole record in one compiled call (numba, disk-cached): arrays in, arrays out, no
Python per sample. Quaternions are sensor-to-world (world = ENU, z up), scalar first
``[w, x, y, z]``; the accelerometer measures specific force (≈ +g along world +z at rest). Both
start from the tilt of the first accelerometer samples with heading (ZYX yaw) 0
(:func:`tilt_quaternion`). Sample ``k`` integrates ``gyro[k]`` over ``t[k−1] → t[k]`` (variable
steps are fine), then uses ``accel[k]``.

``attitude-ekf`` (:class:`EkfParams`)
    Error-state EKF. Nominal state: attitude ``q`` and gyro bias ``b`` (sensor frame). Error state
    (6): attitude error ``δθ`` *in the world frame* (``q_true = Exp(δθ) ⊗ q``) and ``δb``. In that
    frame gravity sees only ``δθx, δθy`` — the accelerometer is a 2D measurement, and the heading
    error ``δθz`` is exactly decoupled from it (a compass update is a scalar on ``δθz``).
    Robustness:

    - *rest detection*: gyro and accelerometer steady (close to their low-pass values), the
      accelerometer norm ≈ g, the bias-corrected rate small and the low-passed rate itself within
      ``gyro_bias_max`` (a steady turn is motion), for ``rest_min_time`` → the gyro
      is read as a direct measurement of its bias (all three axes, the vertical one included)
      and the accelerometer noise drops to the sensor's own; a tilt found grossly off at rest is
      realigned to the accelerometer directly (it must not leak into the bias);
    - *non-gravity accelerations*: motion accelerations integrate to a bounded velocity, so in
      motion the specific force is low-passed in the world frame by a second-order Butterworth
      filter (``accel_lp_tau``; its states are rotated with every attitude correction, so frames
      never mix) before its direction is used — an attitude-only (consider) update, the filter's
      lag kept out of the bias loop; its noise grows with a decaying peak of the remaining
      disturbance (vertical part of the low-passed force, plus a share of the raw
      ``| |a| − g |``); innovations beyond the χ² gate ``gate_chi2`` (against the low-passed
      noise) get a steeply inflated noise, ``(d²/gate)²``, held in the peak for the low-pass's
      memory, which rejects bursts; gated for longer than ``recover_time``, the filter concludes
      it is off rather than disturbed and widens its tilt covariance, so it never locks itself
      out;
    - *gyro bias in motion*: from the attitude corrections of the low-passed force, with the
      same low-pass applied to ``R`` and ``R·b`` (VQF's measurement model), least-mean-squares
      steps of time constant ``gyro_bias_motion_tau``;
    - *scale-factor allowance*: gyro scale/misalignment errors grow the angle error with the
      rate: process noise ``(gyro_scale_error·|ω|)²·gyro_scale_tau`` on top of the white noise;
    - a generous initial tilt uncertainty (the first samples may be taken in motion).

    Heading aiding (optional): a compass / GNSS heading (ZYX yaw) per sample, ``nan`` where
    absent; the first one aligns the heading, the next ones are scalar updates.

``mahony`` (:class:`MahonyParams`)
    Mahony, Hamel & Pflimlin (2008) explicit complementary filter: proportional gain ``kp`` on the
    accelerometer direction error and its integral (gain ``ki``) as the gyro-bias estimate.

Third-party references (not ours, outside the compiled loop): :mod:`.reference` — VQF and
Madgwick from their packages, for comparisons.

Entry points: :func:`run_attitude` (the estimator interface), :func:`ekf_attitude` and
:func:`mahony_attitude` (bias, full covariance), :func:`bench_attitude` (throughput).

Modules: :mod:`.params` (the parameters), :mod:`.quaternion` (compiled quaternion helpers, the
initial tilt), :mod:`.ekf` (the EKF kernel) with :mod:`.ekf_steps` (its steps), :mod:`.mahony`
(the Mahony kernel), :mod:`.api` (the entry points and :class:`AttitudeResult`).
"""

from estimators.attitude.api import (
    AttitudeResult,
    bench_attitude,
    check_inputs,
    ekf_attitude,
    mahony_attitude,
    run_attitude,
    synthetic_record,
    tilt_attitude,
)
from estimators.attitude.params import (
    DEG,
    G0,
    PARAMS,
    EkfParams,
    MahonyParams,
    TiltComplementaryParams,
    make_params,
)
from estimators.attitude.quaternion import tilt_quaternion

__all__ = ["DEG", "G0", "PARAMS", "AttitudeResult", "EkfParams", "MahonyParams",
           "TiltComplementaryParams", "bench_attitude", "check_inputs", "ekf_attitude",
           "mahony_attitude", "make_params", "run_attitude", "synthetic_record", "tilt_attitude",
           "tilt_quaternion"]
