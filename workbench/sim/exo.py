"""The loop's exogenous inputs: what drives each plant step from outside the terminal.

One row per plant step ``k0 + i`` (:func:`fill`), the columns at the offsets below: the vehicle
motion (attitude, body rate and acceleration, linear acceleration and velocity), the scenario's
open-loop torque, the base's angular acceleration *averaged over the step*,
``(ω(t_k+1) − ω(t_k))/dt``, which keeps the base coupling second-order accurate (``α(t_k)`` would
lag half a step and bias the axis drift by O(dt)), and the true line of sight.

The line of sight (:class:`Geometry`) is the unit vector from the vehicle's *current* position to
the satellite, in the local ENU there — the frame the vehicle's attitude refers to — with the slant
range. The satellite moves on its inclined orbit and in its station-keeping box
(:mod:`workbench.models.satellite`), the site moves along the vehicle's track (the profile's
east/north displacement on a rhumb line from ``[site]``, its vertical as altitude). Both change
slowly (an inclined orbit turns the line of sight at ~i·ω_E ≈ 10⁻⁴ °/s, a vehicle at 15 m/s moves
it 2·10⁻⁵ °/s): the exact geometry is computed at knots every :data:`KNOT_S` of run time (whole
multiples, so any chunking gives the same bits) and interpolated linearly in between, which leaves
an error of order ⅛·|l̈|·KNOT_S²: 1.5·10⁻¹¹ rad for a ship at 15 m/s and a 3° inclined orbit
with a ±0.05° box (tests/test_geometry.py).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: the one cache mechanism)
from workbench.models.satellite import (
    GeoSatellite,
    line_of_sight_nb,
    pack_satellite,
    site_after_displacement_nb,
)
from workbench.models.vehicle import (
    ROW_ACCEL,
    ROW_ALPHA,
    ROW_MEAN_ALPHA,
    ROW_OMEGA,
    ROW_RPY,
    ROW_TRIG,
    ROW_VELOCITY,
    ROW_WIDTH,
)

RPY, OMEGA, ALPHA, ACCEL, MEAN_ALPHA, VELOCITY, TRIG = (
    ROW_RPY, ROW_OMEGA, ROW_ALPHA, ROW_ACCEL, ROW_MEAN_ALPHA, ROW_VELOCITY, ROW_TRIG)
TORQUE, LOS, RANGE, EXT_TORQUE = ROW_WIDTH, ROW_WIDTH + 3, ROW_WIDTH + 6, ROW_WIDTH + 7
"""Column offsets (3 each, the trigonometry 6, the range 1): the vehicle's rows
(:meth:`~workbench.models.vehicle.VehicleMotion.rows`: roll/pitch/yaw [rad], body rate [rad/s]
and acceleration [rad/s²] (vehicle axes), linear acceleration (world, without gravity) [m/s²],
mean body acceleration over the step [rad/s²], linear velocity (world) [m/s], ``sin, cos`` of
roll, pitch, yaw), then the open-loop torque [N·m], the true line of sight (unit, local ENU at
the vehicle) and the slant range [m]; the external disturbance torque on the axes (the wind's,
:mod:`workbench.models.plant.disturbances`; zero unless the runner writes it) [N·m]."""
WIDTH = ROW_WIDTH + 10
KNOT_S = 1.0
"""Period of the exact line-of-sight computations [s] (interpolated in between)."""


@nb.njit(cache=True)
def _geometry(p, lat0, lon0, alt0, t, pos, out):
    """Line of sight (3) and range (1) into ``out[j]`` at the knot times ``t[j]``, the site at
    ``pos[j]`` (east, north, up from ``[site]``)."""
    los = np.empty(3)
    for j in range(t.size):
        lat, lon = site_after_displacement_nb(lat0, lon0, pos[j, 0], pos[j, 1])
        out[j, 3] = line_of_sight_nb(p, t[j], lat, lon, alt0 + pos[j, 2], los)
        out[j, 0], out[j, 1], out[j, 2] = los[0], los[1], los[2]


@nb.njit(cache=True)
def _interpolate(knots, j0, knot_s, k0, dt, out):
    """Line of sight (renormalised) and range of each row, linear between the knots
    (``knots[m]`` at ``(j0 + m)·knot_s``)."""
    for i in range(out.shape[0]):
        t = (k0 + i) * dt
        x = t / knot_s - j0
        m = min(int(math.floor(x)), knots.shape[0] - 2)
        w = x - m
        a, b = knots[m], knots[m + 1]
        l0 = a[0] + w * (b[0] - a[0])
        l1 = a[1] + w * (b[1] - a[1])
        l2 = a[2] + w * (b[2] - a[2])
        r = math.sqrt(l0 * l0 + l1 * l1 + l2 * l2)
        out[i, LOS], out[i, LOS + 1], out[i, LOS + 2] = l0 / r, l1 / r, l2 / r
        out[i, RANGE] = a[3] + w * (b[3] - a[3])


class Geometry:
    """The true line of sight from the moving vehicle to the moving satellite (see the module
    doc). ``rng`` draws the phases of the station-keeping box."""

    def __init__(self, cfg, motion, rng: np.random.Generator):
        sat = cfg.satellite
        self.satellite = GeoSatellite.from_deg(
            sat.longitude_deg, sat.inclination_deg, sat.raan_deg, sat.epoch_s, sat.box_ew_deg,
            sat.box_ns_deg, box_phases_deg=tuple(rng.uniform(0.0, 360.0, 3)))
        self.p = pack_satellite(self.satellite)
        self.site = (math.radians(cfg.site.latitude_deg), math.radians(cfg.site.longitude_deg),
                     float(cfg.site.altitude_m))
        self.motion = motion

    def at(self, t) -> np.ndarray:
        """``(n, 4)``: the exact line of sight and range at the times ``t`` (1-D)."""
        t = np.ascontiguousarray(t, dtype=float)
        pos = self.motion.evaluate(t)[3]
        out = np.empty((t.size, 4))
        _geometry(self.p, *self.site, t, pos, out)
        return out

    def fill(self, k0: int, dt: float, out: np.ndarray) -> None:
        """The line-of-sight and range columns of the rows ``out`` (plant steps from ``k0``)."""
        n = out.shape[0]
        j0 = math.floor(k0 * dt / KNOT_S)
        j1 = math.floor((k0 + n - 1) * dt / KNOT_S) + 1
        knots = self.at(np.arange(j0, j1 + 1) * KNOT_S)
        _interpolate(knots, j0, KNOT_S, k0, dt, out)


def fill(motion, geometry: Geometry, k0: int, n: int, dt: float, torque,
         out: np.ndarray | None = None) -> np.ndarray:
    """The ``(n, WIDTH)`` rows of plant steps ``k0 … k0 + n − 1``: ``motion`` (a
    :class:`~workbench.models.vehicle.VehicleMotion`) sampled at their times (its
    :meth:`~workbench.models.vehicle.VehicleMotion.rows`), the ``geometry``'s line of sight;
    ``torque(t)`` the open-loop torque (n, 3) at the steps' times. ``out``: a buffer of at least
    ``n`` rows to fill (reused chunk after chunk: no fresh pages to fault in), else a new one."""
    out = np.empty((n, WIDTH)) if out is None else out[:n]
    motion.rows(k0, n, dt, out)
    out[:, TORQUE:TORQUE + 3] = torque((k0 + np.arange(n)) * dt)
    out[:, EXT_TORQUE:EXT_TORQUE + 3] = 0.0
    geometry.fill(k0, dt, out)
    return out
