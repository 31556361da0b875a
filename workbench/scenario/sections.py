"""The fixed sections of a scenario file, and where its component sections are.

The fixed sections (``[antenna]``, ``[site]``, ``[rates]`` …) are declared here; the vehicle's
next to its model (:mod:`workbench.models.vehicle`), the components' next to their code (found
through the registries of :mod:`workbench.components.registry`). :func:`component_registry` says
which registry a section path belongs to: the one rule for ``[controller]``, ``[sensors.<name>]``
and the like, used by the overrides and by the error messages.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from workbench import AXES
from workbench.components.registry import CONTROLLERS, ESTIMATORS, MONITORS, SENSORS, TRACKERS
from workbench.components.schema import NonNegative, Positive, Section

PerAxis = tuple[float, float, float]
"""Three values: azimuth, cross-level, elevation."""


PositiveAxes = tuple[Positive, Positive, Positive]
Efficiency = Annotated[float, Field(gt=0, le=1)]
Count = Annotated[int, Field(ge=1, le=10_000)]
Ripple = Annotated[float, Field(ge=0, lt=1)]


class Drive(Section):
    """The drive of each axis (:mod:`workbench.models.plant.drive`): a BLDC motor with a closed
    current loop, through a gear or belt of ratio ``gear_ratio``. Present, it sits between the
    controller's torque command (now a load-side torque demand) and the axis; absent, the axis
    is driven by an ideal torque source. Per axis (azimuth, cross-level, elevation); the motor is
    its equivalent DC motor (terminal — line-to-line — resistance and inductance, back-EMF
    constant equal to ``torque_constant_nm_a`` in SI units)."""

    gear_ratio: PositiveAxes  # motor turns per axis turn (belt, gear)
    gear_efficiency: tuple[Efficiency, Efficiency, Efficiency] = (1.0, 1.0, 1.0)
    motor_inertia_kg_m2: tuple[NonNegative, NonNegative, NonNegative]  # rotor (+ motor pulley)
    torque_constant_nm_a: PositiveAxes  # K_t; the back-EMF constant K_e = K_t [V·s/rad]
    resistance_ohm: PositiveAxes  # terminal (line-to-line)
    inductance_h: PositiveAxes  # terminal (line-to-line)
    bus_voltage_v: PositiveAxes
    current_limit_a: PositiveAxes  # the drive's peak current
    current_bandwidth_hz: PositiveAxes  # the closed current loop (first-order lag)
    pole_pairs: tuple[Count, Count, Count] = (4, 4, 4)  # for the ripple (6 per electrical rev)
    torque_ripple_fraction: tuple[Ripple, Ripple, Ripple] = (0.0, 0.0, 0.0)  # of K_t·i
    cogging_nm: tuple[NonNegative, NonNegative, NonNegative] = (0.0, 0.0, 0.0)  # motor shaft
    cogging_periods_per_rev: tuple[Count, Count, Count] = (24, 24, 24)  # LCM(slots, poles)

    @model_validator(mode="after")
    def _consistent(self):
        for a, (v, r, i) in enumerate(zip(self.bus_voltage_v, self.resistance_ohm,
                                          self.current_limit_a, strict=True)):
            if not v > r * i:
                raise ValueError(f"bus_voltage_v: {v:g} V ({AXES[a]}) cannot drive the current "
                                 f"limit through the winding at rest (resistance_ohm × "
                                 f"current_limit_a = {r * i:g} V)")
        return self


UnitFraction = Annotated[float, Field(ge=0, lt=1)]


class Mode(Section):
    """A structural mode of each axis (pedestal, reflector): a share of the load inertia on a
    spring-damper to the hub, with its frequency and damping ratio with the hub held."""

    name: str = ""  # what it is (pedestal, reflector): for the reader and the log
    frequency_hz: PositiveAxes
    damping_ratio: tuple[NonNegative, NonNegative, NonNegative] = (0.02, 0.02, 0.02)
    inertia_fraction: tuple[UnitFraction, UnitFraction, UnitFraction]  # of J; 0: none there


class Transmission(Section):
    """The transmission of each axis (:mod:`workbench.models.plant.transmission`): a compliant
    belt or gear with damping and backlash between the motor side and the load, and up to two
    structural modes. Absent, each axis is one rigid body. Stiffness, damping and inertias are
    referred to the load side."""

    stiffness_nm_rad: PositiveAxes
    damping_nms_rad: tuple[NonNegative, NonNegative, NonNegative] = (0.0, 0.0, 0.0)
    backlash_deg: tuple[NonNegative, NonNegative, NonNegative] = (0.0, 0.0, 0.0)  # total play
    # the motor side referred to the load; with [antenna.drive] it is the rotor's N²·J_m
    motor_side_inertia_kg_m2: PositiveAxes | None = None
    modes: Annotated[list[Mode], Field(max_length=2)] = []

    @model_validator(mode="after")
    def _consistent(self):
        for a in range(3):
            total = sum(m.inertia_fraction[a] for m in self.modes)
            if not total < 1.0:
                raise ValueError(f"modes: the inertia_fraction of {AXES[a]} adds up to "
                                 f"{total:g}; the hub needs a share (the sum must be < 1)")
        if any(b >= 90.0 for b in self.backlash_deg):
            raise ValueError("backlash_deg: a play of 90 degrees or more (degrees, total "
                             "flank-to-flank width, not radians?)")
        return self


StopStiffness = Annotated[float, Field(gt=0, le=1e7)]


class AxisLimits(Section):
    """The limits of one axis (:mod:`workbench.models.plant.limits`, docs/limits.md); every key
    is optional. End stops act in the plant (a stiff spring-damper that pushes and never pulls,
    its contacts located inside the step); the rate and acceleration limits shape the tracker's
    reference (the commanded trajectory) and bound the cascade's rate reference."""

    # the mechanical end stops [lower, upper] (load side); none: the axis turns freely
    stop_deg: tuple[float, float] | None = None
    stop_stiffness_nm_rad: StopStiffness = 5000.0  # the bumper's stiffness k [N·m/rad]
    # ζ of the bumper on the axis inertia J: c = 2·ζ·√(k·J); 0: an elastic bounce
    stop_damping_ratio: Annotated[float, Field(ge=0, le=10)] = 0.5
    soft_margin_deg: NonNegative = 1.0  # the tracker keeps its reference this far inside the stops
    rate_limit_deg_s: Positive | None = None  # the commanded rate's bound (real: 60–120 °/s)
    # the commanded acceleration's bound [°/s²] (real terminals: 100–300 °/s²)
    accel_limit_deg_s2: Positive | None = None

    @model_validator(mode="after")
    def _stops(self):
        if self.stop_deg is not None:
            lo, hi = self.stop_deg
            if not hi - lo > 2.0 * self.soft_margin_deg:
                raise ValueError(f"stop_deg: the upper stop ({hi:g}) must lie more than twice "
                                 f"soft_margin_deg ({self.soft_margin_deg:g}) above the lower "
                                 f"({lo:g})")
            if hi - lo >= 720.0:
                raise ValueError(f"stop_deg: [{lo:g}, {hi:g}] spans two turns or more (degrees?)")
        return self


