"""``rf-track``: RF-aided tracking — the beacon's level (step-track, conical scan) or its monopulse
error signals fused, by a Kalman filter, into an estimate of the error of the terminal's predicted
line of sight; the offset the tracker applies, the acquisition search, lock and loss.

**Frames.** The tracker predicts the line of sight ``p`` from what the terminal knows (the slot,
its ephemeris, its dead-reckoned position) and moves it by this estimator's ``offset`` in the
*local level* at ``p``: cross-elevation ``xel`` and elevation ``el`` [rad], ``az' = az_p +
xel/cos el_p``, ``el' = el_p + el`` (:mod:`workbench.trackers.ik`). This estimator predicts ``p``
the same way (the tracker's own keys: its ``ephemeris``, ``position``, ``geometry_period_s``), so
its angles and the tracker's are the same. The terminal's *estimated* boresight — its estimated
vehicle attitude (the attitude estimator the tracker points with, e.g. ``estimators.nav``) and
its estimated joint angles through the DH chain
(:func:`~workbench.models.kinematics_nb.chain_frames`), never the truth — expressed in those
angles about ``p`` is ``pos``. The *bias* is where the satellite is in the same angles: the true
line of sight as the terminal's estimated frame sees it, minus ``p``. It gathers everything the
prediction does not know: an INS heading bias, a mount misalignment, the attitude chain's slow
drift, the satellite's station-keeping box and (without an ephemeris) its inclined orbit, the
position error. Pointing at ``p + bias`` puts the beam on the satellite.

**Measurements** of the bias, one per method (``method``):

- ``monopulse``: the beacon's calibrated difference/sum errors ``e = (error_x, error_y)`` are the
  satellite's direction in the aperture frame, ``(e_x, e_y, √(1 − |e|²))``; turned into the world
  frame with the estimated attitude and joint angles and expressed about ``p`` they give the
  satellite's direction ``ℓ̂``: ``z = ℓ̂ − p``. The errors are ``L`` samples late (the beacon's
  ``latency_s``): ``z = pos(t − L) + [ℓ̂ − pos](t)``, the error turned with the current frame and
  added to the boresight of the time the error was measured (a ring of ``pos``). Noise per axis
  ``σ = θ3/(k_m·√(2·(C/N0)·T))`` (the beacon's model; ``k_m = s·θ3`` from the slope ``s`` of the
  difference pattern, in closed form: :mod:`workbench.models.rf`), ``C/N0`` this estimator's
  filtered reading.
- ``conical-scan``: the offset adds a circle of radius ``scan_radius_deg`` at ``scan_hz`` (a
  whole number ``N`` of beacon samples per turn). Near the peak the level in dB is a paraboloid
  ``L = L0 − κ·|bias − pos|²`` (exact for a Gaussian beam; the pattern's own boresight curvature
  ``κ``), so ``L + κ|pos|² = (L0 − κ|bias|²) + 2κ·bias·pos`` is *linear* in ``pos``: over one
  turn, the least-squares fit of ``L + κ|d|²`` on ``(1, d)``, ``d = pos − c`` (``c`` the circle's
  centre) gives ``2κ(bias − c)``. ``pos`` is the estimated boresight passed through the beacon's
  declared detector dynamics (its delay and first-order lag, discretised as the beacon does), so
  the servo's lag and the detector's lag are both in the regressors: no phase to calibrate. Noise:
  ``Var = σ_L²·S⁻¹/(2κ)²`` with ``S`` the regressors' scatter and ``σ_L`` the level's σ from
  :func:`workbench.models.rf.level_sigma_db`'s formula. The scan costs ``12·(r/θ3)²`` dB on average
  (:func:`workbench.models.rf.mispointing_loss_db_approx`) and is a pointing error of ``r`` itself.
- ``step-track``: dwells of ``dwell_s`` at ``c ± step_deg`` along one axis, then the other; the
  mean level and mean ``pos`` over the second half of each dwell (the first half lets the servo
  and the detector settle) give, on the same paraboloid,
  ``bias_a = c_a + (L₊ − L₋)/(4κ·s_a)`` with ``c_a``, ``s_a`` the measured centre and half step.
  Noise: the two means' ``2σ_L²/M`` plus the scintillation's change between the dwells.

**The Kalman filter**, per local-level axis, on ``[bias, drift]`` (a random walk plus a rate):
``bias⁺ = bias + T·drift + w_b``, ``drift⁺ = drift + w_r``, continuous white noises of spectral
densities ``q_b`` [rad²/s] and ``q_r`` [rad²/s³] (``Q = [[q_b T + q_r T³/3, q_r T²/2], [q_r T²/2,
q_r T]]``), measured ``z = bias + v``, ``v ~ N(0, R)`` with ``R`` from the current C/N0 (above).
Why a rate: what the bias mostly does is the attitude estimate's error wandering, and through
``ins-gyro`` that is a low-passed Gauss–Markov drift — smooth, an integrated random walk at the
frequencies the filter works at — plus the satellite's slow motion. From the declared chain
(:func:`attitude_error_process`): the INS's declared σ split into its white part ``σ_w`` and its
slow part ``σ_d`` (correlation time τ, ``drift_time_s``), ``ins-gyro``'s low-pass ``τ_f = T/K``
(its own Kalman gain ``K`` per INS period ``T``): ``q_r = 2σ_d²/(τ·τ_f²)`` and ``q_b = K²σ_w²/T +
ARW²`` (the base gyro), each turned into the local level (heading ``·cos el`` and tilt ``·sin el``
across the line of sight, tilt along elevation); the satellite adds ``q_r = A²ω_E³`` (a sinusoid
of amplitude A at the sidereal rate has a rate Aω that changes by itself over 1/ω; A the box and,
without an ephemeris, the inclination, ×R_GEO/range seen from the site) — so the drift state
follows an inclined orbit's LOS rate ``~ i·ω_E`` without lag. The recursion is the Kalman
filter's (time-varying: the acquisition's large prior, the C/N0 it is given); at a constant C/N0
its gain is the steady state of the discrete algebraic Riccati equation (:func:`design`,
:func:`estimators._riccati.steady_state`; tested), from which the build also takes the coasting
time before a new search (below). An innovation beyond :data:`GATE` (4σ) is an outlier and
skipped; a second in a row is the bias jumping (``ins-gyro`` realigning to its INS) and is taken
with the bias variance raised by the innovation's square: the filter follows at once, and its σ
(hence the transmit monitor's bound) says so until it has settled.

The component runs at the beacon's rate: the search spiral and the scan circle are held between
samples (a staircase at 100 Hz the servo smooths).

**States** (``mode``): 0 *search* — the offset is the bias plus an Archimedean spiral of arm
spacing ``search_spacing_deg`` out to ``search_radius_deg`` and back, at ``search_rate_deg_s``;
when the filtered C/N0 reaches ``lock_cn0_dbhz`` the beam is within ``θ3/2`` of the satellite:
the bias is set to where the boresight *was* when the detector saw that level (``pos`` through the
detector's dynamics), its variance to ``(θ3/2)²/4`` (a uniform disc of that radius), and the
filter tracks. 1 *track* — the method's measurements update the filter; ``locked`` = 1 once the
level has stayed ≥ ``lock_cn0_dbhz`` for ``lock_dwell_s``. If it stays below ``loss_cn0_dbhz`` for
``loss_dwell_s``: 2 *lost* (had it locked; else back to the search) — ``locked`` = 0 at once, the
bias is held (predicted: the terminal coasts on its INS); the level back above the lock threshold
re-locks; after ``reacquire_after_s`` a new search around the held bias.

Slot ``estimators.<name>``: ``offset_xel, offset_el`` [rad] (what the tracker applies: the bias
plus the scan, step or search pattern), ``bias_xel, bias_el`` [rad], ``sigma_xel, sigma_el`` their
1σ [rad], ``drift_xel, drift_el`` [rad/s], ``meas_xel, meas_el`` the last measurement [rad],
``cn0_dbhz`` the filtered level, ``locked`` (0/1), ``mode`` (0 search, 1 track, 2 lost),
``los_east, los_north, los_up`` the terminal's best line of sight (``p`` moved by the bias; the
transmit monitor's reference with ``[compliance] rf``).

Defaults, formulas and the measured figures: ``docs/rf-tracking.md``.
"""

