"""RF receiver model pieces: antenna pattern, link budget, detector noise, scintillation, blockage, latency.

Formulas, defaults and their sources: ``docs/rf.md``. SI units (rad, m, s, Hz, K); levels in dB carry a
``_db`` / ``_dbi`` / ``_dbw`` / ``_dbhz`` / ``_dbk`` suffix. Each piece has a readable numpy form and,
where the loop will need it per step, a compiled (numba) kernel taking numbers and packed arrays.

- Patterns: a circular aperture (parabolic dish) or a rectangular one (flat panel) with the
  "(1 − r²)^p on a pedestal" illumination ``f(r) = C + (1 − C)(1 − r²)^p``, ``C`` the edge
  illumination (``edge_taper_db``). Its far field is a sum of lambda functions
  ``Λ_ν(u) = Γ(ν+1)(2/u)^ν J_ν(u)`` (order p+1 for the circle, p+½ per axis for the rectangle).
- Monopulse: the difference field ``D(u) = −E'(u)/u`` of that family in closed form, its power
  normalisation and boresight value; the aperture frame of a tilted boresight.
- Detector: the carrier power estimate from ``B·T`` independent samples of a square-law detector,
  noise power subtracted, has ``σ(Ĉ/N0) = √((2·C/N0 + B)/T)`` [Hz] (derivation in the doc).

The pieces the beacon receiver (``workbench.sensors.beacon``) and the RF tracker
(``estimators.rf_track``) both need — the aperture, its axes and frame, the monopulse constants'
parts, the system temperature and link of a beacon section — are here, once: the two components
are in one layer and may not import each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.components.timebase import whole_periods
from workbench.errors import ParameterError

C_LIGHT = 299792458.0
"""Speed of light [m/s]."""
BOLTZMANN_DB = 10.0 * math.log10(1.380649e-23)
"""10·log10 of Boltzmann's constant, −228.60 dBW/(K·Hz)."""
T0 = 290.0
"""Reference temperature of a noise figure [K]."""


