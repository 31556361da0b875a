"""``beacon``: the beacon receiver — the satellite beacon's C/N0 as the terminal measures it, and,
with a monopulse feed, the difference/sum error signals.

Per sample, at ``rate_hz`` (averaging time ``T = 1/rate_hz``), from the true geometry of the loop
block (formulas, defaults and sources: ``docs/rf.md``, "Beacon receiver")::

    v = R_WVᵀ·los                 the line of sight in the vehicle frame (R_WV from vehicle_rpy)
    d = R_VDᵀ·v                   … in the dish frame (R_VD = r_vehicle_dish at the true angles)
    a = R_DAᵀ·d                   … in the aperture frame (z the boresight; see below)
    C/N0 = K − 20·log10(R) − L_pattern(a) − L_block(az_v, el_v) − L_out(t) + x_scint [dB-Hz]
    reading = detector(C/N0 + noise of B and T), then a first-order lag τ after a delay L

``K`` is the link constant of :class:`workbench.models.rf.Link` (beacon EIRP, ``frequency_ghz``,
G/T from the pattern's peak gain and the system temperature, ``atmospheric_loss_db``), ``R`` the
slant range, ``L_pattern`` :func:`~workbench.models.rf.gain_loss_db` of the pattern table,
``L_block`` :func:`~workbench.models.rf.blockage_db` of the vehicle-frame azimuth/elevation of
``v`` (:func:`~workbench.models.rf.vehicle_az_el`'s convention), ``L_out`` the ``loss_db`` of
the scheduled outage (``outages``: a bridge, trees, a tunnel — what the vehicle-frame sectors do
not describe) the sample's time of arrival ``t`` falls in (0 outside them; added to the sectors'
loss: two obstructions in the path), ``x_scint`` a first-order
Gauss–Markov process [dB] started in its stationary distribution, the detector reading
:func:`~workbench.models.rf.cn0_estimate_dbhz_nb` (σ = √((2·C/N0 + B)/T) in linear units, not
below ``floor_dbhz``). The lag and the delay are :class:`~workbench.models.rf.Detector`'s,
applied to the reading in dB (a log detector / AGC voltage); the first reading fills the delay
line and starts the lag at rest.

**Aperture frame.** Its z axis is the plant's boresight (``ctx.plant.boresight``, dish frame);
its x, y are the dish frame's x, y turned by the shortest rotation taking the dish z onto the
boresight (the identity for the default boresight (0, 0, 1)). A panel's width lies along the
aperture x axis; the monopulse errors are along aperture x and y.

**Monopulse** (``feed = "monopulse"``). The feed forms a sum channel Σ (the antenna's pattern)
and difference channels Δx, Δy whose aperture illumination is the sum illumination times the odd
ramp x (resp. y), normalised to the same radiated power; then Δx ∝ ∂Σ/∂u_x and, with
``D(u) = −E'(u)/u`` of the sum field ``E``, closed forms for the (1 − r²)^p-on-a-pedestal family
(:func:`~workbench.models.rf.difference_field_u`)::

    Σ = E(u),    Δx = c·u_x·D(u)        (dish, u = |u|; a panel per axis, separable)

``c = √(∫f²/∫x²f²)`` the power normalisation. The receiver forms ``ρ̂ = Re(Δ̂·Σ̂*)/|Σ̂|²`` from
the channels' complex amplitudes averaged over T, each with complex noise of variance N0/T, and
outputs ``error = ρ̂/s``, ``s = c·k·D(0)`` the boresight slope (k = πL/λ): for small angles the
off-axis angle component [rad], positive when the satellite lies toward +x. Its noise is
``σ = θ3/(k_m·√(2·(C/N0)·T))``, ``k_m = s·θ3`` the normalised monopulse slope (Barton's/Sherman's
form; ``k_m`` = 1.62 for a uniform disc, 1.61 for a uniform line: the textbooks' "k_m ≈ 1.6").
Beyond the main lobe the ratio is garbage (it diverges at the sum's first null, flips in the
sidelobes), as real monopulse: the error is clipped to ±θ3 (per plane for a panel) and
``valid`` is 0 when it was clipped on either axis or the sample's C/N0 reading is below
``lock_threshold_dbhz`` (what the receiver itself sees: no truth). The errors and ``valid`` go
through the same delay as the reading, not the level detector's lag. The monopulse channels use
the ideal pattern (no floor), their noise is independent of the level detector's (a
simplification: both come from the sum channel in a receiver).

Slot ``sensors.<name>`` = (``cn0_dbhz`` [dB-Hz], ``error_x``, ``error_y`` [rad], ``valid``
[0/1]); with ``feed = "single"`` the last three are 0 (the slot's columns are the component
type's, whatever the feed).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from workbench.components import (
    FLAG,
    SENSORS,
    Fields,
    Model,
    Output,
    Spec,
    bus as B,
    step_kernel,
)
from workbench.components.schema import NonNegative, Positive, Section
from workbench.errors import ParameterError, WorkbenchError
from workbench.models.kinematics_nb import rpy_rotation
from workbench.models.rf import (
    TABLE_HEADER,
    Dish,
    Panel,
    Sector,
    aperture_axes,
    aperture_of,
    aperture_rotation,
    blockage_db,
    boresight_d0,
    cn0_dbhz_nb,
    cn0_estimate_dbhz_nb,
    difference_field_u,
    difference_normalisation,
    gain_loss_db,
    gauss_markov_step,
    link_of,
    pack_sectors,
    pattern_table,
    table_at,
)
from workbench.sensors._noise import HEADER, noise_prepare

Az = Annotated[float, Field(ge=-180, le=180)]
El = Annotated[float, Field(ge=-90, le=90)]

class BlockageSector(Section):
    """A sector of the vehicle frame where the beacon is attenuated: azimuth counter-clockwise
    from the bow (x) toward port (y), from ``az_min_deg`` to ``az_max_deg`` (across ±180° when
    ``az_max_deg < az_min_deg``), elevation ``el_min_deg`` to ``el_max_deg``, edges inside."""

    az_min_deg: Az
    az_max_deg: Az
    el_min_deg: El
    el_max_deg: El
    loss_db: Annotated[float, Field(ge=0, allow_inf_nan=True)] = math.inf  # inf: full block

    @model_validator(mode="after")
    def _extent(self):
        if self.az_min_deg == self.az_max_deg:
            raise ValueError("az_max_deg: equals az_min_deg (use -180 and 180 for all round)")
        if self.el_max_deg < self.el_min_deg:
            raise ValueError("el_max_deg: below el_min_deg")
        return self


class Outage(Section):
    """A scheduled outage of the beacon, whatever the direction (a bridge, trees, a tunnel, a
    harbour crane): ``loss_db`` more path loss (inf: no carrier) for the signal arriving in
    ``[start_s, start_s + duration_s)`` — the plant steps nearest the two edges, as a sensor
    fault's window."""

    start_s: Annotated[float, Field(ge=0, le=1e7)]
    duration_s: Annotated[float, Field(gt=0, le=1e7)]
    loss_db: Annotated[float, Field(ge=0, allow_inf_nan=True)] = math.inf  # inf: full block


