"""Disturbances from outside the terminal (issue #14, item 3): wind on the reflector, random
vibration of the base (``[disturbances]``, docs/disturbances.md). The mass imbalance is
:mod:`workbench.models.plant.imbalance`.

Both are Gaussian processes with a given one-sided power spectral density, realised once per run
on the plant's step grid by inverse FFT (random phases and Rayleigh amplitudes per bin, from the
run's own stream, ``rng_for(seed, "wind")`` / ``"vibration"``), so any chunking reads the same
values. The realisation is periodic over its length (the run, rounded up to a power of two).

**Wind.** The speed at the reflector is ``U + u(t)``, ``u`` with the von Kármán longitudinal
spectrum (von Kármán 1948; the form of IEC 61400-1 ed. 3, Annex B, and ESDU 85020)::

    S_u(f) = 4·σ_u²·(L/U) / (1 + 70.8·(f·L/U)²)^(5/6),     σ_u = I·U

which integrates to ``σ_u²``. On each axis the aerodynamic moment of a dish of diameter ``D``
(frontal area ``A = π·D²/4``) is ``τ = ½·ρ·A·D·C·(U + u)·|U + u|`` with the axis's moment
coefficient ``C``: quasi-steady (the gusts are much longer than the dish), the dish's angle to the
wind held. While ``U + u > 0`` its mean is ``½·ρ·A·D·C·(U² + σ_u²)``.

**Vibration.** A linear acceleration of the base along ``direction`` (vehicle axes) with a PSD
given as breakpoints ``(f_i, S_i)`` [Hz, g²/Hz], log-log interpolated between them (straight
lines in dB/octave, as the standards draw them) and zero outside; realised up to the plant's
Nyquist frequency. The loop adds it (rotated into the world) to the vehicle's linear acceleration:
the mass imbalance turns it into torque, the accelerometers measure it.
"""

from __future__ import annotations

import math

import numpy as np

G = 9.80665
"""Standard gravity [m/s²] (a g of the PSD profiles)."""

VON_KARMAN = 70.8
"""The constant of the von Kármán longitudinal spectrum, ``(2·√π·Γ(1/3)/Γ(5/6))² = 70.78`` to
three figures: with it ``4·∫₀^∞ (1 + 70.8·x²)^(−5/6) dx = 1`` (to 2e-4)."""

PROFILES = {
    # MIL-STD-810F, Method 514.5, Annex C, Figure 514.5C-1: U.S. highway truck vibration exposure,
    # vertical axis (1.04 g rms).
    "mil-std-810f-truck-vertical": ((10.0, 40.0, 500.0), (0.015, 0.015, 0.00015)),
}
"""The preset PSD profiles: ``(frequencies [Hz], PSD [g²/Hz])`` breakpoints."""


def von_karman_psd(f, mean_speed: float, sigma: float, length: float) -> np.ndarray:
    """The one-sided von Kármán longitudinal gust spectrum ``S_u(f)`` [(m/s)²/Hz]."""
    f = np.asarray(f, dtype=float)
    if mean_speed <= 0.0 or sigma <= 0.0:
        return np.zeros_like(f)
    tl = length / mean_speed
    return 4.0 * sigma * sigma * tl / (1.0 + VON_KARMAN * (f * tl) ** 2) ** (5.0 / 6.0)


def profile_psd(f, freqs, psd) -> np.ndarray:
    """The PSD of breakpoints ``(freqs, psd)`` at ``f``: log-log interpolated, zero outside."""
    f = np.asarray(f, dtype=float)
    lf, ls = np.log(np.asarray(freqs, float)), np.log(np.asarray(psd, float))
    out = np.zeros_like(f)
    inside = (f >= freqs[0]) & (f <= freqs[-1])
    out[inside] = np.exp(np.interp(np.log(f[inside]), lf, ls))
    return out


def profile_mean_square(freqs, psd, f_max: float = math.inf) -> float:
    """``∫ S df`` of a breakpoint profile up to ``f_max``, in closed form (a power law per
    segment): the mean square [g²]; its root is the profile's g rms."""
    total = 0.0
    for j in range(len(freqs) - 1):
        f0, f1, s0, s1 = freqs[j], freqs[j + 1], psd[j], psd[j + 1]
        if f0 >= f_max:
            break
        top = min(f1, f_max)
        n = math.log(s1 / s0) / math.log(f1 / f0)
        if abs(n + 1.0) < 1e-12:
            total += s0 * f0 * math.log(top / f0)
        else:
            total += s0 * f0 / (n + 1.0) * ((top / f0) ** (n + 1.0) - 1.0)
    return total