from __future__ import annotations

import math
from typing import Literal

import numba as nb
import numpy as np

from estimators._riccati import steady_state
from workbench.components import (
    ESTIMATORS,
    FLAG,
    Fields,
    Input,
    Model,
    Output,
    Spec,
    bus as B,
    step_kernel,
)
from workbench.components.schema import NonNegative, Positive, Section
from workbench.errors import WorkbenchError
from workbench.models.angles import wrap
from workbench.models.kinematics import GEO_RADIUS
from workbench.models.kinematics_nb import DH_SIZE, chain_frames, rpy_rotation
from workbench.models.rf import (
    aperture_axes,
    aperture_of,
    aperture_rotation,
    boresight_d0,
    difference_normalisation,
    link_of,
)
from workbench.models.satellite import (
    SAT_SIZE,
    GeoSatellite,
    line_of_sight_nb,
    look,
    pack_satellite,
    site_after_displacement_nb,
)

COLUMNS = ("offset_xel", "offset_el", "bias_xel", "bias_el", "sigma_xel", "sigma_el",
           "drift_xel", "drift_el", "meas_xel", "meas_el", "cn0_dbhz", "locked", "mode",
           "los_east", "los_north", "los_up")
METHODS = {"monopulse": 0, "conical-scan": 1, "step-track": 2}
MONOPULSE, CONICAL, STEP = 0, 1, 2
SEARCH, TRACK, LOST = 0.0, 1.0, 2.0
DEG = math.pi / 180.0
OMEGA_EARTH = 7.2921151467e-5
"""The Earth's rotation rate [rad/s] (WGS-84): the rate of a GEO satellite's daily motions."""
GAUSS_DB = 40.0 * math.log(2.0) / math.log(10.0)
"""``10·log10(e)·4·ln 2`` = 12.04: a Gaussian beam of half-power width θ3 loses
``GAUSS_DB·(θ/θ3)²`` dB at θ off axis (the "12·(θ/θ3)²" rule)."""
LOCK_MARGIN_DB = 3.0
"""Default lock threshold below the expected peak C/N0: the −3 dB contour, within θ3/2 of the
satellite, where the methods' paraboloid and the monopulse slope hold."""
LOSS_MARGIN_DB = 6.0
"""Default loss threshold below the peak: a tracking beam never loses 6 dB by mispointing (that is
0.71·θ3 off axis); it is an obstruction or a deep fade."""
GATE = 4.0
"""Innovation gate [σ of the innovation]: a Gaussian innovation exceeds 4σ once in 16 000
measurements, two in a row once in 2.5·10⁸ (a month of monopulse at 100 Hz). One beyond it is an
outlier and skipped; a second in a row is the bias itself jumping (the attitude estimator
realigning to its INS, a re-lock on a wrong hand-over): the bias variance takes the innovation's
square and the measurement is taken — the filter follows at once, and its σ says so."""
Q_FLOOR = 1e-18
"""Numerical floor of the spectral densities [rad²/s, rad²/s³]: keeps the covariance positive
definite for an INS declared perfect (no physical meaning)."""


class RfTrackConfig(Section):
    """RF-aided tracking: a Kalman filter of the predicted line of sight's error from the beacon
    (monopulse, conical scan or step-track), with search, lock and loss."""

    type: Literal["rf-track"] = "rf-track"
    method: Literal["monopulse", "conical-scan", "step-track"] = "monopulse"
    beacon: str = "beacon"  # the beacon receiver sensor
    attitude: str | None = None  # the vehicle attitude; default the tracker's
    encoder: str | None = None  # joint angles when there is no joint estimator ([estimator])
    # the beam: default the beacon's antenna (θ3 and the boresight curvature of its pattern);
    # given, a Gaussian beam of this half-power width
    beamwidth_deg: Positive | None = None
    # levels [dB-Hz]; default: the expected peak C/N0 from the beacon's link budget at the slot's
    # slant range, minus 3 dB (lock) and 6 dB (loss)
    lock_cn0_dbhz: float | None = None
    loss_cn0_dbhz: float | None = None
    lock_dwell_s: NonNegative = 0.1  # as 25.222's resume dwell: ten beacon samples at 100 Hz
    loss_dwell_s: NonNegative = 0.03  # within the 100 ms the mute must rise in (see the docs)
    cn0_time_constant_s: NonNegative = 0.02  # the level filter (halves the reading's σ at 100 Hz)
    reacquire_after_s: NonNegative | None = None  # default: until 3σ of the held bias > θ3/2
    # acquisition: a spiral about the predicted direction
    search_radius_deg: Positive | None = None  # default 3σ of the declared prediction error
    search_spacing_deg: Positive | None = None  # default 0.75·θ3 (the beam passes ≥ −1.7 dB)
    search_rate_deg_s: Positive | None = None  # default θ3 per ten detector response times
    # the methods
    scan_radius_deg: Positive | None = None  # conical scan; default 0.1·θ3 (0.12 dB loss)
    scan_hz: Positive | None = None  # default: 20 beacon samples per turn
    step_deg: Positive | None = None  # step-track; default 0.1·θ3
    dwell_s: Positive | None = None  # default 2·(latency + 3τ + one sample) of the beacon
    # the Kalman filter's process noise; default from the attitude chain and the satellite
    bias_walk_deg_per_sqrt_s: NonNegative | None = None
    drift_walk_deg_per_s_per_sqrt_s: NonNegative | None = None