class BeaconConfig(Section):
    """Beacon receiver: C/N0 of the satellite's beacon through the antenna pattern, blockage,
    scintillation, detector noise and lag; optionally monopulse error signals."""

    type: Literal["beacon"] = "beacon"
    rate_hz: Positive = 100.0  # readings per second; each averages 1/rate_hz
    antenna: Literal["dish", "panel"] = "dish"
    diameter_m: Positive | None = None  # dish; default 0.6 m (rf.DISH_DIAMETER_M)
    width_m: Positive | None = None  # panel, along the aperture x axis (required for a panel)
    height_m: Positive | None = None  # panel, along the aperture y axis (required for a panel)
    # the (1 − r²)^p-on-a-pedestal illumination (workbench.models.rf): default dish p = 1 on a
    # −20 dB pedestal (θ3 = 69.6 λ/D), panel uniform (p = 0, no pedestal: edge −inf)
    taper_exponent: Annotated[float, Field(ge=0, le=20)] | None = None
    edge_taper_db: Annotated[float, Field(le=0, allow_inf_nan=True)] | None = None
    extra_efficiency: Annotated[float, Field(gt=0, le=1)] = 0.85  # spillover, surface, losses
    frequency_ghz: Positive = 11.7  # the beacon (Ku downlink band 10.7–12.75 GHz)
    eirp_dbw: Annotated[float, Field(ge=-100, le=100)] = 12.0  # beacon EIRP toward the site
    system_temperature_k: Positive | None = None  # default 150 K (G/T 14 dB/K with the dish)
    noise_figure_db: Annotated[float, Field(ge=0, le=30)] | None = None  # instead of the above
    # sky + antenna, added to the noise figure's; with noise_figure_db only, default 50 K
    antenna_temperature_k: NonNegative | None = None
    atmospheric_loss_db: Annotated[float, Field(ge=0, le=100)] = 0.3  # clear-sky gases
    noise_bandwidth_hz: Positive = 1000.0  # detector noise bandwidth B (B·T >= 1)
    time_constant_s: NonNegative = 0.01  # the level detector's first-order lag (0: none)
    latency_s: NonNegative = 0.01  # a whole number of samples
    scintillation_db: Annotated[float, Field(ge=0, le=30)] = 0.1  # 1σ, log-amplitude
    scintillation_time_s: Positive = 1.0  # its correlation time
    blockage: tuple[BlockageSector, ...] = ()
    outages: tuple[Outage, ...] = ()  # in time order, disjoint
    floor_dbhz: Annotated[float, Field(ge=-100, le=100)] = 20.0  # the reading with no carrier
    lock_threshold_dbhz: float = 35.0  # monopulse errors valid only above this reading
    feed: Literal["single", "monopulse"] = "single"

    @model_validator(mode="after")
    def _consistent(self):
        # The keys that only apply with another one default to None (the default that applies
        # is filled in when the receiver is built, workbench.models.rf): the resolved config
        # (exclude_none) then holds only the keys in use and validates again as it is.
        if self.antenna == "panel":
            for key in ("width_m", "height_m"):
                if getattr(self, key) is None:
                    raise ValueError(f"{key}: required with antenna = 'panel'")
            if self.diameter_m is not None:
                raise ValueError("diameter_m: a dish key (antenna = 'panel' takes width_m and "
                                 "height_m)")
        else:
            for key in ("width_m", "height_m"):
                if getattr(self, key) is not None:
                    raise ValueError(f"{key}: a panel key (set antenna = 'panel', or use "
                                     f"diameter_m)")
        if self.system_temperature_k is not None and self.noise_figure_db is not None:
            raise ValueError("noise_figure_db: give system_temperature_k or noise_figure_db, "
                             "not both")
        if self.antenna_temperature_k is not None and self.noise_figure_db is None:
            raise ValueError("antenna_temperature_k: used with noise_figure_db only (else "
                             "system_temperature_k is the whole system's)")
        for j in range(1, len(self.outages)):
            before, this = self.outages[j - 1], self.outages[j]
            end = before.start_s + before.duration_s
            if this.start_s < end:
                raise ValueError(f"outages.{j}.start_s: {this.start_s:g} s is before outages."
                                 f"{j - 1} ends ({end:g} s): outages are in time order and do "
                                 f"not overlap")
        return self


