"""Vehicle motion w(t): the moving base the antenna rides on.

Four profiles, chosen by the ``profile`` key of the scenario's vehicle section:

- ``static``: a fixed attitude (bench test, parked vehicle);
- ``ship``: sums of sinusoids per axis, defaults after the usual maritime VSAT spec
  (roll ±25° at 8 s, pitch ±15° at 6 s, yaw ±8° at 15 s, heave ±1.5 m at 10 s);
- ``land``: rough-road vibration as a random-phase multisine plus seeded, smooth turns;
- ``recorded``: a logged attitude track interpolated by a C² cubic spline.

Every profile is analytic (or a spline), so rates and accelerations are exact derivatives of the
attitude, never separately generated signals that could disagree with it. All randomness is drawn
from the run's generator in :func:`build`; :meth:`VehicleMotion.sample` is a pure function of ``t``,
so chunked and one-shot sampling give the same bits.

Frames: ``world`` is local ENU, ``vehicle`` is x forward, y left, z up;
``R_world_vehicle = Rz(yaw)·Ry(pitch)·Rx(roll)`` and yaw is the ENU angle from East, counter-clockwise.
A config ``heading_deg`` is a compass heading (from North, clockwise): yaw = π/2 − heading. Yaw is
returned continuous (not wrapped), so that it differentiates cleanly.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Annotated, Any, Literal

import numba as nb
import numpy as np
from pydantic import Field, TypeAdapter, model_validator

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.components.schema import Fraction, NonNegative, Positive, Section, rad
from workbench.errors import ParameterError, WorkbenchError
from workbench.models.csvio import read_table

Heading = Annotated[float, Field(ge=-360, le=360)]
Amplitude = Annotated[float, Field(ge=0, le=90)]
"""An angle amplitude [deg]; beyond 90° an Euler-angle description of a hull makes no sense."""


# --------------------------------------------------------------------------------------------- config
class StaticVehicle(Section):
    """A vehicle at rest with a fixed attitude (angles in degrees, heading from North clockwise)."""

    profile: Literal["static"] = "static"
    heading_deg: Heading = 0.0
    roll_deg: Annotated[float, Field(ge=-180, le=180)] = 0.0
    pitch_deg: Annotated[float, Field(ge=-90, le=90)] = 0.0


class AngleComponent(Section):
    """One extra sinusoid on an attitude axis: ``amp_deg·sin(2πt/period_s + random phase)``."""

    axis: Literal["roll", "pitch", "yaw"]
    amp_deg: Amplitude
    period_s: Positive


class HeaveComponent(Section):
    """One extra sinusoid on heave (vertical position): ``amp_m·sin(2πt/period_s + random phase)``."""

    axis: Literal["heave"]
    amp_m: NonNegative
    period_s: Positive


ShipComponent = Annotated[AngleComponent | HeaveComponent, Field(discriminator="axis")]
"""An ``extra`` entry; its ``axis`` decides whether the amplitude key is ``amp_deg`` or ``amp_m``."""


class ShipVehicle(Section):
    """Ship motion: per axis a primary sinusoid plus optional ``extra`` ones, random phases.

    The ship keeps a straight course at ``speed_m_s`` along ``heading_deg`` (the mean yaw); the
    yaw oscillation is hull motion about that course, not a change of track.
    """

    profile: Literal["ship"] = "ship"
    roll_amp_deg: Amplitude = 25.0
    roll_period_s: Positive = 8.0
    pitch_amp_deg: Amplitude = 15.0
    pitch_period_s: Positive = 6.0
    yaw_amp_deg: Amplitude = 8.0
    yaw_period_s: Positive = 15.0
    heave_amp_m: NonNegative = 1.5
    heave_period_s: Positive = 10.0
    heading_deg: Heading = 0.0
    speed_m_s: NonNegative = 0.0
    extra: tuple[ShipComponent, ...] = ()

    @model_validator(mode="after")
    def _pitch_clear_of_gimbal_lock(self):
        total = self.pitch_amp_deg + sum(c.amp_deg for c in self.extra if c.axis == "pitch")
        if total >= 90:  # Euler rates are singular at pitch ±90°
            raise ValueError(f"pitch amplitudes sum to {total}°; they must stay below 90°")
        return self


class LandVehicle(Section):
    """Land vehicle: rough-road vibration plus random smooth turns at constant ``speed_m_s``.

    Vibration: roll, pitch and vertical acceleration are each a sum of ``vibration_tones``
    sinusoids, one per equal slice of [``vibration_low_hz``, ``vibration_high_hz``] (random
    frequency within the slice, random phase), flat amplitude set so the RMS is the configured
    one. Turns: straight gaps of ``turn_gap_s`` on average (uniform in 0.5–1.5×), then a
    raised-cosine yaw-rate pulse of random duration in [``turn_min_duration_s``,
    ``turn_max_duration_s``], random direction and peak rate uniform in
    [``min_turn_rate_fraction``, 1]·``max_turn_rate_deg_s``. Turns are drawn up to ``horizon_s``;
    sampling later is an error.
    """

    profile: Literal["land"] = "land"
    heading_deg: Heading = 0.0
    speed_m_s: NonNegative = 10.0
    roll_rms_deg: NonNegative = 1.0
    pitch_rms_deg: NonNegative = 1.0
    vertical_accel_rms_m_s2: NonNegative = 1.0
    vibration_low_hz: Positive = 0.5
    vibration_high_hz: Positive = 3.0
    vibration_tones: Annotated[int, Field(ge=1, le=4096)] = 64
    max_turn_rate_deg_s: NonNegative = 10.0  # 0.27 g lateral at 15 m/s: a truck's turn
    min_turn_rate_fraction: Fraction = 0.5
    turn_min_duration_s: Positive = 4.0
    turn_max_duration_s: Positive = 12.0
    turn_gap_s: Positive = 20.0
    horizon_s: Positive = 86400.0

    @model_validator(mode="after")
    def _ranges(self):
        if self.vibration_low_hz >= self.vibration_high_hz:
            raise ValueError("vibration_low_hz must be below vibration_high_hz")
        if self.turn_min_duration_s > self.turn_max_duration_s:
            raise ValueError("turn_min_duration_s must not exceed turn_max_duration_s")
        # The multisine's peak is bounded by the sum of its amplitudes, rms·sqrt(2N).
        bound = self.pitch_rms_deg * math.sqrt(2 * self.vibration_tones)
        if bound >= 90:
            raise ValueError(f"pitch_rms_deg·sqrt(2·vibration_tones) = {bound:.1f}° must stay "
                             "below 90° (gimbal lock of the Euler rates)")
        return self


class RecordedVehicle(Section):
    """A recorded attitude track; run time t reads the recording at ``t + time_offset_s``.

    CSV: header with at least ``t,roll,pitch,yaw`` (s, rad, yaw ENU from East); optional
    ``x,y,z`` (m, world ENU) give the path; other columns are ignored. A relative ``file`` is
    resolved against the scenario file's folder.
    """

    profile: Literal["recorded"] = "recorded"
    file: Annotated[str, Field(min_length=1)]
    time_offset_s: float = 0.0


VehicleConfig = Annotated[StaticVehicle | ShipVehicle | LandVehicle | RecordedVehicle,
                          Field(discriminator="profile")]
"""The vehicle section of a scenario: one of the four profiles, chosen by ``profile``."""

_ADAPTER = TypeAdapter(VehicleConfig)


def parse(data) -> StaticVehicle | ShipVehicle | LandVehicle | RecordedVehicle:
    """Validate a mapping (e.g. a parsed TOML table) as a :data:`VehicleConfig`."""
    return _ADAPTER.validate_python(data)


# --------------------------------------------------------------------------------------------- state
class _ReadOnly:
    """Frozen means frozen: array fields are made read-only too, so no one mutates them mid-run."""

    def __post_init__(self):
        for f in fields(self):
            if isinstance(getattr(self, f.name), np.ndarray):
                getattr(self, f.name).setflags(write=False)


@dataclass(frozen=True, eq=False)
class VehicleState(_ReadOnly):
    """Vehicle motion at n sample times (arrays are read-only).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times [s].
    rpy, rpy_rate, rpy_acc : ndarray, shape (n, 3)
        (roll, pitch, yaw) [rad] (yaw continuous), their rates [rad/s] and accelerations [rad/s²].
    omega_body, alpha_body : ndarray, shape (n, 3)
        Angular velocity of the vehicle w.r.t. the world in vehicle coordinates [rad/s], and its
        time derivative in vehicle coordinates [rad/s²].
    position_world, velocity_world, accel_world : ndarray, shape (n, 3)
        Position [m], velocity [m/s] and linear acceleration [m/s²] of the vehicle reference point
        in world (ENU) coordinates; acceleration excludes gravity.
    """

    t: np.ndarray
    rpy: np.ndarray
    rpy_rate: np.ndarray
    rpy_acc: np.ndarray
    omega_body: np.ndarray
    alpha_body: np.ndarray
    position_world: np.ndarray
    velocity_world: np.ndarray
    accel_world: np.ndarray


@nb.njit(cache=True, inline="always")
def body_rates(r, p, rd, pd, yd, ra, pa, ya):
    """``(ω, α)`` of one sample, as 3-tuples: ω = E(rpy)·rate and α = d/dt ω = Ė·rate + E·acc
    (ZYX angles ``r, p``; their rates ``rd, pd, yd`` and accelerations ``ra, pa, ya``).

    The same relations as :func:`workbench.models.kinematics.euler_rates_to_body` (tested against it
    and against finite differences).
    """
    omega, alpha, _, _, _, _ = _body_rates_trig(r, p, rd, pd, yd, ra, pa, ya)
    return omega, alpha


@nb.njit(cache=True, inline="always")
def _body_rates_trig(r, p, rd, pd, yd, ra, pa, ya):
    """:func:`body_rates` and the ``sin, cos`` of roll and pitch it computed on the way."""
    sr, cr, sp, cp = math.sin(r), math.cos(r), math.sin(p), math.cos(p)
    omega = (rd - yd * sp, pd * cr + yd * sr * cp, -pd * sr + yd * cr * cp)
    alpha = (-cp * pd * yd + ra - ya * sp,
             -sr * rd * pd + (cr * cp * rd - sr * sp * pd) * yd + pa * cr + ya * sr * cp,
             -cr * rd * pd - (sr * cp * rd + cr * sp * pd) * yd - pa * sr + ya * cr * cp)
    return omega, alpha, sr, cr, sp, cp


@nb.njit(cache=True)
def _body_rates(angles, rates, acc, omega, alpha):
    """:func:`body_rates` per sample, into ``omega`` and ``alpha`` (n, 3)."""
    for n in range(angles.shape[0]):
        w, a = body_rates(angles[n, 0], angles[n, 1], rates[n, 0], rates[n, 1], rates[n, 2],
                          acc[n, 0], acc[n, 1], acc[n, 2])
        for c in range(3):
            omega[n, c] = w[c]
            alpha[n, c] = a[c]


ROW_RPY, ROW_OMEGA, ROW_ALPHA, ROW_ACCEL, ROW_MEAN_ALPHA, ROW_VELOCITY, ROW_TRIG = (
    0, 3, 6, 9, 12, 15, 18)
ROW_WIDTH = 24
"""Columns of :meth:`VehicleMotion.rows` (3 each, the trigonometry 6): roll/pitch/yaw [rad], body
rate [rad/s] and acceleration [rad/s²] (vehicle axes), linear acceleration (world, without
gravity) [m/s²], the body acceleration averaged over the step ``(ω(t_k+1) − ω(t_k))/dt``
[rad/s²], linear velocity (world) [m/s], and ``sin, cos`` of roll, pitch and yaw (what every
consumer of the true attitude's rotation would otherwise compute again each step)."""


@nb.njit(cache=True, inline="always")
def _put_row(out, m, rpy0, rpy1, rpy2, w, a, ax, ay, az, vx, vy, vz, sr, cr, sp, cp):
    """Row ``m`` of :meth:`VehicleMotion.rows` but its mean acceleration (the next row's ω)."""
    out[m, ROW_RPY], out[m, ROW_RPY + 1], out[m, ROW_RPY + 2] = rpy0, rpy1, rpy2
    for c in range(3):
        out[m, ROW_OMEGA + c] = w[c]
        out[m, ROW_ALPHA + c] = a[c]
    out[m, ROW_ACCEL], out[m, ROW_ACCEL + 1], out[m, ROW_ACCEL + 2] = ax, ay, az
    out[m, ROW_VELOCITY], out[m, ROW_VELOCITY + 1], out[m, ROW_VELOCITY + 2] = vx, vy, vz
    out[m, ROW_TRIG], out[m, ROW_TRIG + 1] = sr, cr
    out[m, ROW_TRIG + 2], out[m, ROW_TRIG + 3] = sp, cp
    out[m, ROW_TRIG + 4], out[m, ROW_TRIG + 5] = math.sin(rpy2), math.cos(rpy2)


@nb.njit(cache=True)
def _pack_rows(rpy, rate, acc, accel, vel, dt, out):
    """:meth:`VehicleMotion.rows` from the profile's ``n + 1`` grid samples (the last one: the
    end of the last step, for the mean acceleration)."""
    w, a, sr, cr, sp, cp = _body_rates_trig(rpy[0, 0], rpy[0, 1], rate[0, 0], rate[0, 1],
                                            rate[0, 2], acc[0, 0], acc[0, 1], acc[0, 2])
    for m in range(out.shape[0]):
        j = m + 1
        w_next, a_next, sr_, cr_, sp_, cp_ = _body_rates_trig(
            rpy[j, 0], rpy[j, 1], rate[j, 0], rate[j, 1], rate[j, 2], acc[j, 0], acc[j, 1],
            acc[j, 2])
        _put_row(out, m, rpy[m, 0], rpy[m, 1], rpy[m, 2], w, a, accel[m, 0], accel[m, 1],
                 accel[m, 2], vel[m, 0], vel[m, 1], vel[m, 2], sr, cr, sp, cp)
        for c in range(3):
            out[m, ROW_MEAN_ALPHA + c] = (w_next[c] - w[c]) / dt
        w, a, sr, cr, sp, cp = w_next, a_next, sr_, cr_, sp_, cp_


class VehicleMotion(ABC):
    """A built vehicle motion: immutable, and :meth:`sample` depends on ``t`` only."""

    def sample(self, t) -> VehicleState:
        """Motion at the times ``t``.

        Parameters
        ----------
        t : array_like, shape (n,)
            Sample times [s], any order; a scalar is one sample.

        Returns
        -------
        VehicleState
        """
        t = np.atleast_1d(np.array(t, dtype=float))
        rpy, rate, acc, pos, vel, accel = self.evaluate(t)
        omega, alpha = np.empty_like(rpy), np.empty_like(rpy)
        _body_rates(rpy, rate, acc, omega, alpha)
        return VehicleState(t, rpy, rate, acc, omega, alpha, pos, vel, accel)

    def evaluate(self, t):
        """The profile's own description at the times ``t`` (1-D, finite): ``(rpy, rpy_rate,
        rpy_acc, position, velocity, acceleration)``, each (n, 3) C-contiguous, world frame —
        what :meth:`sample` derives the body rates from, for compiled consumers that derive them
        themselves (:mod:`workbench.sim.exo`)."""
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise ParameterError(f"t: expected a finite 1-D array of times, got shape {t.shape}")
        # Contiguous copies: profiles return views, and compiled consumers want plain arrays.
        return tuple(map(np.ascontiguousarray, self._evaluate(t)))

    def evaluate_grid(self, k0: int, n: int, dt: float):
        """:meth:`evaluate` at the times ``(k0 + i)·dt``, i < n (the plant steps): the loop's
        sampling, which a profile may compute faster than at arbitrary times (the wave motions
        turn their phases step by step, :data:`GRID_KNOT`); the same values to ~1e-13."""
        return tuple(map(np.ascontiguousarray, self._evaluate_grid(int(k0), int(n), float(dt))))

    def _evaluate_grid(self, k0, n, dt):
        return self._evaluate((k0 + np.arange(n)) * dt)

    def rows(self, k0: int, n: int, dt: float, out: np.ndarray) -> None:
        """The loop's vehicle rows of plant steps ``k0 … k0 + n − 1`` into ``out[:, :ROW_WIDTH]``
        (the columns :data:`ROW_RPY` …, see :data:`ROW_WIDTH`): attitude, body rate and
        acceleration, linear acceleration, the body acceleration averaged over the step,
        linear velocity and the attitude's sines and cosines. What :meth:`evaluate_grid` and
        :func:`body_rates` give, bit for bit; a profile may compute them in one pass
        (:class:`WaveMotion`)."""
        rpy, rate, acc, _, vel, accel = self.evaluate_grid(k0, n + 1, dt)
        _pack_rows(rpy, rate, acc, accel, vel, dt, out)

    @abstractmethod
    def _evaluate(self, t):
        """(rpy, rpy_rate, rpy_acc, position, velocity, acceleration), each (n, 3), world frame."""


@dataclass(frozen=True, eq=False)
class StaticMotion(VehicleMotion):
    rpy0: tuple[float, float, float]

    def _evaluate(self, t):
        zero = np.zeros((t.size, 3))
        return (np.tile(self.rpy0, (t.size, 1)), zero, zero, zero, zero, zero)


# --------------------------------------------------------------------------------------------- ship and land
@dataclass(frozen=True, eq=False)
class _Multisine(_ReadOnly):
    """``x_c(t) = Σ_k a_k sin(ω_k t + φ_k)`` over the components k of channel c, with derivatives."""

    amp: np.ndarray
    omega: np.ndarray
    phase: np.ndarray
    channel: np.ndarray  # 0 roll, 1 pitch, 2 yaw, 3 vertical position

    def __call__(self, t):
        """Values and first two derivatives, shape (3, n, 4): [derivative, sample, channel]."""
        out = np.zeros((3, t.size, 4))
        _multisine(t, self.amp, self.omega, self.phase, self.channel.astype(np.int64), out)
        return out


@nb.njit(cache=True)
def _multisine(t, amp, omega, phase, channel, out):
    # Per sample, the components in a fixed order: each sample's sum is rounded the same way
    # whatever the chunking.
    for n in range(t.size):
        for j in range(amp.size):
            arg = omega[j] * t[n] + phase[j]
            s, c = math.sin(arg), math.cos(arg)
            ch = channel[j]
            out[0, n, ch] += amp[j] * s
            out[1, n, ch] += amp[j] * omega[j] * c
            out[2, n, ch] -= amp[j] * omega[j] * omega[j] * s


GRID_KNOT = 1024
"""Steps between the exact phase evaluations of :meth:`VehicleMotion.evaluate_grid`."""

_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)  # the turn integrand is entire: 24 nodes ≈ exact