class AzimuthLimits(AxisLimits):
    """The azimuth's limits: those of every axis, and the cable wrap."""

    # the cable wrap: azimuth may turn this far either side of cable_wrap_centre_deg [°]
    # (> 180: every direction reachable); past it the tracker unwinds (the long way round)
    cable_wrap_deg: Annotated[float, Field(gt=180, le=720)] | None = None
    cable_wrap_centre_deg: Annotated[float, Field(ge=-360, le=360)] = 0.0  # the wrap's centre


class Limits(Section):
    """Joint limits per axis ([antenna.limits.azimuth], ``.cross_level``, ``.elevation``): end
    stops, rate and acceleration limits, the azimuth's cable wrap (docs/limits.md). An axis
    without its table has none."""

    azimuth: AzimuthLimits | None = None  # its stops, rate, acceleration and cable wrap
    cross_level: AxisLimits | None = None  # typically stops at ±30°
    elevation: AxisLimits | None = None  # typically stops at 5°..90°

    def axes(self) -> tuple:
        """The three axes' tables (``None`` where absent)."""
        return (self.azimuth, self.cross_level, self.elevation)


class Antenna(Section):
    """The 3-axis antenna: axis dynamics (paper eq. 2), friction law, limits and kinematics.

    ``mechanism = "paper_tab1"`` derives the SISO inertias from the rigid bodies of the paper's
    Tab. 1; ``inertia_kg_m2`` given explicitly overrides them (e.g. a measured antenna).
    """

    mechanism: Literal["paper_tab1"] = "paper_tab1"
    inertia_kg_m2: tuple[Positive, Positive, Positive] | None = None
    damping_nms: tuple[NonNegative, NonNegative, NonNegative] = (0.2, 0.2, 0.2)
    coulomb_nm: tuple[NonNegative, NonNegative, NonNegative] = (10.0, 10.0, 10.0)
    static_friction_nm: tuple[NonNegative, NonNegative, NonNegative] | None = None
    friction: Literal["stick-slip", "sign", "tanh", "stribeck"] = "stick-slip"
    friction_width_rad_s: Positive = 1e-3
    torque_limit_nm: tuple[Positive, Positive, Positive] | None = None  # None: unlimited
    base_coupling: bool = True
    d1_m: float = 0.4
    boresight: tuple[float, float, float] = (0.0, 0.0, 1.0)
    initial_deg: PerAxis = (0.0, 0.0, 0.0)
    start_on_target: bool = False  # start pointed at the satellite (inverse kinematics at t=0)
    keyhole_elevation_deg: Annotated[float, Field(gt=45, le=90)] = 80.0
    max_rate_deg_s: Positive = 3600.0  # an axis faster than this has diverged: the run stops
    # Mass imbalance (workbench.models.plant.imbalance): each moving body (azimuth, cross-level,
    # elevation assembly) as a mass at its centre of mass, in its own frame (the one turning with
    # its joint); gravity and the base's accelerations at the mount load the axes with it.
    body_mass_kg: tuple[NonNegative, NonNegative, NonNegative] = (0.0, 0.0, 0.0)  # 0: balanced
    body_com_m: tuple[PerAxis, PerAxis, PerAxis] = ((0.0, 0.0, 0.0),) * 3
    mount_position_m: PerAxis = (0.0, 0.0, 0.0)  # pedestal base from the vehicle's reference
    # The drive ([antenna.drive], workbench.models.plant.drive): a BLDC motor with its current
    # loop through a gear; absent, an ideal torque source. With it inertia_kg_m2 is the load
    # (the plant adds N²·J_m of the rotor) and torque_limit_nm the demand's limit (the plant's
    # is the lesser of it and the drive's η·N·K_t·I_max).
    drive: Drive | None = None
    # The transmission ([antenna.transmission], workbench.models.plant.transmission): belt or
    # gear compliance with backlash, structural modes; absent, each axis is rigid. With it
    # inertia_kg_m2 is the load (hub and modes), the motor side comes on top.
    transmission: Transmission | None = None
    # Limits ([antenna.limits.<axis>], workbench.models.plant.limits): end stops, rate and
    # acceleration limits, the azimuth's cable wrap; absent, none (the paper's free axes)
    limits: Limits | None = None

    @model_validator(mode="after")
    def _friction_levels(self):
        if self.static_friction_nm is not None and any(
                s < c for s, c in zip(self.static_friction_nm, self.coulomb_nm, strict=True)):
            raise ValueError("static_friction_nm must be >= coulomb_nm on every axis")
        if self.friction == "stribeck" and self.static_friction_nm is None:
            raise ValueError("friction 'stribeck' needs static_friction_nm")
        if not np.linalg.norm(self.boresight) > 0:
            raise ValueError("boresight must be a non-zero vector")
        from workbench.models.kinematics import SINGULAR_BORESIGHT_DEG, DHParams, elevation_axis

        axis = elevation_axis(DHParams.paper(d1=self.d1_m))
        b = np.asarray(self.boresight, dtype=float) / np.linalg.norm(self.boresight)
        off = float(np.degrees(np.arccos(min(1.0, abs(float(b @ axis))))))
        if off < SINGULAR_BORESIGHT_DEG:
            raise ValueError(f"boresight {list(self.boresight)} lies along the elevation axis "
                             f"{np.round(axis, 6).tolist()} ({off:.2g}° from it, dish frame): the "
                             f"elevation joint cannot raise the beam (a singular mount); the "
                             f"boresight is perpendicular to that axis, as the default [0, 0, 1]")
        if self.transmission is not None:
            given = self.transmission.motor_side_inertia_kg_m2 is not None
            if self.drive is not None and given:
                raise ValueError("transmission.motor_side_inertia_kg_m2: with [antenna.drive] the "
                                 "motor side is the drive's rotor (N²·motor_inertia_kg_m2); "
                                 "leave this key out")
            if self.drive is None and not given:
                raise ValueError("transmission.motor_side_inertia_kg_m2: required without "
                                 "[antenna.drive] (the motor side's inertia referred to the load)")
            if self.drive is not None and not all(j > 0 for j in self.drive.motor_inertia_kg_m2):
                raise ValueError("transmission: the motor side needs an inertia: "
                                 "drive.motor_inertia_kg_m2 must be > 0 on every axis")
        if self.limits is not None:
            for a, lim in enumerate(self.limits.axes()):
                if lim is None or lim.stop_deg is None:
                    continue
                if self.transmission is not None:
                    raise ValueError(f"limits.{AXES[a]}.stop_deg: end stops with "
                                     f"[antenna.transmission] are not modelled (the stops act on "
                                     f"the rigid axis)")
                lo, hi = lim.stop_deg
                if not lo <= self.initial_deg[a] <= hi and not self.start_on_target:
                    raise ValueError(f"limits.{AXES[a]}.stop_deg: the start pose initial_deg "
                                     f"({self.initial_deg[a]:g}) is outside the stops "
                                     f"[{lo:g}, {hi:g}]")
        if not np.all(np.abs(self.body_com_m) <= 5.0):
            raise ValueError("body_com_m: a centre of mass more than 5 m from its joint "
                             "(metres, not millimetres?)")
        return self