ENTRY = 4
"""Delay-line entry: the raw reading [dB-Hz], error x, error y [rad], valid."""
WIDTH_SINGLE, WIDTH_MONOPULSE = 2, 8
"""Normals per sample: the detector's and the scintillation's; then Σ, Δx, Δy (re, im each)."""

SPEC = Spec(params=Fields(K=1, bandwidth=1, T=1, floor=1, lock=1, scint_a=1, scint_q=1, lag_a=1,
                          R_ap=9, k=2, gain_c=2, slope=2, theta3=2, sigma_n=1),
            state=Fields(**HEADER, pos=1, scint=1, lag=1, outage=1),
            ints=Fields(every=1, noise=1, width=1, nlat=1, panel=1, rotate=1, mono=1, tab=1,
                        ntab=1, dtab=1, nsect=1, sect=1, nout=1, outs=1),
            outputs=(Output(columns=("cn0_dbhz", "error_x", "error_y", "valid"),
                            unit={"cn0_dbhz": "dB-Hz", "error": "rad", "valid": FLAG}),),
            noise_width=WIDTH_MONOPULSE, reads_truth=True)
"""Parameters: the link constant K [dB], the noise bandwidth [Hz], the averaging time [s], the
floor and lock threshold [dB-Hz], the scintillation's (a, q), the lag's e^{−T/τ}, the aperture
rotation R_DA (row-major, dish ← aperture), per axis k = πL/λ, the difference channels' power
normalisation c, the boresight slope s = c·k·D(0) and θ3 [rad], the channel noise σ = √(1/(2T))
(N0 = 1); then the tail: the pattern table (:func:`~workbench.models.rf.pattern_table`), the
difference tables D(u) on the same grid, the packed sectors, the outages (first and end plant
step, loss [dB] each). State: the delay line's position, the scintillation [dB], the lag's
output, the first outage not over yet; then the delay line, then the noise rows."""
P, S, I = SPEC.P, SPEC.S, SPEC.I
RING = SPEC.state.size