def _turn_path(tau, D, R, yaw_before):
    """∫₀^τ (cos ψ, sin ψ) ds into a turn, by Gauss-Legendre node by node (chunking-invariant)."""
    out = np.zeros(np.shape(tau) + (2,))
    for x, w in zip(_GL_X, _GL_W, strict=True):
        s = 0.5 * tau * (1 + x)
        psi = yaw_before + 0.5 * R * (s - D / (2 * np.pi) * np.sin(2 * np.pi * s / D))
        out[..., 0] += w * np.cos(psi)
        out[..., 1] += w * np.sin(psi)
    return 0.5 * np.asarray(tau)[..., None] * out


@dataclass(frozen=True, eq=False)
class WaveMotion(_ReadOnly, VehicleMotion):
    """Multisine attitude/heave on top of a track at constant speed with raised-cosine turns.

    The track heading ψ starts at ``yaw0`` and changes only in turns; attitude yaw = ψ + yaw waves.
    Turn arrays end with a zero-rate sentinel turn at t = +inf, so a ship (no turns) needs no
    special case.
    """

    waves: _Multisine
    yaw0: float
    speed: float
    t_start: np.ndarray  # (K,) turn start times, increasing; turns do not overlap
    duration: np.ndarray  # (K,)
    peak: np.ndarray  # (K,) signed peak yaw rate [rad/s]
    yaw_before: np.ndarray  # (K+1,) heading before turn k; [K] after the last one
    p_start: np.ndarray  # (K, 2) horizontal position at each turn's start
    p_end: np.ndarray  # (K, 2) ... and end
    horizon: float = math.inf

    def _evaluate(self, t):
        if t.size and t.max() > self.horizon:
            raise WorkbenchError(f"land vehicle: t = {t.max():g} s is beyond horizon_s = "
                                 f"{self.horizon:g} s (turns are drawn up to it; raise it)")
        out = np.empty((6, t.size, 3))
        w = self.waves
        _wave_evaluate(t, self.yaw0, self.speed, self.t_start, self.duration, self.peak,
                       self.yaw_before, self.p_start, self.p_end, w.amp, w.omega, w.phase,
                       w.channel.astype(np.int64), _GL_X, _GL_W, out)
        return out[0], out[1], out[2], out[3], out[4], out[5]

    def rows(self, k0, n, dt, out):
        if (k0 + n) * dt > self.horizon:
            return super().rows(k0, n, dt, out)  # its error message
        w = self.waves
        _wave_rows(int(k0), float(dt), GRID_KNOT, self.yaw0, self.speed, self.t_start,
                   self.duration, self.peak, self.yaw_before, self.p_start, self.p_end, w.amp,
                   w.omega, w.phase, w.channel.astype(np.int64), _GL_X, _GL_W, out[:n])
        return None

    def _evaluate_grid(self, k0, n, dt):
        if n and (k0 + n - 1) * dt > self.horizon:
            return super()._evaluate_grid(k0, n, dt)  # its error message
        out = np.empty((6, n, 3))
        w = self.waves
        _wave_grid(k0, dt, GRID_KNOT, self.yaw0, self.speed, self.t_start, self.duration,
                   self.peak, self.yaw_before, self.p_start, self.p_end, w.amp, w.omega, w.phase,
                   w.channel.astype(np.int64), _GL_X, _GL_W, out)
        return out[0], out[1], out[2], out[3], out[4], out[5]


