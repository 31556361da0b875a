"""Parameters of the attitude estimators: :class:`EkfParams` (``attitude-ekf``),
:class:`MahonyParams` (``mahony``) and :class:`TiltComplementaryParams` (``tilt-complementary``),
checked when made, and the float array a kernel reads.
"""

from __future__ import annotations

from dataclasses import astuple, dataclass, fields, replace

import numpy as np

from workbench.errors import ParameterError, WorkbenchError

DEG = np.pi / 180.0
G0 = 9.80665


@dataclass(frozen=True)
class EkfParams:
    """Parameters of ``attitude-ekf``, SI units; the defaults are the estimator's defaults.

    They describe a generic MEMS IMU with datasheet-level figures (noise densities, bias and
    scale-factor tolerances) and were settled on simulated recordings — rotation slow and fast,
    translation, tapping; sensors from good to poor — not fitted to any real recording.
    """

    #: gyro white noise (angle random walk) [rad/s/√Hz]; datasheets 0.004–0.015 °/s/√Hz
    gyro_noise: float = 0.01 * DEG
    #: gyro bias random walk [rad/s/√s] (≈ 0.006 °/s drift per 100 s)
    gyro_bias_rw: float = 1e-5
    #: initial gyro bias uncertainty, 1σ [rad/s] (factory-trimmed zero-rate offset)
    gyro_bias_init: float = 0.5 * DEG
    #: in motion the bias follows the attitude corrections of the low-passed accelerometer
    #: (a least-mean-squares fit with the low-pass's lag in its model, as VQF's) with this time
    #: constant [s] (0 = off): eight times the low-pass's, so it averages over many of the
    #: motion's turns
    gyro_bias_motion_tau: float = 20.0
    #: the bias estimate is clipped to ±this per axis [rad/s]
    gyro_bias_max: float = 5.0 * DEG
    #: gyro scale-factor + misalignment error, 1σ [-] (datasheets ±0.5–3 %)
    gyro_scale_error: float = 0.015
    #: correlation time that error is given when treated as process noise [s]
    gyro_scale_tau: float = 1.0
    #: accelerometer white noise [m/s²/√Hz] (300 µg/√Hz)
    accel_noise: float = 300e-6 * G0
    #: time constant of the second-order Butterworth low-pass of the world-frame specific force
    #: in motion [s] (0 = off; cut-off √2/(2πτ), VQF's convention): a motion's accelerations
    #: integrate to a bounded velocity and average out over a few seconds, the gyro's drift
    #: (≲ 0.01°/s after rest) does not grow over them
    accel_lp_tau: float = 2.5
    #: non-gravity acceleration always allowed for in motion after the low-pass, 1σ [m/s²]
    #: (what is left of a hand-held motion's acceleration past a 2.5 s Butterworth: a few cm/s²)
    accel_motion: float = 0.03
    #: correlation time of the non-gravity accelerations the peak detector sees (turns them into
    #: a noise density) [s]: impacts, vibration and its aliases, tens of ms
    accel_dist_tau: float = 0.05
    #: decay time of the disturbance peak detector [s]
    accel_dist_hold: float = 1.0
    #: share of the raw ``| |a| − g |`` excess counted as disturbance when low-passing [-]
    #: (the low-pass averages the rest of it out)
    accel_raw_weight: float = 0.2
    #: soft gate on the normalised accelerometer innovation (χ², 2 dof; 5.99 = 95 %): with the
    #: low-pass in front, an innovation this far out is a sustained acceleration, not noise
    gate_chi2: float = 5.99
    #: innovations outside the gate for this long mean the filter is off, not disturbed: its
    #: tilt covariance is widened until they pass [s]
    recover_time: float = 5.0
    #: rest: gyro deviation from its low-pass, and bias-corrected rate, below [rad/s]
    rest_gyro_th: float = 2.0 * DEG
    #: rest: accelerometer deviation from its low-pass below [m/s²]
    rest_accel_th: float = 0.5
    #: rest: | |a| − g | of the low-passed accelerometer below [m/s²] (a steady non-gravity
    #: acceleration, e.g. a vehicle speeding up, must not pass for rest)
    rest_norm_th: float = 0.15
    #: rest must hold this long before it is used [s]
    rest_min_time: float = 1.5
    #: time constant of the rest detector's low-pass filters [s]
    rest_lp_tau: float = 0.5
    #: rest: floor of the bias-corrected rate threshold once the bias is known [rad/s]
    #: (keeps the slow start of a motion from being learnt as bias)
    rest_rate_floor: float = 0.2 * DEG
    #: accelerometer samples averaged for the initial tilt [s]
    init_time: float = 0.05
    #: initial tilt uncertainty, 1σ [rad]
    init_tilt_std: float = 10.0 * DEG
    #: initial heading uncertainty, 1σ [rad] (heading 0 at the start defines the world frame)
    init_heading_std: float = 0.0
    #: aiding heading (compass / GNSS) noise, 1σ per sample [rad]
    heading_noise: float = 2.0 * DEG
    #: nominal gravity [m/s²] (refined from the accelerometer at rest)
    gravity: float = G0
    #: disturbance handling (adaptive noise, low-pass, gate) on/off
    reject_disturbances: bool = True
    #: rest detection on/off
    rest_detection: bool = True
    #: an aiding heading corrects the tilt too, through the yaw's dependence on it (off: a
    #: consider update — the heading and the bias only; the tilt is the accelerometer's)
    heading_tilt: bool = True

    def __post_init__(self):
        for f in fields(self):
            v = float(getattr(self, f.name))
            if not np.isfinite(v) or v < 0:
                raise ParameterError(f"attitude-ekf: {f.name} must be finite and ≥ 0 (got {v})")
        for name in ("gyro_noise", "accel_noise", "accel_dist_hold", "rest_lp_tau", "gate_chi2",
                     "gravity", "heading_noise"):
            if getattr(self, name) <= 0:
                raise ParameterError(f"attitude-ekf: {name} must be > 0")

    def array(self) -> np.ndarray:
        """The parameters as the float array the compiled kernel reads (field order)."""
        return np.array([float(v) for v in astuple(self)], dtype=np.float64)