class Wind(Section):
    """Wind load on an exposed reflector (:mod:`workbench.models.plant.disturbances`,
    docs/disturbances.md): the wind speed ``U + u(t)`` at the reflector, ``u`` Gaussian with the
    von Kármán longitudinal spectrum (von Kármán 1948, in the form of IEC 61400-1 Annex B and
    ESDU 85020), and on each axis the aerodynamic moment ``½·ρ·A·D·C·(U + u)·|U + u|``,
    ``A = π·D²/4``. The dish's angle to the wind is taken fixed (C per axis constant)."""

    mean_speed_m_s: NonNegative  # U, the mean wind speed at the reflector
    turbulence_intensity: Annotated[float, Field(ge=0, le=0.5)] = 0.15  # σ_u/U
    length_scale_m: Positive = 50.0  # L_u, the gusts' integral length scale
    reflector_diameter_m: Positive  # D (its frontal area A = π·D²/4)
    # C per axis (azimuth, cross-level, elevation): the moment coefficient referred to ½·ρ·U²·A·D
    moment_coefficient: tuple[float, float, float]
    air_density_kg_m3: Positive = 1.225  # ρ (ISA sea level)


Psd = Annotated[float, Field(gt=0)]


class Vibration(Section):
    """Random vibration of the base (:mod:`workbench.models.plant.disturbances`): a Gaussian
    linear acceleration along ``direction`` (vehicle axes) with a PSD profile, added to the
    vehicle's acceleration (the mass imbalance and the accelerometers feel it). The profile is a
    preset of a standard, or breakpoints log-log interpolated (as the standards draw them);
    realised up to the plant's Nyquist frequency."""

    # "mil-std-810f-truck-vertical": MIL-STD-810F Method 514.5 Annex C, Fig. 514.5C-1 (U.S.
    # highway truck, vertical, 1.04 g rms); "custom": frequency_hz and psd_g2_hz
    profile: Literal["custom", "mil-std-810f-truck-vertical"] = "custom"
    frequency_hz: list[Positive] | None = None  # the breakpoints, increasing
    psd_g2_hz: list[Psd] | None = None  # the PSD at each breakpoint [g²/Hz]
    direction: PerAxis = (0.0, 0.0, 1.0)  # in vehicle axes (normalised): z is up
    scale: Positive = 1.0  # multiplies the PSD (a level in dB is 10·log10 of it)

    @model_validator(mode="after")
    def _profile(self):
        given = self.frequency_hz is not None or self.psd_g2_hz is not None
        if self.profile == "custom":
            if self.frequency_hz is None or self.psd_g2_hz is None:
                raise ValueError("frequency_hz and psd_g2_hz: a custom profile needs both")
            if len(self.frequency_hz) != len(self.psd_g2_hz) or len(self.frequency_hz) < 2:
                raise ValueError(f"psd_g2_hz: {len(self.psd_g2_hz)} values for "
                                 f"{len(self.frequency_hz)} breakpoints (two or more, as many)")
            f = self.frequency_hz
            if any(f[j + 1] <= f[j] for j in range(len(f) - 1)):
                raise ValueError("frequency_hz: the breakpoints must increase")
        elif given:
            raise ValueError(f"frequency_hz: profile {self.profile!r} is a preset; give "
                             f"breakpoints with profile = \"custom\"")
        if not np.linalg.norm(self.direction) > 0:
            raise ValueError("direction must be a non-zero vector")
        return self