@nb.njit(cache=True, inline="always")
def _track(n, tn, yaw0, v, t_start, duration, peak, yaw_before, p_start, p_end, gl_x, gl_w, out,
           heading):
    """The track at time ``tn``: horizontal position, velocity and acceleration into ``out[3:6,
    n, :2]``; returns the heading ψ and its rate and acceleration. ``heading`` (3): the last
    ``ψ, cos ψ, sin ψ`` (a straight leg's heading is constant: its cosine and sine are not
    computed again)."""
    two_pi = 2.0 * math.pi
    # the last turn started, -1 if none (before the first turn, e.g. a ship's: no search)
    k = -1 if tn < t_start[0] else np.searchsorted(t_start, tn, side="right") - 1
    inside = False
    psi, psi_rate, psi_acc = yaw0, 0.0, 0.0
    lx, ly, t_from = 0.0, 0.0, 0.0  # straight legs: from the origin before the first turn
    tau, D, R = 0.0, 1.0, 0.0
    if k >= 0:
        tau, D, R = tn - t_start[k], duration[k], peak[k]
        inside = tau < D
        if inside:  # raised-cosine yaw-rate pulse: rate and acceleration vanish at both ends
            x = two_pi * tau / D
            psi = yaw_before[k] + 0.5 * R * (tau - D / two_pi * math.sin(x))
            psi_rate = 0.5 * R * (1.0 - math.cos(x))
            psi_acc = R * math.pi / D * math.sin(x)
        else:
            psi = yaw_before[k + 1]
        lx, ly, t_from = p_end[k, 0], p_end[k, 1], t_start[k] + D
    if psi != heading[0]:
        heading[0], heading[1], heading[2] = psi, math.cos(psi), math.sin(psi)
    ux, uy = heading[1], heading[2]
    if inside:  # ∫₀^τ (cos ψ, sin ψ) ds by Gauss-Legendre (the integrand is entire)
        cx, cy = 0.0, 0.0
        for j in range(gl_x.size):
            sj = 0.5 * tau * (1.0 + gl_x[j])
            pj = yaw_before[k] + 0.5 * R * (sj - D / two_pi * math.sin(two_pi * sj / D))
            cx += gl_w[j] * math.cos(pj)
            cy += gl_w[j] * math.sin(pj)
        out[3, n, 0] = p_start[k, 0] + v * (0.5 * tau * cx)
        out[3, n, 1] = p_start[k, 1] + v * (0.5 * tau * cy)
    else:
        out[3, n, 0] = lx + v * (tn - t_from) * ux
        out[3, n, 1] = ly + v * (tn - t_from) * uy
    out[4, n, 0], out[4, n, 1] = v * ux, v * uy
    # constant speed: the only horizontal acceleration is centripetal, v·ψ̇ across the track
    out[5, n, 0], out[5, n, 1] = -v * psi_rate * uy, v * psi_rate * ux
    return psi, psi_rate, psi_acc