def _num(value, name: str, lo: float = -math.inf, hi: float = math.inf, open_lo: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: must be a number, got {value!r}") from None
    if math.isnan(v) or v < lo or v > hi or (open_lo and v == lo) or (math.isinf(v) and v != lo):
        raise ParameterError(f"{name}: must be {'>' if open_lo else '>='} {lo:g} and <= {hi:g}, got {value!r}")
    return v


def _lam(nu: float, u) -> np.ndarray:
    """Λ_ν(u) = Γ(ν+1)(2/u)^ν J_ν(u), 1 at u = 0 (the series' first terms below |u| = 1e-4)."""
    from scipy.special import gamma, jv  # here: scipy.special costs ~0.1 s to import

    u = np.abs(np.asarray(u, dtype=float))
    small = u < 1e-4
    us = np.where(small, 1.0, u)
    return np.where(small, 1.0 - u * u / (4.0 * (nu + 1.0)), gamma(nu + 1.0) * (2.0 / us) ** nu * jv(nu, us))


# --------------------------------------------------------------------------------------------- patterns
class _Aperture:
    """What a dish and a panel share: the checks of the common keys, the wavelength, the gain."""

    frequency: float
    taper_exponent: float
    edge_taper_db: float
    extra_efficiency: float
    floor_dbi: float

    def _check(self, sizes):
        for name in sizes:
            _num(getattr(self, name), f"antenna.{name}", 0.0, 1e3, open_lo=True)
        _num(self.frequency, "antenna.frequency", 0.0, 1e12, open_lo=True)
        _num(self.taper_exponent, "antenna.taper_exponent", 0.0, 20.0)
        _num(self.edge_taper_db, "antenna.edge_taper_db", -math.inf, 0.0)
        _num(self.extra_efficiency, "antenna.extra_efficiency", 0.0, 1.0, open_lo=True)
        _num(self.floor_dbi, "antenna.floor_dbi", -100.0, 100.0)
        for name in sizes:  # a main beam needs u3 ≈ 1.6–3 within the front hemisphere's u ≤ πL/λ
            if math.pi * getattr(self, name) / self.wavelength < 6.0:
                raise ParameterError(f"antenna.{name}: must be at least two wavelengths")

    @property
    def wavelength(self) -> float:
        """λ = c/f [m]."""
        return C_LIGHT / self.frequency

    @property
    def pedestal(self) -> float:
        """Edge illumination C relative to the centre (amplitude)."""
        return 10.0 ** (self.edge_taper_db / 20.0)

    peak_gain_dbi: float

    def field(self, theta, phi=0.0) -> np.ndarray:
        raise NotImplementedError

    def gain_dbi(self, theta, phi=0.0) -> np.ndarray:
        """Gain at off-axis angle ``theta`` [rad] (roll ``phi`` from the x axis, panels only), not below
        ``floor_dbi``, and ``floor_dbi`` behind the aperture plane."""
        theta = np.abs(np.asarray(theta, dtype=float))
        g = self.peak_gain_dbi + 20.0 * np.log10(np.maximum(np.abs(self.field(theta, phi)), 1e-300))
        return np.where(theta >= np.pi / 2, self.floor_dbi, np.maximum(g, self.floor_dbi))


@dataclass(frozen=True)
class Dish(_Aperture):
    """A parabolic dish: circular aperture of ``diameter`` [m] at ``frequency`` [Hz].

    ``taper_exponent`` p ≥ 0 and ``edge_taper_db`` ≤ 0 (−inf: no pedestal) set the illumination;
    ``extra_efficiency`` multiplies the taper efficiency (spillover, surface, losses: not modelled);
    the gain never drops below ``floor_dbi`` (the far-sidelobe / back-lobe level).
    """

    diameter: float
    frequency: float
    taper_exponent: float = 1.0
    edge_taper_db: float = -20.0
    extra_efficiency: float = 1.0
    floor_dbi: float = -10.0

    def __post_init__(self):
        self._check(("diameter",))

    @property
    def k(self) -> float:
        """u per unit sin θ: π·D/λ."""
        return math.pi * self.diameter / self.wavelength

    def _weights(self):
        C, p = self.pedestal, self.taper_exponent
        return C, p, C / 2.0, (1.0 - C) / (2.0 * (p + 1.0))  # ∫C·r dr, ∫(1−C)(1−r²)^p r dr

    @property
    def taper_efficiency(self) -> float:
        """``2(∫f r dr)² / ∫f² r dr`` over the unit disc (1 for uniform illumination)."""
        C, p, w1, w2 = self._weights()
        f2 = C * C / 2.0 + C * (1.0 - C) / (p + 1.0) + (1.0 - C) ** 2 / (2.0 * (2.0 * p + 1.0))
        return 2.0 * (w1 + w2) ** 2 / f2

    @property
    def peak_gain_dbi(self) -> float:  # type: ignore[override]
        """``η_taper·η_extra·(πD/λ)²`` [dBi]."""
        return 10.0 * math.log10(self.taper_efficiency * self.extra_efficiency * self.k**2)

    def field_u(self, u) -> np.ndarray:
        """Far field, 1 on axis, signed, at ``u = (πD/λ)·sin θ``."""
        C, p, w1, w2 = self._weights()
        return (w1 * _lam(1.0, u) + w2 * _lam(p + 1.0, u)) / (w1 + w2)

    def field(self, theta, phi=0.0) -> np.ndarray:
        """Far field at off-axis angle ``theta`` [rad] (front hemisphere; ``phi`` is ignored)."""
        return self.field_u(self.k * np.sin(np.asarray(theta, dtype=float)))

    def beamwidth_3db(self) -> float:
        """Full width at half power [rad]."""
        return _beamwidth(self.field_u, self.k)

    def first_sidelobe_db(self) -> float:
        """Peak of the first sidelobe relative to the main beam [dB] (the ideal pattern, no floor)."""
        return _first_sidelobe(self.field_u)


@dataclass(frozen=True)
class Panel(_Aperture):
    """A flat panel: rectangular aperture ``width`` (along the aperture x axis) × ``height`` [m].

    The taper (same family as :class:`Dish`, per axis; default uniform) and the efficiency and floor
    keys as for the dish. The pattern is separable: ``E = E_x(πW/λ·sin θ cos φ)·E_y(πH/λ·sin θ sin φ)``.
    """

    width: float
    height: float
    frequency: float
    taper_exponent: float = 0.0
    edge_taper_db: float = -math.inf
    extra_efficiency: float = 1.0
    floor_dbi: float = -10.0

    def __post_init__(self):
        self._check(("width", "height"))

    def _weights(self):
        from scipy.special import beta  # here: scipy.special costs ~0.1 s to import

        C, p = self.pedestal, self.taper_exponent
        return C, p, 2.0 * C, (1.0 - C) * beta(0.5, p + 1.0)  # ∫C dx, ∫(1−C)(1−x²)^p dx over [−1, 1]

    @property
    def taper_efficiency(self) -> float:
        """``((∫f dx)² / (2∫f² dx))²`` — the 1-D efficiency once per axis."""
        from scipy.special import beta

        C, p, w1, w2 = self._weights()
        f2 = 2.0 * C * C + 2.0 * C * (1.0 - C) * beta(0.5, p + 1.0) + (1.0 - C) ** 2 * beta(0.5, 2.0 * p + 1.0)
        return ((w1 + w2) ** 2 / (2.0 * f2)) ** 2

    @property
    def peak_gain_dbi(self) -> float:  # type: ignore[override]
        """``η_taper·η_extra·4πWH/λ²`` [dBi]."""
        area_gain = 4.0 * math.pi * self.width * self.height / self.wavelength**2
        return 10.0 * math.log10(self.taper_efficiency * self.extra_efficiency * area_gain)

    def field_u(self, u) -> np.ndarray:
        """One axis' far field, 1 on axis, at ``u = (πL/λ)·(direction cosine along that axis)``."""
        C, p, w1, w2 = self._weights()
        return (w1 * _lam(0.5, u) + w2 * _lam(p + 0.5, u)) / (w1 + w2)

    def field(self, theta, phi=0.0) -> np.ndarray:
        """Far field at off-axis angle ``theta`` and roll ``phi`` from the width axis [rad]."""
        s = np.sin(np.asarray(theta, dtype=float))
        kx, ky = math.pi * self.width / self.wavelength, math.pi * self.height / self.wavelength
        return self.field_u(kx * s * np.cos(phi)) * self.field_u(ky * s * np.sin(phi))

    def beamwidth_3db(self, plane: str = "width") -> float:
        """Full width at half power in the plane of the ``width`` (φ = 0) or ``height`` axis [rad]."""
        if plane not in ("width", "height"):
            raise ParameterError(f"plane: 'width' or 'height', got {plane!r}")
        return _beamwidth(self.field_u, math.pi * getattr(self, plane) / self.wavelength)

    def first_sidelobe_db(self) -> float:
        """Peak of the first sidelobe in a principal plane relative to the main beam [dB]."""
        return _first_sidelobe(self.field_u)


def _beamwidth(field_u, k: float) -> float:
    from scipy.optimize import brentq  # here: scipy.optimize / scipy.signal cost ~1 s to import

    u3 = brentq(lambda u: field_u(u) ** 2 - 0.5, 1e-3, 6.0, xtol=1e-14)
    return 2.0 * math.asin(u3 / k)


def _first_sidelobe(field_u) -> float:
    u = np.linspace(0.0, 30.0, 30001)
    e = field_u(u)
    if not np.any(e < 0.0):
        raise ParameterError("antenna: no pattern null below u = 30 (taper_exponent too large)")
    null = int(np.argmax(e < 0.0))  # the first sign change: every lobe of this family alternates
    nxt = null + int(np.argmax(e[null:] > 0.0)) if np.any(e[null:] > 0.0) else u.size - 1
    i = null + int(np.argmax(np.abs(e[null:nxt])))
    from scipy.optimize import minimize_scalar

    res = minimize_scalar(lambda x: -abs(float(field_u(x))), bounds=(u[i - 1], u[i + 1]), method="bounded",
                          options={"xatol": 1e-10})
    return 20.0 * math.log10(-res.fun)


def mispointing_loss_db_approx(theta, beamwidth_3db) -> np.ndarray:
    """The classic small-angle loss ``12·(θ/θ3dB)²`` [dB] (Gaussian main lobe)."""
    return 12.0 * (np.asarray(theta, dtype=float) / beamwidth_3db) ** 2


TABLE_HEADER = 8


def pattern_table(antenna: Dish | Panel, du: float = 0.02) -> np.ndarray:
    """The packed pattern of :func:`gain_loss_db`: header ``[kind, kx, ky, du, nx, ny, peak_dbi,
    floor_dbi]`` (kind 0 dish, 1 panel), then the signed field at ``u = 0, du, 2du, …`` up to the
    aperture's ``πL/λ`` (the whole front hemisphere), per axis."""
    du = _num(du, "du", 0.0, 0.1, open_lo=True)
    if isinstance(antenna, Dish):
        kind, kx, ky = 0.0, antenna.k, 0.0
    else:
        kind = 1.0
        kx, ky = (math.pi * s / antenna.wavelength for s in (antenna.width, antenna.height))
    tables = [antenna.field_u(np.arange(int(math.ceil(k / du)) + 2) * du) for k in (kx, ky) if k > 0.0]
    if sum(t.size for t in tables) > 2_000_000:
        raise ParameterError("du: the pattern table would exceed 2e6 entries; use a larger du")
    head = [kind, kx, ky, du, tables[0].size, tables[-1].size if kind else 0, antenna.peak_gain_dbi,
            antenna.floor_dbi]
    return np.concatenate([np.array(head, dtype=float), *tables])


@nb.njit(cache=True, inline="always")
def table_at(table, start, n, x):
    """Table ``table[start : start + n]`` at fractional index ``x ≥ 0`` (linear; held past the
    end): the pattern tables' lookup, here and in the beacon's monopulse channels."""
    j = int(x)
    if j >= n - 1:
        return table[start + n - 1]
    f = x - j
    return table[start + j] * (1.0 - f) + table[start + j + 1] * f


@nb.njit(cache=True)
def gain_loss_db(table, x, y, z):
    """Gain below the peak [dB, ≥ 0] toward the direction (x, y, z) in the aperture frame (z the
    boresight, x the panel's width axis; need not be unit), from :func:`pattern_table`'s ``table``:
    the field interpolated linearly in u, the loss capped at ``peak − floor``."""
    cap = max(table[6] - table[7], 0.0)
    r = math.sqrt(x * x + y * y + z * z)
    if z <= 0.0 or r == 0.0:
        return cap
    inv = 1.0 / (r * table[3])
    nx = int(table[4])
    if table[0] == 0.0:
        e = table_at(table, TABLE_HEADER, nx, table[1] * math.sqrt(x * x + y * y) * inv)
    else:
        e = table_at(table, TABLE_HEADER, nx, table[1] * abs(x) * inv) \
            * table_at(table, TABLE_HEADER + nx, int(table[5]), table[2] * abs(y) * inv)
    e = abs(e)
    if e <= 0.0:
        return cap
    return min(-20.0 * math.log10(e), cap)


DISH_DIAMETER_M = 0.6
"""A beacon section's default dish diameter [m] (θ3 = 2.97° at 11.7 GHz; docs/rf.md)."""


def aperture_of(section) -> Dish | Panel:
    """The :class:`Dish` or :class:`Panel` of a section with the beacon's aperture keys
    (``antenna``, ``diameter_m`` or ``width_m``/``height_m``, ``frequency_ghz``,
    ``taper_exponent``, ``edge_taper_db``, ``extra_efficiency``): the one place the receiver, the
    RF tracker and the RF KPIs build it from a scenario. A dish without ``diameter_m`` is
    :data:`DISH_DIAMETER_M` across."""
    taper = {k: v for k in ("taper_exponent", "edge_taper_db")
             if (v := getattr(section, k)) is not None}
    if section.antenna == "dish":
        diameter = DISH_DIAMETER_M if section.diameter_m is None else section.diameter_m
        return Dish(diameter, section.frequency_ghz * 1e9,
                    extra_efficiency=section.extra_efficiency, **taper)
    return Panel(section.width_m, section.height_m, section.frequency_ghz * 1e9,
                 extra_efficiency=section.extra_efficiency, **taper)


def aperture_axes(antenna: Dish | Panel) -> tuple[tuple[float, float], tuple[float, float]]:
    """Per aperture axis (x, y): ``k = πL/λ`` [per unit direction cosine] and θ3 [rad] (a dish:
    the same on both)."""
    if isinstance(antenna, Dish):
        th = antenna.beamwidth_3db()
        return (antenna.k, antenna.k), (th, th)
    lam = antenna.wavelength
    return ((math.pi * antenna.width / lam, math.pi * antenna.height / lam),
            (antenna.beamwidth_3db("width"), antenna.beamwidth_3db("height")))


def aperture_rotation(boresight) -> np.ndarray:
    """``R_DA`` (3×3, dish ← aperture): the shortest rotation taking the dish z axis onto the
    unit ``boresight`` (dish frame); a boresight along −z turns about x. The aperture frame of
    the beacon receiver (its monopulse errors are along its x, y) and of the RF tracker."""
    b = np.asarray(boresight, dtype=float)
    b = b / np.linalg.norm(b)
    c = b[2]
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    k = np.array([-b[1], b[0], 0.0])  # z × b
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


# --------------------------------------------------------------------------------------------- monopulse
def illumination_family(antenna: Dish | Panel) -> tuple[tuple[float, float], tuple[float, float]]:
    """Weights and Λ orders of the sum field: ``E = (w1·Λ_n1 + w2·Λ_n2)/(w1 + w2)``
    (:meth:`Dish.field_u`, :meth:`Panel.field_u`)."""
    _, p, w1, w2 = antenna._weights()
    return (w1, w2), ((1.0, p + 1.0) if isinstance(antenna, Dish) else (0.5, p + 0.5))


def difference_field_u(antenna: Dish | Panel, u) -> np.ndarray:
    """``D(u) = −E'(u)/u`` of the sum field ``E`` (:meth:`Dish.field_u` / :meth:`Panel.field_u`),
    even in u: from ``Λ_ν'(u) = −u/(2(ν+1))·Λ_{ν+1}(u)``,
    ``D = (w1·Λ_{n1+1}/(2(n1+1)) + w2·Λ_{n2+1}/(2(n2+1)))/(w1 + w2)``. A monopulse difference
    channel is ``Δx = c·u_x·D(u)`` (``c`` of :func:`difference_normalisation`)."""
    (w1, w2), (n1, n2) = illumination_family(antenna)
    return (w1 * _lam(n1 + 1.0, u) / (2.0 * (n1 + 1.0))
            + w2 * _lam(n2 + 1.0, u) / (2.0 * (n2 + 1.0))) / (w1 + w2)


def boresight_d0(antenna: Dish | Panel) -> float:
    """``D(0)`` with ``E(u) ≈ 1 − D(0)·u²/2`` near the boresight: from ``Λ_ν(u) ≈ 1 −
    u²/(4(ν+1))``, ``D(0) = Σ w_j/(2(n_j+1)) / Σ w_j`` (:func:`difference_field_u` at 0)."""
    (w1, w2), (n1, n2) = illumination_family(antenna)
    return float((w1 / (2.0 * (n1 + 1.0)) + w2 / (2.0 * (n2 + 1.0))) / (w1 + w2))


def difference_normalisation(antenna: Dish | Panel) -> float:
    """``c = √(∫f² / ∫x²f²)`` over the aperture (unit radius / half-length): the monopulse
    difference illumination ``c·x·f`` radiates the power of the sum illumination ``f``."""
    from scipy.special import beta

    C, p = antenna.pedestal, antenna.taper_exponent
    if isinstance(antenna, Dish):  # ∫f² dA = 2π·∫f² r dr, ∫x²f² dA = π·∫f² r³ dr
        i1 = C * C / 2.0 + C * (1.0 - C) / (p + 1.0) + (1.0 - C) ** 2 / (2.0 * (2.0 * p + 1.0))
        i3 = (C * C / 4.0 + C * (1.0 - C) / ((p + 1.0) * (p + 2.0))
              + (1.0 - C) ** 2 / (2.0 * (2.0 * p + 1.0) * (2.0 * p + 2.0)))
        return math.sqrt(2.0 * i1 / i3)
    j0 = 2.0 * C * C + 2.0 * C * (1.0 - C) * beta(0.5, p + 1.0) + (1.0 - C) ** 2 * beta(0.5, 2 * p + 1)
    j2 = (2.0 / 3.0 * C * C + 2.0 * C * (1.0 - C) * beta(1.5, p + 1.0)
          + (1.0 - C) ** 2 * beta(1.5, 2 * p + 1))
    return math.sqrt(j0 / j2)


# --------------------------------------------------------------------------------------------- link budget
def free_space_loss_db(range_m, frequency_hz) -> np.ndarray:
    """Free-space path loss ``20·log10(4πR/λ)`` [dB]."""
    r, f = np.asarray(range_m, dtype=float), np.asarray(frequency_hz, dtype=float)
    if np.any(~(r > 0)) or np.any(~(f > 0)) or not (np.all(np.isfinite(r)) and np.all(np.isfinite(f))):
        raise ParameterError("free_space_loss_db: range_m and frequency_hz must be finite and > 0")
    return 20.0 * np.log10(4.0 * np.pi * r * f / C_LIGHT)


def noise_temperature_k(noise_figure_db: float) -> float:
    """Equivalent noise temperature of a noise figure: ``T0·(10^(NF/10) − 1)`` [K]."""
    return T0 * (10.0 ** (_num(noise_figure_db, "noise_figure_db", 0.0, 30.0) / 10.0) - 1.0)


def g_over_t_dbk(gain_dbi: float, system_temperature_k: float) -> float:
    """Figure of merit ``G − 10·log10(T_sys)`` [dB/K]."""
    return gain_dbi - 10.0 * math.log10(_num(system_temperature_k, "system_temperature_k", 0.0, 1e5, True))


@dataclass(frozen=True)
class Link:
    """A beacon's downlink: ``C/N0 = EIRP − L_fs(R, f) − L_atm − L_other + G/T − 10·log10 k``."""

    eirp_dbw: float
    frequency: float
    g_over_t_dbk: float
    atmospheric_loss_db: float = 0.0
    other_loss_db: float = 0.0

    def __post_init__(self):
        _num(self.eirp_dbw, "link.eirp_dbw", -100.0, 100.0)
        _num(self.frequency, "link.frequency", 0.0, 1e12, open_lo=True)
        _num(self.g_over_t_dbk, "link.g_over_t_dbk", -100.0, 100.0)
        _num(self.atmospheric_loss_db, "link.atmospheric_loss_db", 0.0, 100.0)
        _num(self.other_loss_db, "link.other_loss_db", 0.0, 100.0)

    def cn0_constant_db(self) -> float:
        """``K`` of ``C/N0 = K − 20·log10(R) − losses``, for :func:`cn0_dbhz_nb`."""
        return (self.eirp_dbw - 20.0 * math.log10(4.0 * math.pi * self.frequency / C_LIGHT)
                - self.atmospheric_loss_db - self.other_loss_db + self.g_over_t_dbk - BOLTZMANN_DB)

    def cn0_dbhz(self, range_m, extra_loss_db=0.0) -> np.ndarray:
        """C/N0 [dB-Hz] at slant range ``range_m`` with further losses (mispointing, blockage, fade)."""
        return (self.eirp_dbw - free_space_loss_db(range_m, self.frequency) - self.atmospheric_loss_db
                - self.other_loss_db + self.g_over_t_dbk - BOLTZMANN_DB - np.asarray(extra_loss_db))


SYSTEM_TEMPERATURE_K = 150.0
"""A receiver's default system noise temperature [K]: with the default 0.6 m dish's 35.8 dBi at
11.7 GHz, G/T = 14.0 dB/K, the class of 60 cm maritime Ku-band terminals (docs/rf.md)."""


ANTENNA_TEMPERATURE_K = 50.0
"""The default antenna noise temperature [K] added to a noise figure's: sky and ground at the
antenna, clear sky at Ku band and a moderate elevation (docs/rf.md)."""


def system_temperature_of(section) -> float:
    """The system noise temperature [K] of a section with the beacon's noise keys: its
    ``antenna_temperature_k`` (default :data:`ANTENNA_TEMPERATURE_K`) plus the noise figure's
    temperature when ``noise_figure_db`` is given, else its ``system_temperature_k`` (default
    :data:`SYSTEM_TEMPERATURE_K`)."""
    if section.noise_figure_db is not None:
        t_ant = section.antenna_temperature_k
        return (ANTENNA_TEMPERATURE_K if t_ant is None else t_ant) \
            + noise_temperature_k(section.noise_figure_db)
    return section.system_temperature_k or SYSTEM_TEMPERATURE_K


def link_of(section, antenna: Dish | Panel) -> Link:
    """The :class:`Link` of a section with the beacon's link keys (``eirp_dbw``,
    ``atmospheric_loss_db``, the noise keys of :func:`system_temperature_of`) into ``antenna``
    (its peak gain): the one place the receiver and the RF tracker build it."""
    return Link(section.eirp_dbw, antenna.frequency,
                g_over_t_dbk(antenna.peak_gain_dbi, system_temperature_of(section)),
                section.atmospheric_loss_db)


@nb.njit(cache=True)
def cn0_dbhz_nb(constant_db, range_m, loss_db):
    """C/N0 [dB-Hz] from :meth:`Link.cn0_constant_db`, the range [m] and the extra losses [dB]."""
    return constant_db - 20.0 * math.log10(range_m) - loss_db


# --------------------------------------------------------------------------------------------- detector noise
def cn0_estimate_sigma_hz(cn0_dbhz, noise_bandwidth_hz: float, averaging_time_s: float) -> np.ndarray:
    """σ of the C/N0 estimate (linear, Hz): ``√((2·C/N0 + B)/T)``; valid for ``B·T`` ≳ 10."""
    B = _num(noise_bandwidth_hz, "noise_bandwidth_hz", 0.0, 1e9, True)
    T = _num(averaging_time_s, "averaging_time_s", 0.0, 1e6, True)
    return np.sqrt((2.0 * 10.0 ** (np.asarray(cn0_dbhz, dtype=float) / 10.0) + B) / T)


def level_sigma_db(cn0_dbhz, noise_bandwidth_hz: float, averaging_time_s: float) -> np.ndarray:
    """σ of the carrier level estimate [dB] (small-noise: ``10/ln 10 · σ(Ĉ/N0) / (C/N0)``)."""
    s = cn0_estimate_sigma_hz(cn0_dbhz, noise_bandwidth_hz, averaging_time_s)
    return 10.0 / math.log(10.0) * s / 10.0 ** (np.asarray(cn0_dbhz, dtype=float) / 10.0)


@nb.njit(cache=True)
def cn0_estimate_dbhz_nb(cn0_dbhz, noise_bandwidth_hz, averaging_time_s, w, floor_dbhz):
    """One detector reading [dB-Hz]: the true C/N0 plus ``w``·σ (``w`` a standard normal draw) in
    linear units — so a blocked carrier reads noise around zero — then in dB, not below ``floor_dbhz``."""
    c = 10.0 ** (cn0_dbhz / 10.0)
    est = c + w * math.sqrt((2.0 * c + noise_bandwidth_hz) / averaging_time_s)
    floor = 10.0 ** (floor_dbhz / 10.0)
    return 10.0 * math.log10(max(est, floor))


# --------------------------------------------------------------------------------------------- scintillation
@dataclass(frozen=True)
class Scintillation:
    """Log-amplitude scintillation [dB]: first-order Gauss–Markov, σ ``sigma_db``, correlation time [s]."""

    sigma_db: float
    correlation_time: float

    def __post_init__(self):
        _num(self.sigma_db, "scintillation.sigma_db", 0.0, 30.0)
        _num(self.correlation_time, "scintillation.correlation_time", 0.0, 1e6, open_lo=True)

    def coefficients(self, dt: float) -> tuple[float, float]:
        """``(a, q)`` of the exact discretisation ``x[k+1] = a·x[k] + q·w[k]``, ``w ~ N(0, 1)``."""
        a = math.exp(-_num(dt, "dt", 0.0, 1e6, True) / self.correlation_time)
        return a, self.sigma_db * math.sqrt(1.0 - a * a)

    def sample(self, n: int, dt: float, seed) -> np.ndarray:
        """``n`` samples at ``dt`` [s], started in the stationary distribution; the same seed gives the
        same samples."""
        a, q = self.coefficients(dt)
        if int(n) != n or n < 1:
            raise ParameterError(f"n: must be a whole number >= 1, got {n!r}")
        rng = np.random.default_rng(seed)
        x0 = self.sigma_db * rng.standard_normal()
        w = rng.standard_normal(int(n) - 1)
        out = np.empty(int(n))
        out[0] = x0
        from scipy.signal import lfilter

        out[1:] = lfilter([q], [1.0, -a], w, zi=[a * x0])[0]
        return out


@nb.njit(cache=True)
def gauss_markov_step(x, a, q, w):
    """The next sample of :class:`Scintillation` from ``x``: ``a·x + q·w``."""
    return a * x + q * w


# --------------------------------------------------------------------------------------------- blockage
@dataclass(frozen=True)
class Sector:
    """A blocked sector in the vehicle frame: azimuth from ``az_min`` counter-clockwise to ``az_max``
    [rad] (across ±π when ``az_max < az_min``), elevation ``el_min`` to ``el_max`` [rad], both edges
    inside; ``attenuation_db`` (``inf``: full block)."""

    az_min: float
    az_max: float
    el_min: float
    el_max: float
    attenuation_db: float = math.inf

    def __post_init__(self):
        for f in ("az_min", "az_max"):
            _num(getattr(self, f), f"blockage.{f}", -math.pi, math.pi)
        for f in ("el_min", "el_max"):
            _num(getattr(self, f), f"blockage.{f}", -math.pi / 2, math.pi / 2)
        if self.az_min == self.az_max:
            raise ParameterError("blockage.az_max: equals az_min (use -180 and 180 for all round)")
        if self.el_max < self.el_min:
            raise ParameterError("blockage.el_max: below el_min")
        if math.isnan(self.attenuation_db) or self.attenuation_db < 0.0:
            raise ParameterError("blockage.attenuation_db: must be >= 0 (inf for a full block)")

    @classmethod
    def from_deg(cls, az_min_deg, az_max_deg, el_min_deg, el_max_deg, attenuation_db=math.inf) -> Sector:
        r = math.radians
        return cls(r(az_min_deg), r(az_max_deg), r(el_min_deg), r(el_max_deg), attenuation_db)


def pack_sectors(sectors) -> np.ndarray:
    """The ``(n, 5)`` array of :func:`blockage_db`: ``az_min, width, el_min, el_max, attenuation_db``."""
    rows = [[s.az_min, (s.az_max - s.az_min) % (2.0 * math.pi) or 2.0 * math.pi, s.el_min, s.el_max,
             s.attenuation_db] for s in sectors]
    return np.array(rows, dtype=float).reshape(len(rows), 5)


@nb.njit(cache=True)
def blockage_db(az, el, sectors):
    """Attenuation [dB] toward vehicle-frame azimuth ``az`` and elevation ``el`` [rad]: the largest of
    the sectors that contain the direction (overlapping sectors do not add), 0 outside all."""
    worst = 0.0
    for k in range(sectors.shape[0]):
        if sectors[k, 2] <= el <= sectors[k, 3] and (az - sectors[k, 0]) % (2.0 * math.pi) <= sectors[k, 1]:
            worst = max(worst, sectors[k, 4])
    return worst


def vehicle_az_el(direction):
    """Azimuth (counter-clockwise from the bow, x, toward port, y; in (−π, π]) and elevation [rad] of
    a vehicle-frame direction (..., 3) — the antenna's own azimuth-joint convention."""
    d = np.asarray(direction, dtype=float)
    return np.arctan2(d[..., 1], d[..., 0]), np.arctan2(d[..., 2], np.hypot(d[..., 0], d[..., 1]))


# --------------------------------------------------------------------------------------------- latency
@dataclass(frozen=True)
class Detector:
    """The detector / AGC output: a first-order low-pass of ``time_constant`` [s] (0: none) after a pure
    ``delay`` [s]. Discretised exactly for an input held over each step: ``y[k] = a·y[k−1] +
    (1 − a)·u[k−1−n]`` with ``a = exp(−dt/τ)``, ``n = delay/dt`` (a whole number of steps)."""

    time_constant: float
    delay: float = 0.0

    def __post_init__(self):
        _num(self.time_constant, "detector.time_constant", 0.0, 1e4)
        _num(self.delay, "detector.delay", 0.0, 1e4)

    def coefficients(self, dt: float) -> tuple[float, int]:
        """``(a, n_delay)`` for steps of ``dt`` [s]."""
        dt = _num(dt, "dt", 0.0, 1e4, True)
        a = math.exp(-dt / self.time_constant) if self.time_constant > 0.0 else 0.0
        return a, whole_periods(self.delay, dt, "detector.delay", "steps")

    def initial_state(self, dt: float, y0: float = 0.0):
        """``(state, delay_line)`` for :func:`detector_step`, at rest at ``y0``."""
        return np.array([y0, 0.0]), np.full(self.coefficients(dt)[1], float(y0))

    def response(self, u, dt: float, y0: float = 0.0) -> np.ndarray:
        """Output for the input samples ``u`` at ``dt``, from rest at ``y0``."""
        a, n = self.coefficients(dt)
        u = np.asarray(u, dtype=float)
        ud = np.concatenate([np.full(n, float(y0)), u])[: u.size]
        if a == 0.0:
            return ud
        from scipy.signal import lfilter

        return lfilter([0.0, 1.0 - a], [1.0, -a], ud, zi=[y0])[0] if u.size else ud


@nb.njit(cache=True)
def detector_step(u, a, state, delay_line):
    """Feed one input sample ``u``; returns the output at this step (:class:`Detector`)."""
    n = delay_line.size
    if n > 0:
        i = int(state[1])
        ud = delay_line[i]
        delay_line[i] = u
        state[1] = (i + 1) % n
    else:
        ud = u
    if a == 0.0:
        return ud
    y = state[0]
    state[0] = a * y + (1.0 - a) * ud
    return y