SPEC = Spec(params=Fields(sat=SAT_SIZE, site=3, dh=DH_SIZE, R_ap=9, Tb=1, lag_a=1,
                          kappa=1, slope=1, bandwidth=1, T=1, lock=1, loss=1, lock_dwell=1,
                          loss_dwell=1, reacquire=1, cn0_a=1, radius=1, spacing=1, speed=1,
                          P_acq=1, qb=2, qr=2, scan_r=1, step=1, scint_pair=1, dt=1),
            state=Fields(x=4, P=6, mode=1, locked=1, t_mode=1, t_good=1, t_bad=1, cn0f=1,
                         init=1, ever=1, t_s=1, los=3, disp=3, geo=1, lev=2, lag=2, dly=2,
                         scan_k=1, acc=9, c0=2, phase=1, step_k=1, sums=6, hold=2, meas=2,
                         rpos=1, jump=2, epoch=1, pang=3),
            ints=Fields(every_b=1, nlat=1, method=1, geometry_every=1, scan_n=1, dwell_n=1,
                        avg_n=1),
            inputs=(Input("beacon", 4, "sensors.{beacon}",
                          columns=("cn0_dbhz", "error_x", "error_y", "valid")),
                    Input("attitude", 3, "", columns=("roll", "pitch", "yaw")),
                    Input("angles", 3, ""),
                    Input("velocity", 3, "", optional=True)),
            outputs=(Output(columns=COLUMNS, unit={
                "offset": "rad", "bias": "rad", "sigma": "rad", "drift": "rad/s", "meas": "rad",
                "cn0_dbhz": "dB-Hz", "locked": FLAG, "mode": "1", "los": "1"}),))
"""Parameters: the satellite as the terminal knows it, the site and the tracker's period (the
prediction, as the tracker makes it); the DH table and the aperture rotation R_DA (dish ←
aperture); the beacon period, its lag's e^{−T/τ}; the level curvature κ [dB/rad²] and the
monopulse slope s [1/rad]; the detector's noise bandwidth and averaging time; the thresholds and
times of the state machine; the level filter's coefficient; the spiral; the acquisition variance;
the spectral densities per axis; the scan radius, the step, the scintillation's variance between
two dwells [dB²]; the plant step. State: the filter (x: bias, drift per axis; P: P00, P01, P11 per
axis), the mode and its timers, the filtered level, the search time, the predicted line of sight
and the dead-reckoned displacement, ``pos`` now, through the level detector (``lev``) and through
the delay alone (``dly``), the conical scan's sums, the step-track's phase and sums, the last
measurement; then the ring of ``pos`` over the beacon's delay."""
P, S, I = SPEC.P, SPEC.S, SPEC.I
RING = SPEC.state.size


# --------------------------------------------------------------------------------------------- kernels
@nb.njit(cache=True, inline="always")
def kf_axis_predict(x, xo, Pm, po, T, qb, qr):
    """Predict axis ``[bias, drift]`` (``x[xo:xo+2]``, covariance ``Pm[po:po+3]`` = P00, P01, P11)
    over ``T`` with the spectral densities ``qb`` (bias walk) and ``qr`` (drift walk)."""
    x[xo] += T * x[xo + 1]
    p00, p01, p11 = Pm[po], Pm[po + 1], Pm[po + 2]
    Pm[po] = p00 + T * (2.0 * p01 + T * p11) + qb * T + qr * T * T * T / 3.0
    Pm[po + 1] = p01 + T * p11 + 0.5 * qr * T * T
    Pm[po + 2] = p11 + qr * T


@nb.njit(cache=True, inline="always")
def kf_axis_update(x, xo, Pm, po, z, R):
    """Update axis ``[bias, drift]`` with a measurement ``z`` of the bias of variance ``R``."""
    p00, p01, p11 = Pm[po], Pm[po + 1], Pm[po + 2]
    sv = p00 + R
    k0, k1 = p00 / sv, p01 / sv
    nu = z - x[xo]
    x[xo] += k0 * nu
    x[xo + 1] += k1 * nu
    Pm[po] = (1.0 - k0) * p00
    Pm[po + 1] = (1.0 - k0) * p01
    Pm[po + 2] = p11 - k1 * p01


@nb.njit(cache=True)
def gated_update(x, Pm, jump, ax, z, R):
    """:func:`kf_axis_update` of axis ``ax`` behind the innovation gate (:data:`GATE`);
    ``jump[ax]`` counts the innovations beyond it in a row. Returns whether ``z`` was taken."""
    nu = z - x[2 * ax]
    if nu * nu > GATE * GATE * (Pm[3 * ax] + R):
        if jump[ax] == 0.0:  # an outlier, until the next one says otherwise
            jump[ax] = 1.0
            return False
        Pm[3 * ax] += nu * nu  # the bias jumped: as uncertain as the jump
    jump[ax] = 0.0
    kf_axis_update(x, 2 * ax, Pm, 3 * ax, z, R)
    return True


@nb.njit(cache=True, inline="always")
def local_level(w0, w1, w2, l0, l1, l2):
    """The direction ``w`` (world ENU) in local-level angles about the unit direction ``l``:
    ``(wrap(az_w − az_l)·cos el_l, el_w − el_l)`` — the inverse of the tracker's offset."""
    h = math.hypot(l0, l1)
    dx = wrap(math.atan2(w0, w1) - math.atan2(l0, l1)) * h
    de = math.atan2(w2, math.hypot(w0, w1)) - math.atan2(l2, h)
    return dx, de


@nb.njit(cache=True, inline="always")
def _angles(w0, w1, w2, az_p, el_p, h):
    """:func:`local_level` about a direction given by its azimuth, elevation and ``cos el``."""
    return (wrap(math.atan2(w0, w1) - az_p) * h, math.atan2(w2, math.hypot(w0, w1)) - el_p)


@nb.njit(cache=True, inline="always")
def _moved(az_p, el_p, h, xel, el):
    """:func:`offset_direction` about a direction given by its azimuth, elevation, ``cos el``."""
    e = el_p + el
    az = az_p + xel / max(h, 1e-9)
    ce = math.cos(e)
    return ce * math.sin(az), ce * math.cos(az), math.sin(e)


@nb.njit(cache=True, inline="always")
def offset_direction(l0, l1, l2, xel, el):
    """The unit direction ``l`` moved by the local-level offset ``(xel, el)``, as the tracker
    moves it: ``az' = az + xel/cos el``, ``el' = el + el_off``."""
    h = math.hypot(l0, l1)
    el_p = math.atan2(l2, h) + el
    az_p = math.atan2(l0, l1) + xel / max(h, 1e-9)
    ce = math.cos(el_p)
    return ce * math.sin(az_p), ce * math.cos(az_p), math.sin(el_p)


@nb.njit(cache=True, inline="always")
def _mul(A, B):
    """The product of two row-major 3×3 tuples."""
    return (A[0] * B[0] + A[1] * B[3] + A[2] * B[6], A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
            A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
            A[3] * B[0] + A[4] * B[3] + A[5] * B[6], A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
            A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
            A[6] * B[0] + A[7] * B[3] + A[8] * B[6], A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
            A[6] * B[2] + A[7] * B[5] + A[8] * B[8])