@nb.njit(cache=True, inline="always")
def _add_wave(w, a, om, sn, cs, ch):
    """One multisine component's value and derivatives (``sn``, ``cs`` its phase's sine and
    cosine) into ``w`` (3, 4)."""
    w[0, ch] += a * sn
    w[1, ch] += a * om * cs
    w[2, ch] -= a * om * om * sn


@nb.njit(cache=True, inline="always")
def _combine(n, w, psi, psi_rate, psi_acc, out):
    w[0, 2] += psi
    w[1, 2] += psi_rate
    w[2, 2] += psi_acc
    for d in range(3):
        for c in range(3):
            out[d, n, c] = w[d, c]
        out[3 + d, n, 2] = w[d, 3]


@nb.njit(cache=True)
def _wave_evaluate(t, yaw0, v, t_start, duration, peak, yaw_before, p_start, p_end, amp, omega,
                   phase, channel, gl_x, gl_w, out):
    """:meth:`WaveMotion._evaluate` sample by sample: ``out`` (6, n, 3) = rpy, rpy rate, rpy
    acceleration, position, velocity, acceleration (world).

    Per sample and in a fixed order, so chunked and one-shot sampling round the same way.
    """
    heading = np.array([math.nan, 0.0, 0.0])
    w = np.zeros((3, 4))
    for n in range(t.size):
        tn = t[n]
        psi, psi_rate, psi_acc = _track(n, tn, yaw0, v, t_start, duration, peak, yaw_before,
                                        p_start, p_end, gl_x, gl_w, out, heading)
        w[:, :] = 0.0
        for j in range(amp.size):
            arg = omega[j] * tn + phase[j]
            _add_wave(w, amp[j], omega[j], math.sin(arg), math.cos(arg), channel[j])
        _combine(n, w, psi, psi_rate, psi_acc, out)