# --------------------------------------------------------------------------------------------- monopulse
def monopulse_constants(antenna) -> dict[str, np.ndarray]:
    """Per aperture axis (x, y): ``slope`` s = c·k·D(0) [1/rad] (the ratio Δ/Σ per radian off
    boresight), ``theta3`` [rad] and ``k_m`` = s·θ3, the normalised monopulse slope of
    ``σ_θ = θ3/(k_m·√(2·(C/N0)·T))``."""
    k, th = (np.array(v) for v in aperture_axes(antenna))
    slope = difference_normalisation(antenna) * k * boresight_d0(antenna)
    return {"slope": slope, "theta3": th, "k_m": slope * th}


def monopulse_ratio(antenna, direction) -> np.ndarray:
    """The noiseless calibrated errors (Δx/Σ, Δy/Σ)/s [rad] toward ``direction`` (..., 3) in the
    aperture frame (front hemisphere): the numpy form of the compiled step, unclipped."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    (kx, ky), _ = aperture_axes(antenna)
    ux, uy = kx * d[..., 0], ky * d[..., 1]
    s = monopulse_constants(antenna)["slope"]
    c = difference_normalisation(antenna)
    if isinstance(antenna, Dish):
        u = np.hypot(ux, uy)
        ratio = c * difference_field_u(antenna, u) / antenna.field_u(u)
        return np.stack([ratio * ux / s[0], ratio * uy / s[1]], axis=-1)
    return np.stack([c * ux * difference_field_u(antenna, ux) / antenna.field_u(ux) / s[0],
                     c * uy * difference_field_u(antenna, uy) / antenna.field_u(uy) / s[1]],
                    axis=-1)


# --------------------------------------------------------------------------------------------- step
@step_kernel
def beacon_step(f, i, s, bus, k):
    """One reading: the true line of sight through the pattern, blockage and scintillation into
    the link budget, the detector's noisy estimate (and the monopulse ratio), the delay line and
    the lag."""
    first = s[S.count] == 0.0
    row = i[I.noise] + i[I.width] * (k // i[I.every] - np.int64(s[S.j0]))
    R = rpy_rotation(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2])
    l0, l1, l2 = bus[B.LOS], bus[B.LOS + 1], bus[B.LOS + 2]
    v0 = R[0] * l0 + R[3] * l1 + R[6] * l2  # vehicle frame: R_WVᵀ·los
    v1 = R[1] * l0 + R[4] * l1 + R[7] * l2
    v2 = R[2] * l0 + R[5] * l1 + R[8] * l2
    m = B.R_VD
    a0 = bus[m] * v0 + bus[m + 3] * v1 + bus[m + 6] * v2  # dish frame: R_VDᵀ·v
    a1 = bus[m + 1] * v0 + bus[m + 4] * v1 + bus[m + 7] * v2
    a2 = bus[m + 2] * v0 + bus[m + 5] * v1 + bus[m + 8] * v2
    if i[I.rotate] == 1:  # aperture frame: R_DAᵀ·d
        r = P.R_ap
        a0, a1, a2 = (f[r] * a0 + f[r + 3] * a1 + f[r + 6] * a2,
                      f[r + 1] * a0 + f[r + 4] * a1 + f[r + 7] * a2,
                      f[r + 2] * a0 + f[r + 5] * a1 + f[r + 8] * a2)
    tab, ntab = i[I.tab], i[I.ntab]
    loss = gain_loss_db(f[tab:tab + ntab], a0, a1, a2)
    block = 0.0
    n_sect = i[I.nsect]
    if n_sect > 0:
        az = math.atan2(v1, v0)
        el = math.atan2(v2, math.hypot(v0, v1))
        block = blockage_db(az, el, f[i[I.sect]:i[I.sect] + 5 * n_sect].reshape((n_sect, 5)))
    n_out = i[I.nout]
    if n_out > 0:  # the scheduled outages (in time order, disjoint): the first not over yet
        j, o = np.int64(s[S.outage]), i[I.outs]
        while j < n_out and k >= f[o + 3 * j + 1]:
            j += 1
        s[S.outage] = j
        if j < n_out and k >= f[o + 3 * j]:
            block += f[o + 3 * j + 2]
    x = s[S.scint]
    s[S.scint] = gauss_markov_step(x, f[P.scint_a], f[P.scint_q], s[row + 1])
    base = cn0_dbhz_nb(f[P.K], bus[B.SLANT_RANGE], block - x)  # C/N0 on the peak of the beam
    raw = cn0_estimate_dbhz_nb(base - loss, f[P.bandwidth], f[P.T], s[row], f[P.floor])
    ex, ey, valid = 0.0, 0.0, 0.0
    if i[I.mono] == 1:
        sig, dx, dy = 0.0, 0.0, 0.0  # noiseless channel amplitudes, field of the beam's peak
        r = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if a2 > 0.0 and r > 0.0:
            du = f[tab + 3]
            nx = np.int64(f[tab + 4])
            ux, uy = f[P.k] * a0 / r, f[P.k + 1] * a1 / r
            e0, d0 = tab + TABLE_HEADER, i[I.dtab]
            if i[I.panel] == 0:
                u = math.sqrt(ux * ux + uy * uy) / du
                sig = table_at(f, e0, nx, u)
                dd = table_at(f, d0, nx, u)
                dx, dy = f[P.gain_c] * ux * dd, f[P.gain_c + 1] * uy * dd
            else:
                ny = np.int64(f[tab + 5])
                qx, qy = abs(ux) / du, abs(uy) / du
                sx, sy = table_at(f, e0, nx, qx), table_at(f, e0 + nx, ny, qy)
                sig = sx * sy
                dx = f[P.gain_c] * ux * table_at(f, d0, nx, qx) * sy
                dy = f[P.gain_c + 1] * uy * table_at(f, d0 + nx, ny, qy) * sx
        amp = math.sqrt(10.0 ** (base / 10.0))  # √(C/N0) on the peak, N0 = 1
        sn = f[P.sigma_n]
        sr, si = amp * sig + sn * s[row + 2], sn * s[row + 3]
        xr, xi = amp * dx + sn * s[row + 4], sn * s[row + 5]
        yr, yi = amp * dy + sn * s[row + 6], sn * s[row + 7]
        den = sr * sr + si * si
        if den > 0.0:
            ex = (xr * sr + xi * si) / den / f[P.slope]
            ey = (yr * sr + yi * si) / den / f[P.slope + 1]
            tx, ty = f[P.theta3], f[P.theta3 + 1]
            valid = 1.0 if (abs(ex) <= tx and abs(ey) <= ty and raw >= f[P.lock]) else 0.0
            ex, ey = min(max(ex, -tx), tx), min(max(ey, -ty), ty)
    n = i[I.nlat]
    if n > 0:  # the delay line: read the entry written n samples ago, then write this one
        at = RING + ENTRY * np.int64(s[S.pos])
        if first:
            for j in range(n):
                e = RING + ENTRY * j
                s[e], s[e + 1], s[e + 2], s[e + 3] = raw, ex, ey, valid
        held = s[at], s[at + 1], s[at + 2], s[at + 3]
        s[at], s[at + 1], s[at + 2], s[at + 3] = raw, ex, ey, valid
        raw, ex, ey, valid = held
        s[S.pos] = (np.int64(s[S.pos]) + 1) % n
    a = f[P.lag_a]
    if a > 0.0:  # the level detector's lag (rf.Detector: y[k] = a·y[k−1] + (1 − a)·u[k−1])
        if first:
            s[S.lag] = raw
        y = s[S.lag]
        s[S.lag] = a * y + (1.0 - a) * raw
        raw = y
    o = i[I.out]
    bus[o], bus[o + 1], bus[o + 2], bus[o + 3] = raw, ex, ey, valid
    s[S.count] += 1.0


# --------------------------------------------------------------------------------------------- build
_RF_KEYS = {"antenna.diameter": "diameter_m", "antenna.width": "width_m",
            "antenna.height": "height_m", "antenna.taper_exponent": "taper_exponent",
            "antenna.edge_taper_db": "edge_taper_db", "antenna.frequency": "frequency_ghz",
            "antenna.extra_efficiency": "extra_efficiency"}


def make_antenna(cfg: BeaconConfig, where: str = "beacon") -> Dish | Panel:
    """The :class:`~workbench.models.rf.Dish` or :class:`~workbench.models.rf.Panel` of a
    section; a mistake is one :class:`WorkbenchError` naming the section's key."""
    try:
        ant = aperture_of(cfg)
    except ParameterError as exc:
        name, _, why = str(exc).partition(": ")
        key = _RF_KEYS.get(name)
        raise WorkbenchError(f"{where}.{key}: {why}" if key else f"{where}: {exc}") from None
    try:
        aperture_axes(ant)  # the half-power point of the main lobe (brentq over u in (0, 6])
    except ValueError:
        raise WorkbenchError(f"{where}.taper_exponent: the main lobe is too wide to find its "
                             f"half-power point (taper_exponent {ant.taper_exponent:g})") from None
    return ant