@nb.njit(cache=True, inline="always")
def aperture_to_world(f, dh, rap, roll, pitch, yaw, q0, q1, q2):
    """``R_WV(rpy)·R_VD(q)·R_DA`` (row-major 9-tuple) under the estimated attitude and joint
    angles: its last column is the boresight in the world frame."""
    R, _, _, _ = chain_frames(f, dh, q0, q1, q2)
    A = (f[rap], f[rap + 1], f[rap + 2], f[rap + 3], f[rap + 4], f[rap + 5], f[rap + 6],
         f[rap + 7], f[rap + 8])
    return _mul(rpy_rotation(roll, pitch, yaw), _mul(R, A))


@nb.njit(cache=True, inline="always")
def _apply(M, a0, a1, a2):
    return (M[0] * a0 + M[1] * a1 + M[2] * a2, M[3] * a0 + M[4] * a1 + M[5] * a2,
            M[6] * a0 + M[7] * a1 + M[8] * a2)


@nb.njit(cache=True)
def world_of_aperture(f, dh, rap, roll, pitch, yaw, q0, q1, q2, a0, a1, a2):
    """An aperture-frame direction ``a`` in the world frame under the estimated attitude and joint
    angles: ``R_WV(rpy)·R_VD(q)·R_DA·a``."""
    return _apply(aperture_to_world(f, dh, rap, roll, pitch, yaw, q0, q1, q2), a0, a1, a2)


@nb.njit(cache=True, inline="always")
def spiral(t, spacing, speed, radius):
    """The search pattern at search time ``t``: an Archimedean spiral ``r = spacing·φ/2π`` run
    at the linear speed ``speed`` (arc length ``s ≈ π r²/spacing``) out to ``radius`` and back
    along itself, repeatedly."""
    smax = math.pi * radius * radius / spacing
    sa = (speed * t) % (2.0 * smax)
    if sa > smax:
        sa = 2.0 * smax - sa
    r = math.sqrt(spacing * sa / math.pi)
    phi = 2.0 * math.pi * r / spacing
    return r * math.cos(phi), r * math.sin(phi)


@nb.njit(cache=True)
def conical_solve(acc, kappa):
    """The conical scan's least-squares fit over one turn: ``acc`` = sums of (1, x, y, xx, xy,
    yy, Y, xY, yY), ``Y = L + κ(x² + y²)``; returns ``(e_x, e_y, S_inv_xx, S_inv_xy, S_inv_yy)``,
    ``e = slope/(2κ)`` the satellite's offset from the origin of ``(x, y)`` and the inverse of
    the regressors' scatter (NaN when it is singular)."""
    n, sx, sy = acc[0], acc[1], acc[2]
    cxx = acc[3] - sx * sx / n
    cxy = acc[4] - sx * sy / n
    cyy = acc[5] - sy * sy / n
    cxl = acc[7] - sx * acc[6] / n
    cyl = acc[8] - sy * acc[6] / n
    det = cxx * cyy - cxy * cxy
    if not det > 0.0:
        return math.nan, math.nan, math.nan, math.nan, math.nan
    ixx, ixy, iyy = cyy / det, -cxy / det, cxx / det
    gx = ixx * cxl + ixy * cyl
    gy = ixy * cxl + iyy * cyl
    return gx / (2.0 * kappa), gy / (2.0 * kappa), ixx, ixy, iyy


@nb.njit(cache=True, inline="always")
def level_variance_db2(cn0_dbhz, bandwidth, T):
    """Variance [dB²] of one level reading: ``(10/ln 10)²·(2·C/N0 + B)/T/(C/N0)²`` (the square-law
    detector, :func:`workbench.models.rf.level_sigma_db`)."""
    c = 10.0 ** (cn0_dbhz / 10.0)
    g = 10.0 / math.log(10.0)
    return g * g * (2.0 * c + bandwidth) / T / (c * c)


@nb.njit(cache=True, inline="always")
def _pattern(f, i, s):
    """The pattern added to the bias: the search spiral, the scan circle, the step (held between
    beacon samples: the component runs at the beacon's rate)."""
    if s[S.mode] == SEARCH:
        return spiral(s[S.t_s], f[P.spacing], f[P.speed], f[P.radius])
    m = i[I.method]
    if m == CONICAL:
        n = i[I.scan_n]
        ph = 2.0 * math.pi * s[S.scan_k] / n
        return f[P.scan_r] * math.cos(ph), f[P.scan_r] * math.sin(ph)
    if m == STEP:
        ph = np.int64(s[S.phase])
        sign = 1.0 if ph % 2 == 0 else -1.0
        if ph < 2:
            return sign * f[P.step], 0.0
        return 0.0, sign * f[P.step]
    return 0.0, 0.0


@nb.njit(cache=True, inline="always")
def _centre(s, i, a):
    """The centre the pattern is drawn about: the bias (held over a step-track pair and a
    conical-scan turn)."""
    if s[S.mode] != SEARCH:
        if i[I.method] == STEP:
            return s[S.hold + a]
        if i[I.method] == CONICAL:
            return s[S.c0 + a]
    return s[S.x + 2 * a]


@nb.njit(cache=True, inline="always")
def _write_offset(f, i, s, bus):
    px, py = _pattern(f, i, s)
    o = i[I.out]
    bus[o] = _centre(s, i, 0) + px
    bus[o + 1] = _centre(s, i, 1) + py


@nb.njit(cache=True)
def _predict_los(f, i, s, bus, k):
    """The tracker's prediction of the line of sight: its dead reckoning on the GNSS velocity
    (integrated here at the beacon's rate) and its recomputation every ``geometry_period_s``
    (``geometry_every`` plant steps; 0: once), at the same times as the tracker's."""
    v = i[I.velocity]
    if v >= 0 and s[S.geo] == 1.0:
        for c in range(3):
            s[S.disp + c] += f[P.Tb] * bus[v + c]
    gp = i[I.geometry_every]
    epoch = k // gp if gp > 0 else 0
    if s[S.geo] == 0.0 or gp > 0 and epoch != np.int64(s[S.epoch]):
        t = bus[B.TIME] if s[S.geo] == 0.0 else epoch * gp * f[P.dt]
        lat, lon = site_after_displacement_nb(f[P.site], f[P.site + 1], s[S.disp], s[S.disp + 1])
        line_of_sight_nb(f[P.sat:P.sat + SAT_SIZE], t, lat, lon, f[P.site + 2] + s[S.disp + 2],
                         s[S.los:S.los + 3])
        l0, l1, l2 = s[S.los], s[S.los + 1], s[S.los + 2]
        h = math.hypot(l0, l1)
        s[S.pang], s[S.pang + 1], s[S.pang + 2] = math.atan2(l0, l1), math.atan2(l2, h), h
        s[S.epoch] = epoch
    s[S.geo] = 1.0