class Disturbances(Section):
    """Disturbances from outside the terminal (docs/disturbances.md): wind on the reflector,
    random vibration of the base. Each is optional; the mass imbalance is [antenna]'s
    (body_mass_kg, body_com_m)."""

    wind: Wind | None = None  # an aerodynamic torque per axis, added to the axes' torque
    vibration: Vibration | None = None  # a base acceleration (the imbalance turns it into torque)


class Site(Section):
    """Where the vehicle is (geodetic, WGS-84)."""

    latitude_deg: Annotated[float, Field(ge=-90, le=90)] = 0.0
    longitude_deg: Annotated[float, Field(ge=-180, le=360)] = 0.0
    altitude_m: float = 0.0


class Satellite(Section):
    """The geostationary satellite tracked: its slot, and how it moves about it
    (:mod:`workbench.models.satellite`). The terminal knows the slot (``longitude_deg``) and, with
    ``[tracking] ephemeris = true``, the inclined orbit; never the station-keeping box."""

    longitude_deg: Annotated[float, Field(ge=-180, le=360)] = 0.0
    inclination_deg: Annotated[float, Field(ge=0, le=15)] = 0.0  # daily figure of eight
    raan_deg: float = 0.0  # right ascension of the ascending node (with the epoch: its phase)
    epoch_s: float = 0.0  # run time of the epoch the node is referred to
    box_ew_deg: NonNegative = 0.0  # station-keeping excursions (amplitudes, phases from the seed)
    box_ns_deg: NonNegative = 0.0