_EKF_FIELDS = ("gyro_noise", "gyro_bias_rw", "gyro_bias_init", "gyro_bias_motion_tau",
               "gyro_bias_max",
               "gyro_scale_error", "gyro_scale_tau", "accel_noise", "accel_lp_tau", "accel_motion",
               "accel_dist_tau", "accel_dist_hold", "accel_raw_weight", "gate_chi2",
               "recover_time", "rest_gyro_th", "rest_accel_th", "rest_norm_th", "rest_min_time",
               "rest_lp_tau", "rest_rate_floor", "init_time", "init_tilt_std", "init_heading_std",
               "heading_noise", "gravity", "reject_disturbances", "rest_detection", "heading_tilt")
# indices into EkfParams.array(), compile-time constants for the kernel
(_GYRO_NOISE, _GYRO_BIAS_RW, _GYRO_BIAS_INIT, _BIAS_MOTION_TAU, _GYRO_BIAS_MAX, _GYRO_SCALE_ERROR,
 _GYRO_SCALE_TAU, _ACCEL_NOISE, _ACCEL_LP_TAU, _ACCEL_MOTION, _ACCEL_DIST_TAU, _ACCEL_DIST_HOLD, _ACCEL_RAW_WEIGHT,
 _GATE_CHI2, _RECOVER_TIME, _REST_GYRO_TH, _REST_ACCEL_TH, _REST_NORM_TH, _REST_MIN_TIME,
 _REST_LP_TAU, _REST_RATE_FLOOR, _INIT_TIME, _INIT_TILT_STD, _INIT_HEADING_STD, _HEADING_NOISE,
 _GRAVITY, _REJECT, _REST, _HEADING_TILT) = range(len(_EKF_FIELDS))
assert tuple(f.name for f in fields(EkfParams)) == _EKF_FIELDS


@dataclass(frozen=True)
class MahonyParams:
    """Parameters of ``mahony``: the usual gains (Mahony et al. 2008; the ``ahrs`` defaults)."""

    #: proportional gain on the accelerometer direction error [rad/s per unit error] (τ ≈ 1/kp)
    kp: float = 1.0
    #: integral gain, the gyro-bias estimation [rad/s² per unit error]
    ki: float = 0.3
    #: accelerometer samples averaged for the initial tilt [s]
    init_time: float = 0.05
    #: heading aid (loop only): proportional gain on the heading error [1/s] (τ ≈ 1/kp_heading)
    kp_heading: float = 1.0
    #: heading aid (loop only): integral gain, the vertical gyro bias [1/s²]
    ki_heading: float = 0.0

    def __post_init__(self):
        for f in fields(self):
            v = float(getattr(self, f.name))
            if not np.isfinite(v) or v < 0:
                raise ParameterError(f"mahony: {f.name} must be finite and ≥ 0 (got {v})")

    def array(self) -> np.ndarray:
        return np.array([float(v) for v in astuple(self)], dtype=np.float64)


@dataclass(frozen=True)
class TiltComplementaryParams:
    """Parameters of ``tilt-complementary``: a first-order complementary filter of the
    gyro-integrated Euler angles and the accelerometer's tilt (and, with an aid, the heading)."""

    #: time constant of the tilt blend [s]: below 1/τ the accelerometer, above it the gyro
    tau: float = 1.0
    #: time constant of the heading blend with an aiding heading [s]
    heading_tau: float = 5.0
    #: accelerometer samples averaged for the initial tilt [s]
    init_time: float = 0.05

    def __post_init__(self):
        for f in fields(self):
            v = float(getattr(self, f.name))
            if not np.isfinite(v) or v < 0:
                raise ParameterError(f"tilt-complementary: {f.name} must be finite and ≥ 0 "
                                     f"(got {v})")
        for name in ("tau", "heading_tau"):
            if getattr(self, name) <= 0:
                raise ParameterError(f"tilt-complementary: {name} must be > 0")

    def array(self) -> np.ndarray:
        return np.array([float(v) for v in astuple(self)], dtype=np.float64)


PARAMS = {"attitude-ekf": EkfParams, "mahony": MahonyParams,
          "tilt-complementary": TiltComplementaryParams}


def make_params(name: str, params=None):
    """Parameters of estimator ``name``: its defaults, a params instance, or a dict of overrides."""
    try:
        cls = PARAMS[name]
    except KeyError:
        raise WorkbenchError(f"unknown attitude estimator {name!r} "
                             f"(known: {', '.join(PARAMS)})") from None
    if params is None:
        return cls()
    if isinstance(params, cls):
        return params
    if isinstance(params, dict):
        known = {f.name for f in fields(cls)}
        for key in params:
            if key not in known:
                raise ParameterError(f"{name}: unknown parameter {key!r} "
                                     f"(known: {', '.join(sorted(known))})")
        return replace(cls(), **params)
    raise WorkbenchError(f"{name}: params must be a {cls.__name__} or a dict")