@nb.njit(cache=True)
def _enter_track_from_search(f, s):
    """Hand over from the search: the bias where the boresight was when the detector saw the
    level, its variance a uniform disc of radius θ3/2 (the −3 dB contour)."""
    for a in range(2):
        s[S.x + 2 * a] = s[S.lev + a]
        s[S.P + 3 * a] = f[P.P_acq]
        s[S.P + 3 * a + 1] = 0.0
        s[S.jump + a] = 0.0
    s[S.mode], s[S.t_mode], s[S.locked] = TRACK, 0.0, 0.0
    _reset_method(s)


@nb.njit(cache=True)
def _reset_method(s):
    s[S.scan_k], s[S.phase], s[S.step_k] = 0.0, 0.0, 0.0
    for j in range(9):
        s[S.acc + j] = 0.0
    for j in range(6):
        s[S.sums + j] = 0.0
    for a in range(2):
        s[S.c0 + a] = s[S.x + 2 * a]
        s[S.hold + a] = s[S.x + 2 * a]


@nb.njit(cache=True)
def _measure(f, i, s, bus, raw, cn0, M, px, py):
    """The method's measurement of the bias, and the filter's update with it."""
    m = i[I.method]
    xs, Ps = s[S.x:S.x + 4], s[S.P:S.P + 6]
    if m == MONOPULSE:
        bc = i[I.beacon]
        if bus[bc + 3] < 1.0:
            return
        ex, ey = bus[bc + 1], bus[bc + 2]
        ez = math.sqrt(max(1.0 - ex * ex - ey * ey, 0.0))
        m0, m1, m2 = _apply(M, ex, ey, ez)
        mx, my = _angles(m0, m1, m2, s[S.pang], s[S.pang + 1], s[S.pang + 2])
        zx = s[S.dly] + (mx - px)  # the error turned now, on the boresight of its time
        zy = s[S.dly + 1] + (my - py)
        c = 10.0 ** (cn0 / 10.0)
        R = 1.0 / (f[P.slope] * f[P.slope] * 2.0 * c * f[P.T])
        js = s[S.jump:S.jump + 2]
        gated_update(xs, Ps, js, 0, zx, R)
        gated_update(xs, Ps, js, 1, zy, R)
        s[S.meas], s[S.meas + 1] = zx, zy
    elif m == CONICAL:
        x = s[S.lev] - s[S.c0]
        y = s[S.lev + 1] - s[S.c0 + 1]
        Y = raw + f[P.kappa] * (x * x + y * y)
        acc = s[S.acc:S.acc + 9]
        acc[0] += 1.0
        acc[1] += x
        acc[2] += y
        acc[3] += x * x
        acc[4] += x * y
        acc[5] += y * y
        acc[6] += Y
        acc[7] += x * Y
        acc[8] += y * Y
        s[S.scan_k] += 1.0
        if s[S.scan_k] >= i[I.scan_n]:
            ex, ey, ixx, _, iyy = conical_solve(acc, f[P.kappa])
            if math.isfinite(ex):
                var = level_variance_db2(cn0, f[P.bandwidth], f[P.T])
                g = 1.0 / (2.0 * f[P.kappa])
                zx, zy = s[S.c0] + ex, s[S.c0 + 1] + ey
                js = s[S.jump:S.jump + 2]
                gated_update(xs, Ps, js, 0, zx, var * ixx * g * g)
                gated_update(xs, Ps, js, 1, zy, var * iyy * g * g)
                s[S.meas], s[S.meas + 1] = zx, zy
            for j in range(9):
                acc[j] = 0.0
            s[S.scan_k] = 0.0
            s[S.c0], s[S.c0 + 1] = s[S.x], s[S.x + 2]
    else:  # step-track
        ph = np.int64(s[S.phase])
        ax = 0 if ph < 2 else 1
        s[S.step_k] += 1.0
        dwell, avg = i[I.dwell_n], i[I.avg_n]
        if s[S.step_k] > dwell - avg:  # the second half of the dwell: average
            s[S.sums] += raw
            s[S.sums + 1] += s[S.lev + ax]
            s[S.sums + 2] += 1.0
        if s[S.step_k] >= dwell:
            s[S.step_k] = 0.0
            if ph % 2 == 0:  # the + dwell done: keep its means
                s[S.sums + 3] = s[S.sums] / s[S.sums + 2]
                s[S.sums + 4] = s[S.sums + 1] / s[S.sums + 2]
            else:  # the pair done: the gradient
                lm, xm = s[S.sums] / s[S.sums + 2], s[S.sums + 1] / s[S.sums + 2]
                lp, xp = s[S.sums + 3], s[S.sums + 4]
                half = 0.5 * (xp - xm)
                if half > 0.25 * f[P.step]:  # the servo did step
                    z = 0.5 * (xp + xm) + (lp - lm) / (4.0 * f[P.kappa] * half)
                    var = 2.0 * level_variance_db2(cn0, f[P.bandwidth], f[P.T]) / avg \
                        + f[P.scint_pair]
                    g = 1.0 / (4.0 * f[P.kappa] * half)
                    gated_update(xs, Ps, s[S.jump:S.jump + 2], ax, z, var * g * g)
                    s[S.meas + ax] = z
                s[S.hold], s[S.hold + 1] = s[S.x], s[S.x + 2]
            s[S.sums], s[S.sums + 1], s[S.sums + 2] = 0.0, 0.0, 0.0
            s[S.phase] = (ph + 1) % 4