@nb.njit(cache=True)
def _wave_grid(k0, dt, knot, yaw0, v, t_start, duration, peak, yaw_before, p_start, p_end, amp,
               omega, phase, channel, gl_x, gl_w, out):
    """:func:`_wave_evaluate` at the plant steps ``k0 … k0 + n − 1`` (``t = k·dt``, n = out's
    samples), each component's phase turned step by step from its exact value at the last
    absolute step that is a multiple of ``knot``: one complex rotation per component and sample
    instead of a sine and a cosine. A sample's value depends on its step index only, not on the
    chunking (the rotations before ``k0`` are done and discarded); the rotations drift by
    ~``knot``·10⁻¹⁶ relative."""
    m = amp.size
    sn, cs = np.empty(m), np.empty(m)
    rc, rs = np.empty(m), np.empty(m)
    for j in range(m):
        rc[j], rs[j] = math.cos(omega[j] * dt), math.sin(omega[j] * dt)
    heading = np.array([math.nan, 0.0, 0.0])
    w = np.zeros((3, 4))
    k = (k0 // knot) * knot
    while k < k0 + out.shape[1]:
        if k % knot == 0:  # exact phases at the knot
            tk = k * dt
            for j in range(m):
                arg = omega[j] * tk + phase[j]
                sn[j], cs[j] = math.sin(arg), math.cos(arg)
        if k >= k0:
            n = k - k0
            psi, psi_rate, psi_acc = _track(n, k * dt, yaw0, v, t_start, duration, peak,
                                            yaw_before, p_start, p_end, gl_x, gl_w, out, heading)
            w[:, :] = 0.0
            for j in range(m):
                _add_wave(w, amp[j], omega[j], sn[j], cs[j], channel[j])
            _combine(n, w, psi, psi_rate, psi_acc, out)
        for j in range(m):  # to the next step: (s, c) turned by ω·dt
            s_, c_ = sn[j], cs[j]
            sn[j] = s_ * rc[j] + c_ * rs[j]
            cs[j] = c_ * rc[j] - s_ * rs[j]
        k += 1


@nb.njit(cache=True)
def _wave_rows(k0, dt, knot, yaw0, v, t_start, duration, peak, yaw_before, p_start, p_end, amp,
               omega, phase, channel, gl_x, gl_w, out):
    """:meth:`VehicleMotion.rows` of a wave motion in one pass: :func:`_wave_grid`'s samples of
    steps ``k0 … k0 + n`` (n = out's rows; the last one for the mean acceleration) packed as
    :func:`_pack_rows` packs them, the same arithmetic in the same order (the same bits),
    without the grid arrays in between."""
    m = amp.size
    sn, cs = np.empty(m), np.empty(m)
    rc, rs = np.empty(m), np.empty(m)
    for j in range(m):
        rc[j], rs[j] = math.cos(omega[j] * dt), math.sin(omega[j] * dt)
    heading = np.array([math.nan, 0.0, 0.0])
    w = np.zeros((3, 4))
    one = np.zeros((6, 1, 3))  # one grid sample, as _wave_grid lays it out
    rows = out.shape[0]
    w_prev = (0.0, 0.0, 0.0)
    k = (k0 // knot) * knot
    while k <= k0 + rows:
        if k % knot == 0:  # exact phases at the knot
            tk = k * dt
            for j in range(m):
                arg = omega[j] * tk + phase[j]
                sn[j], cs[j] = math.sin(arg), math.cos(arg)
        if k >= k0:
            r = k - k0
            psi, psi_rate, psi_acc = _track(0, k * dt, yaw0, v, t_start, duration, peak,
                                            yaw_before, p_start, p_end, gl_x, gl_w, one, heading)
            w[:, :] = 0.0
            for j in range(m):
                _add_wave(w, amp[j], omega[j], sn[j], cs[j], channel[j])
            _combine(0, w, psi, psi_rate, psi_acc, one)
            wb, ab, sr, cr, sp, cp = _body_rates_trig(one[0, 0, 0], one[0, 0, 1], one[1, 0, 0],
                                                      one[1, 0, 1], one[1, 0, 2], one[2, 0, 0],
                                                      one[2, 0, 1], one[2, 0, 2])
            if r > 0:
                for c in range(3):
                    out[r - 1, ROW_MEAN_ALPHA + c] = (wb[c] - w_prev[c]) / dt
            if r < rows:
                _put_row(out, r, one[0, 0, 0], one[0, 0, 1], one[0, 0, 2], wb, ab, one[5, 0, 0],
                         one[5, 0, 1], one[5, 0, 2], one[4, 0, 0], one[4, 0, 1], one[4, 0, 2],
                         sr, cr, sp, cp)
            w_prev = wb
        for j in range(m):  # to the next step: (s, c) turned by ω·dt
            s_, c_ = sn[j], cs[j]
            sn[j] = s_ * rc[j] + c_ * rs[j]
            cs[j] = c_ * rc[j] - s_ * rs[j]
        k += 1


def _wave_motion(waves, heading_deg, speed, t_start=(np.inf,), duration=(1.0,), peak=(0.0,),
                 horizon=math.inf):
    """A :class:`WaveMotion` with the turn bookkeeping (headings, positions at turn ends) done."""
    t_start, duration, peak = (np.asarray(a, dtype=float) for a in (t_start, duration, peak))
    yaw0 = math.pi / 2 - rad(heading_deg)
    yaw_before = yaw0 + np.concatenate([[0.0], np.cumsum(0.5 * peak * duration)])
    leg = t_start - np.concatenate([[0.0], (t_start + duration)[:-1]])  # straight time before turn k
    u = np.stack([np.cos(yaw_before[:-1]), np.sin(yaw_before[:-1])], axis=-1)
    with np.errstate(invalid="ignore"):  # the sentinel's infinite leg: its positions are never used
        turn_xy = speed * _turn_path(duration, duration, peak, yaw_before[:-1])
        p_end = np.cumsum(speed * leg[:, None] * u + turn_xy, axis=0)
    return WaveMotion(waves, yaw0, speed, t_start, duration, peak, yaw_before, p_end - turn_xy,
                      p_end, horizon)


def _build_ship(cfg: ShipVehicle, rng, base_dir):
    index = {"roll": 0, "pitch": 1, "yaw": 2, "heave": 3}
    comps = [(0, rad(cfg.roll_amp_deg), cfg.roll_period_s),
             (1, rad(cfg.pitch_amp_deg), cfg.pitch_period_s),
             (2, rad(cfg.yaw_amp_deg), cfg.yaw_period_s),
             (3, cfg.heave_amp_m, cfg.heave_period_s)]
    comps += [(index[c.axis], c.amp_m if c.axis == "heave" else rad(c.amp_deg), c.period_s)
              for c in cfg.extra]
    ch, amp, period = (np.array(v) for v in zip(*comps, strict=True))
    # One draw in a documented order (primaries roll, pitch, yaw, heave, then extras); a zero
    # amplitude still consumes its phase, so editing one amplitude leaves the others' phases.
    phase = rng.uniform(0.0, 2 * np.pi, size=len(comps))
    waves = _Multisine(amp.astype(float), 2 * np.pi / period, phase, ch.astype(int))
    return _wave_motion(waves, cfg.heading_deg, cfg.speed_m_s)


def _band_tones(rng, rms, cfg: LandVehicle, channel):
    """One tone per equal slice of the vibration band, flat amplitudes with total RMS ``rms``."""
    n, lo, hi = cfg.vibration_tones, cfg.vibration_low_hz, cfg.vibration_high_hz
    # A random frequency inside each slice: no common period, so the signal never repeats.
    f = lo + (np.arange(n) + rng.uniform(size=n)) * (hi - lo) / n
    phase = rng.uniform(0.0, 2 * np.pi, size=n)
    return np.full(n, rms * math.sqrt(2.0 / n)), 2 * np.pi * f, phase, np.full(n, channel)


def _build_land(cfg: LandVehicle, rng, base_dir):
    roll, pitch, heave = (_band_tones(rng, rms, cfg, c) for c, rms in
                          ((0, rad(cfg.roll_rms_deg)), (1, rad(cfg.pitch_rms_deg)),
                           (3, cfg.vertical_accel_rms_m_s2)))
    heave = (heave[0] / heave[1] ** 2,) + heave[1:]  # acceleration → position amplitude
    waves = _Multisine(*(np.concatenate(x) for x in zip(roll, pitch, heave, strict=True)))
    # Turns in batches until one ends past the horizon; the batch size only fixes the draw order.
    starts, durs, peaks, t_end, n = [], [], [], 0.0, 256
    while t_end <= cfg.horizon_s:
        gap = rng.uniform(0.5, 1.5, n) * cfg.turn_gap_s
        dur = rng.uniform(cfg.turn_min_duration_s, cfg.turn_max_duration_s, n)
        peak = (rng.uniform(cfg.min_turn_rate_fraction, 1.0, n) * rad(cfg.max_turn_rate_deg_s)
                * rng.choice([-1.0, 1.0], n))
        s = t_end + np.cumsum(gap) + np.concatenate([[0.0], np.cumsum(dur)[:-1]])
        starts.append(s)
        durs.append(dur)
        peaks.append(peak)
        t_end = s[-1] + dur[-1]
    return _wave_motion(waves, cfg.heading_deg, cfg.speed_m_s, np.concatenate(starts),
                        np.concatenate(durs), np.concatenate(peaks), horizon=cfg.horizon_s)


# --------------------------------------------------------------------------------------------- recorded
_READERS: dict[str, Callable[..., dict[str, np.ndarray]]] = {".csv": read_table,
                                                            ".gz": read_table}
"""Track readers by file suffix (``read_table(path, required, optional)`` → columns); a new log
format is one more reader here."""

_ATTITUDE, _PATH = ("t", "roll", "pitch", "yaw"), ("x", "y", "z")


@dataclass(frozen=True, eq=False)
class RecordedMotion(VehicleMotion):
    path: Path
    offset: float
    spline: Any  # scipy's CubicSpline: file time -> (roll, pitch, unwrapped yaw, x, y, z)

    def _evaluate(self, t):
        tf = t + self.offset
        lo, hi = self.spline.x[0], self.spline.x[-1]
        tol = 1e-9 * max(1.0, abs(lo), abs(hi))  # rounding of t + offset, not a real excursion
        bad = (tf < lo - tol) | (tf > hi + tol)
        if np.any(bad):
            tb = t[np.argmax(bad)]
            raise WorkbenchError(f"{self.path}: t = {tb:g} s (file time {tb + self.offset:g} s) is "
                                 f"outside the recording [{lo:g}, {hi:g}] s")
        d = [self.spline(tf, n) for n in range(3)]
        return d[0][:, :3], d[1][:, :3], d[2][:, :3], d[0][:, 3:], d[1][:, 3:], d[2][:, 3:]


def _build_recorded(cfg: RecordedVehicle, rng, base_dir):
    path = Path(cfg.file)
    path = path if path.is_absolute() else Path(base_dir) / path
    reader = _READERS.get(path.suffix.lower())
    if reader is None:
        raise WorkbenchError(f"{path}: unsupported recording format '{path.suffix}' "
                             f"(supported: {', '.join(sorted(_READERS))})")
    if not path.is_file():
        raise WorkbenchError(f"{path}: recorded vehicle file not found")
    cols = reader(path, _ATTITUDE, _PATH)  # checks columns, finiteness, increasing time
    present = [n in cols for n in _PATH]
    if any(present) and not all(present):  # a path needs x, y and z
        missing = [n for n, h in zip(_PATH, present, strict=True) if not h]
        raise WorkbenchError(f"{path}: missing column {missing[0]!r} (x, y, z come together)")
    t = cols["t"]
    if t.size < 2:
        raise WorkbenchError(f"{path}: need at least 2 samples, got {t.size}")
    # Unwrap yaw so that a ±π crossing is not interpolated as a full turn the other way.
    y = [cols["roll"], cols["pitch"], np.unwrap(cols["yaw"])]
    y += [cols.get(n, np.zeros_like(t)) for n in _PATH]
    from scipy.interpolate import CubicSpline  # only for a recorded track (half a second to import)

    return RecordedMotion(path, cfg.time_offset_s, CubicSpline(t, np.stack(y, axis=-1), axis=0))


# --------------------------------------------------------------------------------------------- build
_BUILDERS: dict[type, Callable[..., VehicleMotion]] = {
    StaticVehicle: lambda cfg, rng, base_dir: StaticMotion(
        (rad(cfg.roll_deg), rad(cfg.pitch_deg), math.pi / 2 - rad(cfg.heading_deg))),
    ShipVehicle: _build_ship, LandVehicle: _build_land, RecordedVehicle: _build_recorded}


def build(config, rng: np.random.Generator, base_dir=".") -> VehicleMotion:
    """Build the vehicle motion of a scenario.

    Parameters
    ----------
    config : StaticVehicle, ShipVehicle, LandVehicle or RecordedVehicle
        A validated :data:`VehicleConfig` (a mapping is validated with :func:`parse` first).
    rng : numpy.random.Generator
        The run's generator; every random draw of the motion happens here, none in ``sample``.
    base_dir : path-like
        Folder that a recorded profile's relative ``file`` is resolved against.

    Returns
    -------
    VehicleMotion
    """
    if not isinstance(config, Section):
        config = parse(config)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng: expected numpy.random.Generator, got {type(rng).__name__}")
    return _BUILDERS[type(config)](config, rng, base_dir)