@lru_cache(maxsize=64)
def _pattern(ant: Dish | Panel):
    """What the step needs of an antenna's patterns: the sum table, the difference fields on its
    grid, the monopulse constants, the pattern's first axis constant and the difference
    normalisation. A pure function of the (frozen) antenna, kept: building them takes ~15 ms
    (Bessel series, root finding), and a sweep or a study over seeds builds the same antenna
    again and again."""
    table = pattern_table(ant)
    nx, ny = int(table[4]), int(table[5])
    du = table[3]
    diff = [difference_field_u(ant, np.arange(nx) * du)]
    if ny:
        diff.append(difference_field_u(ant, np.arange(ny) * du))
    for a in (table, *diff):
        a.flags.writeable = False
    return table, tuple(diff), monopulse_constants(ant), aperture_axes(ant)[0], \
        difference_normalisation(ant)


@SENSORS.register("beacon", BeaconConfig, SPEC, beacon_step,
                  "beacon receiver: C/N0 through pattern, blockage, outages, scintillation, "
                  "detector; monopulse errors")
def build_beacon(cfg: BeaconConfig, ctx) -> Model:
    """Slot ``sensors.<name>`` = (cn0_dbhz [dB-Hz], error_x, error_y [rad], valid)."""
    every = ctx.every(cfg.rate_hz)
    T = every * ctx.dt
    nlat = ctx.steps(cfg.latency_s, T)
    if cfg.noise_bandwidth_hz * T < 1.0:
        raise WorkbenchError(f"{ctx.where}.noise_bandwidth_hz: {cfg.noise_bandwidth_hz:g} Hz "
                             f"averages B·T = {cfg.noise_bandwidth_hz * T:g} < 1 independent "
                             f"samples per reading of {T:g} s (raise it or lower rate_hz)")
    ant = make_antenna(cfg, ctx.where)
    link = link_of(cfg, ant)
    size = "diameter_m" if cfg.antenna == "dish" else "width_m"
    try:
        table, diff, mono, axes, gain_c = _pattern(ant)
    except ParameterError:
        raise WorkbenchError(f"{ctx.where}.{size}: the aperture is too many wavelengths across "
                             f"for the pattern table (2e6 entries)") from None
    nx, ny = int(table[4]), int(table[5])
    sectors = pack_sectors([Sector.from_deg(b.az_min_deg, b.az_max_deg, b.el_min_deg,
                                            b.el_max_deg, b.loss_db) for b in cfg.blockage])
    outages = np.zeros((len(cfg.outages), 3))
    for j, out in enumerate(cfg.outages):  # in plant steps (exact integers, as a fault's window)
        first, end = round(out.start_s / ctx.dt), round((out.start_s + out.duration_s) / ctx.dt)
        if -(-first // every) * every >= end:
            raise WorkbenchError(f"{ctx.where}.outages.{j}.duration_s: {out.duration_s:g} s "
                                 f"from {out.start_s:g} s covers no beacon sample (one every "
                                 f"{T:g} s)")
        outages[j] = first, end, out.loss_db
    R_ap = aperture_rotation(ctx.plant.boresight)
    rotate = not np.allclose(R_ap, np.eye(3), rtol=0.0, atol=1e-15)
    if cfg.scintillation_db > 0:
        a_s = math.exp(-T / cfg.scintillation_time_s)
        q_s = cfg.scintillation_db * math.sqrt(1.0 - a_s * a_s)
    else:
        a_s, q_s = 0.0, 0.0
    monopulse = cfg.feed == "monopulse"
    width = WIDTH_MONOPULSE if monopulse else WIDTH_SINGLE
    start, stream = ctx.rng().spawn(2)
    tail = np.concatenate([table, *diff, sectors.ravel(), outages.ravel()])
    base = SPEC.params.size
    noise_at = RING + ENTRY * nlat

    def fill(first, rows, s):
        stream.standard_normal(out=rows)  # sequential: the chunking cannot matter

    return Model(
        params={"K": link.cn0_constant_db(), "bandwidth": cfg.noise_bandwidth_hz, "T": T,
                "floor": cfg.floor_dbhz, "lock": cfg.lock_threshold_dbhz,
                "scint_a": a_s, "scint_q": q_s,
                "lag_a": math.exp(-T / cfg.time_constant_s) if cfg.time_constant_s > 0 else 0.0,
                "R_ap": R_ap, "k": axes,
                "gain_c": [gain_c] * 2, "slope": mono["slope"],
                "theta3": mono["theta3"], "sigma_n": math.sqrt(1.0 / (2.0 * T))},
        params_tail=tail,
        state={"scint": cfg.scintillation_db * start.standard_normal()},  # stationary start
        state_tail=np.zeros(ENTRY * nlat),
        ints={"every": every, "noise": noise_at, "width": width, "nlat": nlat,
              "panel": int(cfg.antenna == "panel"), "rotate": int(rotate), "mono": int(monopulse),
              "tab": base, "ntab": table.size, "dtab": base + table.size,
              "nsect": len(cfg.blockage), "sect": base + table.size + nx + ny,
              "nout": len(cfg.outages), "outs": base + table.size + nx + ny + sectors.size},
        every=every, prepare=noise_prepare(ctx.name, every, noise_at, width, fill))