@step_kernel
def rf_track_step(f, i, s, bus, k):
    """One beacon sample (the component runs at the beacon's rate): the prediction, the level,
    the boresight, the filter, the state machine and the method's measurement."""
    _predict_los(f, i, s, bus, k)
    T = f[P.Tb]
    bc = i[I.beacon]
    raw = bus[bc]
    first = s[S.init] == 0.0
    s[S.cn0f] = raw if first else f[P.cn0_a] * s[S.cn0f] + (1.0 - f[P.cn0_a]) * raw
    cn0 = s[S.cn0f]
    # the estimated boresight about the prediction, now, through the delay, through the detector
    at, an = i[I.attitude], i[I.angles]
    roll, pitch, yaw = bus[at], bus[at + 1], bus[at + 2]
    q0, q1, q2 = bus[an], bus[an + 1], bus[an + 2]
    M = aperture_to_world(f, P.dh, P.R_ap, roll, pitch, yaw, q0, q1, q2)
    px, py = _angles(M[2], M[5], M[8], s[S.pang], s[S.pang + 1], s[S.pang + 2])
    n = i[I.nlat]
    if first:
        for j in range(n):
            s[RING + 2 * j], s[RING + 2 * j + 1] = px, py
        s[S.lag], s[S.lag + 1] = px, py
    dx, dy = px, py
    if n > 0:  # the beacon's delay line: read the entry of n samples ago, write this one
        r = RING + 2 * np.int64(s[S.rpos])
        dx, dy = s[r], s[r + 1]
        s[r], s[r + 1] = px, py
        s[S.rpos] = (np.int64(s[S.rpos]) + 1) % n
    s[S.dly], s[S.dly + 1] = dx, dy
    a = f[P.lag_a]  # the level detector's lag, as the beacon: the output before the update
    if a > 0.0:
        lx, ly = s[S.lag], s[S.lag + 1]
        s[S.lag], s[S.lag + 1] = a * lx + (1.0 - a) * dx, a * ly + (1.0 - a) * dy
        s[S.lev], s[S.lev + 1] = lx, ly
    else:
        s[S.lev], s[S.lev + 1] = dx, dy
    # the filter's prediction
    for ax in range(2):
        kf_axis_predict(s[S.x:S.x + 4], 2 * ax, s[S.P:S.P + 6], 3 * ax, T, f[P.qb + ax],
                        f[P.qr + ax])
    # the state machine
    s[S.t_good] = s[S.t_good] + T if cn0 >= f[P.lock] else 0.0
    s[S.t_bad] = s[S.t_bad] + T if cn0 < f[P.loss] else 0.0
    s[S.t_mode] += T
    mode = s[S.mode]
    if mode == SEARCH:
        s[S.t_s] += T
        if cn0 >= f[P.lock]:
            _enter_track_from_search(f, s)
    elif mode == TRACK:
        if s[S.t_bad] >= f[P.loss_dwell] - 1e-9:
            if s[S.ever] == 1.0:
                s[S.mode], s[S.t_mode] = LOST, 0.0
            else:  # never locked on this one: back to the search, where it was
                s[S.mode] = SEARCH
            s[S.locked] = 0.0
        else:
            if s[S.locked] == 0.0 and s[S.t_good] >= f[P.lock_dwell] - 1e-9:
                s[S.locked], s[S.ever] = 1.0, 1.0
            if cn0 >= f[P.loss]:
                _measure(f, i, s, bus, raw, cn0, M, px, py)
    else:  # LOST: coast on the INS
        if cn0 >= f[P.lock]:
            s[S.mode], s[S.t_mode] = TRACK, 0.0
            _reset_method(s)
        elif s[S.t_mode] >= f[P.reacquire] - 1e-9:
            s[S.mode], s[S.t_s], s[S.ever] = SEARCH, 0.0, 0.0
    # the outputs
    if s[S.mode] != TRACK:
        s[S.locked] = 0.0
    s[S.init] = 1.0
    o = i[I.out]
    _write_offset(f, i, s, bus)
    bx, by = s[S.x], s[S.x + 2]
    bus[o + 2], bus[o + 3] = bx, by
    bus[o + 4], bus[o + 5] = math.sqrt(s[S.P]), math.sqrt(s[S.P + 3])
    bus[o + 6], bus[o + 7] = s[S.x + 1], s[S.x + 3]
    bus[o + 8], bus[o + 9] = s[S.meas], s[S.meas + 1]
    bus[o + 10], bus[o + 11], bus[o + 12] = cn0, s[S.locked], s[S.mode]
    e0, e1, e2 = _moved(s[S.pang], s[S.pang + 1], s[S.pang + 2], bx, by)
    bus[o + 13], bus[o + 14], bus[o + 15] = e0, e1, e2


# --------------------------------------------------------------------------------------------- design
def beam_constants(antenna) -> dict[str, float]:
    """``theta3`` [rad], the level's boresight curvature ``kappa`` [dB/rad²] (``L ≈ κθ²``: from
    ``E ≈ 1 − D(0)u²/2``, ``κ = (10/ln 10)·D(0)·k²``, ``k = πL/λ``) and the monopulse ``slope``
    ``s = c·k·D(0)`` [1/rad] (the difference/sum ratio per radian, the beacon's calibration) —
    for a panel, the mean curvature of its two planes, the wider beam and the smaller slope
    (:mod:`workbench.models.rf`'s ``boresight_d0``, ``difference_normalisation``,
    ``aperture_axes``: the beacon receiver's own)."""
    d0, c = boresight_d0(antenna), difference_normalisation(antenna)
    ks, ths = aperture_axes(antenna)
    kappa = 10.0 / math.log(10.0) * d0 * float(np.mean([k * k for k in ks]))
    return {"theta3": max(ths), "kappa": kappa, "slope": c * min(ks) * d0}


def expected_peak_cn0(beacon, antenna, slant_range_m: float) -> float:
    """C/N0 [dB-Hz] on the beam's peak from the beacon's declared link budget (its EIRP, the
    antenna's peak gain over the system temperature, the atmospheric loss) at the slant range:
    :func:`workbench.models.rf.link_of`, the receiver's own link."""
    return float(link_of(beacon, antenna).cn0_dbhz(slant_range_m))