def realise(psd, n: int, dt: float, rng: np.random.Generator) -> np.ndarray:
    """A zero-mean Gaussian sequence of ``n`` samples at step ``dt`` whose one-sided PSD is
    ``psd(f)``: bin ``k`` of the length ``m ≥ n`` (a power of two) inverse FFT gets the complex
    normal amplitude ``(m/2)·√(S(f_k)·Δf)·(g₁ + i·g₂)``, ``Δf = 1/(m·dt)`` (so the variance is
    ``Σ S·Δf``); DC and Nyquist bins are zero."""
    m = 1 << max(1, int(n - 1).bit_length())
    f = np.fft.rfftfreq(m, dt)
    s = np.asarray(psd(f), dtype=float)
    s[0] = 0.0
    s[-1] = 0.0
    g = rng.standard_normal((2, f.size))
    c = 0.5 * m * np.sqrt(s / (m * dt)) * (g[0] + 1j * g[1])
    return np.fft.irfft(c, m)[:n]


class Realised:
    """A run's disturbances on its step grid: the wind torque per axis and the vibration's base
    acceleration (vehicle axes), read by step index (any chunking gives the same values)."""

    def __init__(self, cfg, steps: int, dt: float, rng_for):
        d = cfg.disturbances
        self.torque_k = None  # (3,): ½·ρ·A·D·C per axis
        self.speed = None  # (steps,): U + u
        self.accel = None  # (steps,): along self.direction [m/s²]
        self.direction = np.zeros(3)
        if d is None:
            return
        if d.wind is not None:
            w = d.wind
            area = math.pi * w.reflector_diameter_m ** 2 / 4.0
            self.torque_k = (0.5 * w.air_density_kg_m3 * area * w.reflector_diameter_m
                             * np.asarray(w.moment_coefficient, dtype=float))
            sigma = w.turbulence_intensity * w.mean_speed_m_s
            gust = realise(lambda f: von_karman_psd(f, w.mean_speed_m_s, sigma, w.length_scale_m),
                           steps, dt, rng_for(cfg.seed, "wind"))
            self.speed = w.mean_speed_m_s + gust
        if d.vibration is not None:
            v = d.vibration
            freqs, psd = (PROFILES[v.profile] if v.profile != "custom"
                          else (tuple(v.frequency_hz), tuple(v.psd_g2_hz)))
            scale = v.scale * G * G  # g²/Hz → (m/s²)²/Hz
            self.accel = realise(lambda f: scale * profile_psd(f, freqs, psd), steps, dt,
                                 rng_for(cfg.seed, "vibration"))
            u = np.asarray(v.direction, dtype=float)
            self.direction = u / np.linalg.norm(u)

    @property
    def any(self) -> bool:
        return self.speed is not None or self.accel is not None

    def torque(self, k0: int, n: int) -> np.ndarray:
        """The wind torque (n, 3) [N·m] of plant steps ``k0 …`` (zeros without wind)."""
        if self.speed is None or self.torque_k is None:
            return np.zeros((n, 3))
        v = self.speed[k0:k0 + n]
        return (v * np.abs(v))[:, None] * self.torque_k[None, :]

    def add_acceleration(self, k0: int, exo: np.ndarray, rpy_col: int, accel_col: int) -> None:
        """Add the vibration, rotated from vehicle axes into the world by the rows' attitude,
        to the linear-acceleration columns of ``exo`` (rows: plant steps ``k0 …``)."""
        if self.accel is None:
            return
        n = exo.shape[0]
        a = self.accel[k0:k0 + n, None] * self.direction[None, :]
        r, p, y = (exo[:, rpy_col + c] for c in range(3))
        cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
        # R_world_vehicle = Rz(yaw)·Ry(pitch)·Rx(roll) applied to a (vehicle axes)
        ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
        exo[:, accel_col] += (cy * cp * ax + (cy * sp * sr - sy * cr) * ay
                              + (cy * sp * cr + sy * sr) * az)
        exo[:, accel_col + 1] += (sy * cp * ax + (sy * sp * sr + cy * cr) * ay
                                  + (sy * sp * cr - cy * sr) * az)
        exo[:, accel_col + 2] += -sp * ax + cp * sr * ay + cp * cr * az