class Rates(Section):
    """The time base: the plant step; every other rate is a whole fraction of it."""

    plant_hz: Annotated[float, Field(gt=0, le=1e6)] = 1000.0


class Input(Section):
    """Open-loop torque added to the controller output (alone, it drives the plant).

    ``harmonic``: ``amplitude_nm·sin(2π·frequency_hz·t + phase)``; ``step``: ``amplitude_nm`` from
    ``start_s``; ``chirp``: linear sweep ``frequency_hz`` → ``end_frequency_hz`` over the run;
    ``recorded``: CSV ``t,tau_azimuth,tau_cross_level,tau_elevation`` (s, N·m), held between samples.
    """

    kind: Literal["none", "harmonic", "step", "chirp", "recorded"] = "none"
    amplitude_nm: PerAxis = (0.0, 0.0, 0.0)
    frequency_hz: NonNegative = 0.0
    end_frequency_hz: NonNegative = 0.0
    phase_deg: PerAxis = (0.0, 0.0, 0.0)
    start_s: NonNegative = 0.0
    file: str | None = None

    @model_validator(mode="after")
    def _needs_file(self):
        if self.kind == "recorded" and not self.file:
            raise ValueError("kind 'recorded' needs file")
        return self


class Log(Section):
    """What is written to the MCAP log (``workbench run --no-log`` skips it)."""

    rate_hz: Positive | None = None  # signals; default: the plant rate up to 1 kHz, else 1 kHz
    frames_rate_hz: Positive = 100.0  # the 3D frame tree (/tf) for viewers; at most rate_hz


class Scoring(Section):
    """How the KPIs split a run: acquisition ends once the error has stayed within
    ``acquisition_deg`` for ``acquisition_hold_s``; tracking-phase KPIs start there."""

    acquisition_deg: Positive = 0.2
    acquisition_hold_s: Positive = 1.0


class Requirements(Section):
    """KPI limits that ``workbench check`` enforces (a missing key is not checked)."""

    pointing_error_rms_deg: Positive | None = None
    pointing_error_p95_deg: Positive | None = None
    pointing_error_max_deg: Positive | None = None
    time_within_0_2deg_fraction: Annotated[float, Field(ge=0, le=1)] | None = None
    tx_fraction: Annotated[float, Field(ge=0, le=1)] | None = None  # the least availability
    cfr25222_pass: bool | None = None  # true: 47 CFR 25.222 must hold (judged on the truth)

    @field_validator("cfr25222_pass")
    @classmethod
    def _only_true(cls, value):
        if value is False:
            raise ValueError("cfr25222_pass: only true is a requirement (leave it out otherwise)")
        return value


def component_registry(path):
    """The registry whose component section ``path`` points into, if any."""
    if not path:
        return None
    if path[0] in ("sensors", "estimators"):
        return (SENSORS if path[0] == "sensors" else ESTIMATORS) if len(path) >= 2 else None
    return SECTIONS.get(path[0])


SECTIONS = {"estimator": ESTIMATORS, "tracking": TRACKERS, "controller": CONTROLLERS,
            "compliance": MONITORS}
"""The single component sections of a scenario and their registries."""