def design(T: float, qb: float, qr: float, R: float) -> dict[str, float]:
    """The steady state of one axis' filter at a constant measurement variance ``R`` every ``T``:
    the DARE's a-priori covariance and gain (:func:`estimators._riccati.steady_state`), the
    a-posteriori bias σ, and the loop's bandwidth ``K_b/(2πT)`` [Hz] (a first-order loop)."""
    F = np.array([[1.0, T], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    Q = np.array([[qb * T + qr * T ** 3 / 3.0, qr * T * T / 2.0], [qr * T * T / 2.0, qr * T]])
    Pm, K = steady_state(F, H, Q, np.array([[R]]))
    post = (np.eye(2) - K @ H) @ Pm
    return {"P_prior": float(Pm[0, 0]), "sigma": math.sqrt(max(post[0, 0], 0.0)), "P_post": post,
            "k_bias": float(K[0, 0]), "k_drift": float(K[1, 0]),
            "bandwidth_hz": float(K[0, 0]) / (2.0 * math.pi * T)}


def coast_time(P_post, qb: float, qr: float, sigma: float) -> float:
    """How long the filter's bias 1σ stays below ``sigma`` coasting from the covariance
    ``P_post`` (the prediction in closed form: ``P00 + 2P01·t + P11·t² + qb·t + qr·t³/3``) [s]."""
    t = np.geomspace(1e-3, 1e6, 4000)
    var = P_post[0, 0] + 2 * P_post[0, 1] * t + P_post[1, 1] * t * t + qb * t + qr * t ** 3 / 3
    over = np.flatnonzero(var > sigma * sigma)
    return float(t[over[0]]) if over.size else float(t[-1])


def _attitude_chain(cfg, ctx):
    """The attitude source (a slot name), the INS section behind it (None if unknown) and the
    ``ins-gyro`` section that propagates it (None for another source)."""
    config = ctx.scenario.config
    source = cfg.attitude or (getattr(config.tracking, "attitude", None)
                              if config.tracking is not None else None)
    if source is None or source == "installed":
        raise WorkbenchError(f"{ctx.where}.attitude: RF tracking needs the terminal's estimated "
                             f"vehicle attitude (an attitude estimator such as "
                             f"[estimators.nav] type = \"ins-gyro\", or an ahrs sensor)")
    if "." in source:
        if not ctx.has(f"{source}:attitude"):
            raise WorkbenchError(f"{ctx.where}.attitude: {source!r} gives no attitude_* values")
        est = (config.estimators or {}).get(source.split(".", 1)[1]) \
            if source.startswith("estimators.") else None
        ins_name = getattr(est, "ins", None)
        ins = ctx.sensor_config(ins_name) if ins_name else None
        return f"{source}:attitude", ins, est if getattr(est, "type", "") == "ins-gyro" else None
    ins = ctx.sensor_config(source)
    if ins is None or ins.type != "ahrs":
        raise WorkbenchError(f"{ctx.where}.attitude: no ahrs sensor named {source!r}")
    return f"sensors.{source}", ins, None


def attitude_error_process(ins, nav, ctx) -> dict[str, np.ndarray]:
    """What the terminal's attitude error does, from the declared specs, per component (tilt,
    heading) [rad, s]: ``sigma`` the declared 1σ, and the spectral densities of the error of the
    attitude the terminal points with — ``qb`` [rad²/s] (its random-walk part) and ``qr``
    [rad²/s³] (its integrated random-walk part) — and ``rate`` the 1σ of its rate [rad/s].

    The INS's error is white noise ``σ_w`` per sample (``noise_deg``, ``heading_noise_deg``) plus
    a Gauss–Markov drift of σ ``σ_d = √(σ² − σ_w²)`` (the declared σ's slow part: drift and, for an
    accelerometer-levelled AHRS, its dynamic levelling error) and correlation time τ
    (``drift_time_s``). Propagated by ``ins-gyro`` (``nav``), the attitude follows the INS through
    a low-pass of time constant ``τ_f = T/K`` (``K`` its Kalman gain per INS period ``T``,
    :func:`estimators.ins_gyro.design_gains`) and the gyro between: at the frequencies the RF
    filter works at (≫ 1/τ, 1/τ_f) the drift through the low-pass is an integrated random walk,
    ``S(ω) → 2σ_d²/(τ·τ_f²·ω⁴)``, i.e. ``qr = 2σ_d²/(τ·τ_f²)``, and the white noise's
    corrections ``K·w`` each ``T`` plus the gyro's ARW a random walk, ``qb = K²σ_w²/T + ARW²``;
    the rate's variance ``σ_d²/(τ_f(τ + τ_f))``. Used raw (no ``ins-gyro``), the INS's own
    error: its drift's increments ``2σ_d²/τ`` and its white noise's sample-to-sample jumps
    ``2σ_w²/T``, a random walk."""
    from estimators._specs import gyro_noise
    from estimators.ins_gyro import design_gains
    from workbench.scoring.compliance import declared_attitude_accuracy

    zero = np.zeros(2)
    if ins is None:
        return {"sigma": zero, "qb": zero, "qr": zero, "rate": zero}
    sigma = np.array(declared_attitude_accuracy(ins)) * DEG
    white = np.array([ins.noise_deg, ins.heading_noise_deg]) * DEG
    slow = np.sqrt(np.maximum(sigma ** 2 - white ** 2, 0.0))
    tau = ins.drift_time_s
    T = ctx.every(ins.rate_hz, "rate_hz") * ctx.dt
    if nav is None:
        return {"sigma": sigma, "qb": 2.0 * slow ** 2 / tau + 2.0 * white ** 2 / T, "qr": zero,
                "rate": np.sqrt(2.0 * slow ** 2 / tau / T)}
    gyro = ctx.sensor_config(nav.gyro)
    arw, walk = gyro_noise(gyro)
    if nav.time_constant_s is not None:
        gain = np.full(2, min(1.0, T / nav.time_constant_s))
    else:
        gain = np.array([design_gains(T, arw, walk, w)[0] for w in white])
    tau_f = T / gain
    return {"sigma": sigma, "qb": gain ** 2 * white ** 2 / T + arw ** 2,
            "qr": 2.0 * slow ** 2 / (tau * tau_f ** 2),
            "rate": np.sqrt(slow ** 2 / (tau_f * (tau + tau_f)))}


@ESTIMATORS.register("rf-track", RfTrackConfig, SPEC, rf_track_step,
                     "RF-aided tracking: monopulse / conical scan / step-track Kalman filter of "
                     "the line-of-sight error, search, lock and loss")
def build_rf_track(cfg: RfTrackConfig, ctx) -> Model:
    config = ctx.scenario.config
    beacon = ctx.sensor_config(cfg.beacon)
    if beacon is None or beacon.type != "beacon":
        raise WorkbenchError(f"{ctx.where}.beacon: no beacon receiver (type \"beacon\") named "
                             f"{cfg.beacon!r} in this scenario")
    if cfg.method == "monopulse" and beacon.feed != "monopulse":
        raise WorkbenchError(f"{ctx.where}.method: monopulse needs a monopulse feed (set "
                             f"sensors.{cfg.beacon}.feed = \"monopulse\")")
    attitude, ins, nav = _attitude_chain(cfg, ctx)
    if ctx.has("estimator:angle"):
        angles = "estimator:angle"
    else:
        encoders = [n for n, s in (config.sensors or {}).items() if s.type == "encoder"]
        name = cfg.encoder or (encoders[0] if encoders else None)
        if name is None:
            raise WorkbenchError(f"{ctx.where}.encoder: no joint angles (add a joint estimator "
                                 f"[estimator] or an encoder sensor)")
        angles = f"sensors.{name}"
    tracking = config.tracking
    every_tr = ctx.every(getattr(tracking, "rate_hz", None), "tracking.rate_hz")
    dt_tr = every_tr * ctx.dt
    position = getattr(tracking, "position", None)
    ephemeris = bool(getattr(tracking, "ephemeris", False))
    sat = config.satellite
    known = GeoSatellite.from_deg(sat.longitude_deg, sat.inclination_deg if ephemeris else 0.0,
                                  sat.raan_deg, sat.epoch_s)
    moving = position is not None or (ephemeris and sat.inclination_deg > 0)
    period = getattr(tracking, "geometry_period_s", 1.0)
    geometry_every = max(1, round(period / dt_tr)) * every_tr if moving else 0  # plant steps
    site = (math.radians(config.site.latitude_deg), math.radians(config.site.longitude_deg),
            config.site.altitude_m)
    seen = look(known, 0.0, *site)
    el = float(seen.elevation)
    slant = float(seen.range)

    # the beacon: its period, delay and lag; the beam
    every_b = ctx.every(beacon.rate_hz, f"sensors.{cfg.beacon}.rate_hz")
    Tb = every_b * ctx.dt
    nlat = ctx.steps(beacon.latency_s, Tb, f"sensors.{cfg.beacon}.latency_s", "beacon samples")
    tau = beacon.time_constant_s
    lag_a = math.exp(-Tb / tau) if tau > 0 else 0.0
    antenna = aperture_of(beacon)
    beam = beam_constants(antenna)
    if cfg.beamwidth_deg is not None:  # a Gaussian beam of this width
        beam["theta3"] = cfg.beamwidth_deg * DEG
        beam["kappa"] = GAUSS_DB / beam["theta3"] ** 2
    th3 = beam["theta3"]
    peak = expected_peak_cn0(beacon, antenna, slant)
    lock = peak - LOCK_MARGIN_DB if cfg.lock_cn0_dbhz is None else cfg.lock_cn0_dbhz
    loss = peak - LOSS_MARGIN_DB if cfg.loss_cn0_dbhz is None else cfg.loss_cn0_dbhz
    if loss > lock:
        raise WorkbenchError(f"{ctx.where}.loss_cn0_dbhz: {loss:g} dB-Hz is above the lock "
                             f"threshold {lock:g} dB-Hz (it would lose what it locks)")

    # the prediction's declared error (the search) and the filter's process noise: the attitude
    # error seen along the line of sight (heading·cos el and tilt·sin el across it, tilt along
    # elevation), and the satellite's own motion the prediction does not know
    proc = attitude_error_process(ins, nav, ctx)
    ce2, se2 = math.cos(el) ** 2, math.sin(el) ** 2
    to_ll = np.array([[se2, ce2], [1.0, 0.0]])  # (tilt, heading) variances → (xel, el)
    var_att = to_ll @ proc["sigma"] ** 2
    # the satellite's excursions (geocentric angles: box, and the inclination without an
    # ephemeris) seen from the site are larger by R_GEO/range (the satellite is nearer the site)
    sat_amp = math.hypot(math.radians(sat.box_ew_deg), math.radians(sat.box_ns_deg))
    if not ephemeris:
        sat_amp = math.hypot(sat_amp, math.radians(sat.inclination_deg))
    sat_amp *= GEO_RADIUS / slant
    var_pred = var_att + sat_amp ** 2 / 2.0  # a sinusoid of amplitude A has a variance A²/2
    if cfg.bias_walk_deg_per_sqrt_s is not None:
        qb = np.full(2, (cfg.bias_walk_deg_per_sqrt_s * DEG) ** 2)
    else:
        qb = np.maximum(to_ll @ proc["qb"], Q_FLOOR)
    if cfg.drift_walk_deg_per_s_per_sqrt_s is not None:
        qr = np.full(2, (cfg.drift_walk_deg_per_s_per_sqrt_s * DEG) ** 2)
    else:
        qr = np.maximum(to_ll @ proc["qr"] + sat_amp ** 2 * OMEGA_EARTH ** 3, Q_FLOOR)
    # the rate prior: the attitude error's and a sinusoid of the satellite's size's
    P0_drift = to_ll @ proc["rate"] ** 2 + (sat_amp * OMEGA_EARTH) ** 2 + Q_FLOOR

    # acquisition
    # 3σ of the attitude error, plus the whole of the satellite's excursion (a bound, not a σ)
    radius = (3.0 * math.sqrt(float(var_att.sum())) + sat_amp if cfg.search_radius_deg is None
              else cfg.search_radius_deg * DEG)
    spacing = 0.75 * th3 if cfg.search_spacing_deg is None else cfg.search_spacing_deg * DEG
    radius = max(radius, spacing)
    response = beacon.latency_s + tau + Tb + cfg.cn0_time_constant_s
    speed = th3 / (10.0 * response) if cfg.search_rate_deg_s is None \
        else cfg.search_rate_deg_s * DEG
    cn0_a = math.exp(-Tb / cfg.cn0_time_constant_s) if cfg.cn0_time_constant_s > 0 else 0.0
    P_acq = (th3 / 2.0) ** 2 / 4.0

    # the methods
    scan_r = 0.1 * th3 if cfg.scan_radius_deg is None else cfg.scan_radius_deg * DEG
    scan_n = 20 if cfg.scan_hz is None else max(3, round(1.0 / (cfg.scan_hz * Tb)))
    step = 0.1 * th3 if cfg.step_deg is None else cfg.step_deg * DEG
    dwell = 2.0 * (beacon.latency_s + 3.0 * tau + Tb) if cfg.dwell_s is None else cfg.dwell_s
    dwell_n = max(2, round(dwell / Tb))
    avg_n = max(1, dwell_n // 2)
    # the scintillation's change between the two dwells' means (a Gauss–Markov process)
    sc, tc = beacon.scintillation_db, beacon.scintillation_time_s
    scint_pair = 2.0 * sc * sc * (1.0 - math.exp(-dwell_n * Tb / tc))

    # the measurement variance at the expected peak, for the design figures and the coasting
    if cfg.method == "monopulse":
        R_nom = 1.0 / (beam["slope"] ** 2 * 2.0 * 10.0 ** (peak / 10.0) * Tb)
        T_meas = Tb
    elif cfg.method == "conical-scan":
        var = float((10.0 / math.log(10.0)) ** 2 * (2.0 * 10 ** (peak / 10) + beacon.noise_bandwidth_hz)
                    / Tb / 10 ** (peak / 5))
        R_nom = var / (scan_n * scan_r ** 2 / 2.0) / (2.0 * beam["kappa"]) ** 2
        T_meas = scan_n * Tb
    else:
        var = float((10.0 / math.log(10.0)) ** 2 * (2.0 * 10 ** (peak / 10) + beacon.noise_bandwidth_hz)
                    / Tb / 10 ** (peak / 5))
        R_nom = (2.0 * var / avg_n + scint_pair) / (4.0 * beam["kappa"] * step) ** 2
        T_meas = 4 * dwell_n * Tb  # each axis once per four dwells
    if cfg.reacquire_after_s is not None:
        reacquire = cfg.reacquire_after_s
    else:  # coast until 3σ of the held bias reaches θ3/2 (the satellite may be off the −3 dB beam)
        reacquire = min(coast_time(design(T_meas, float(qb[a]), float(qr[a]), R_nom)["P_post"],
                                   float(qb[a]), float(qr[a]), th3 / 6.0) for a in range(2))

    sources = {"attitude": attitude, "angles": angles,
               "velocity": f"sensors.{position}" if position is not None else None}
    x0 = np.zeros(4)
    P0 = np.array([var_pred[0], 0.0, P0_drift[0], var_pred[1], 0.0, P0_drift[1]])
    return Model(
        params={"sat": pack_satellite(known), "site": site,
                "dh": ctx.plant.dh_array, "R_ap": aperture_rotation(ctx.plant.boresight),
                "Tb": Tb, "lag_a": lag_a, "kappa": beam["kappa"], "slope": beam["slope"],
                "bandwidth": beacon.noise_bandwidth_hz, "T": Tb, "lock": lock, "loss": loss,
                "lock_dwell": cfg.lock_dwell_s, "loss_dwell": cfg.loss_dwell_s,
                "reacquire": reacquire, "cn0_a": cn0_a, "radius": radius, "spacing": spacing,
                "speed": speed, "P_acq": P_acq, "qb": qb, "qr": qr, "scan_r": scan_r,
                "step": step, "scint_pair": scint_pair, "dt": ctx.dt},
        ints={"every_b": every_b, "nlat": nlat, "method": METHODS[cfg.method],
              "geometry_every": geometry_every, "scan_n": scan_n,
              "dwell_n": dwell_n, "avg_n": avg_n},
        state={"x": x0, "P": P0, "mode": SEARCH}, state_tail=np.zeros(2 * max(nlat, 1)),
        sources=sources, every=every_b)
