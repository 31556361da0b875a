"""The antenna of a scenario, built: the packed axis parameters of the 3×SISO plant, the DH chain,
the boresight, the start pose — and the line of sight to the satellite from the site."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from workbench.models.kinematics import DHParams


@dataclass
class Plant:
    """The built antenna: packed axis parameters and everything kinematic."""

    params: np.ndarray  # (3, N_PARAMS), see workbench.models.plant.siso
    law: int
    dh: DHParams
    dh_array: np.ndarray  # packed for the compiled kinematics (workbench.models.kinematics_nb.pack_dh)
    boresight: np.ndarray
    coupling: bool
    q0: np.ndarray
    imbalance: np.ndarray  # (3, 4) bodies [m, c], workbench.models.plant.imbalance
    mount: np.ndarray  # (3,) the pedestal base from the vehicle's reference point [m]
    drive: np.ndarray  # (3, N_DRIVE), workbench.models.plant.drive; zeros without [antenna.drive]
    # (3, N_TRANS), workbench.models.plant.transmission; zeros without [antenna.transmission]
    transmission: np.ndarray | None = None
    # (3, N_LIMITS), workbench.models.plant.limits: the end stops; None without any
    limits: np.ndarray | None = None

    @property
    def has_imbalance(self) -> bool:
        return bool(np.any(self.imbalance[:, 0] > 0))

    @property
    def has_drive(self) -> bool:
        from workbench.models.plant.drive import D_KD

        return bool(np.any(self.drive[:, D_KD] > 0))

    @property
    def has_transmission(self) -> bool:
        from workbench.models.plant.transmission import T_ON

        return self.transmission is not None and bool(np.any(self.transmission[:, T_ON] > 0))

    @property
    def has_stops(self) -> bool:
        from workbench.models.plant.limits import L_STOP

        return self.limits is not None and bool(np.any(self.limits[:, L_STOP] > 0))

    @property
    def limits_table(self) -> np.ndarray:
        """The packed end-stop table (zeros without stops: what the loop gets)."""
        from workbench.models.plant.limits import N_LIMITS

        return self.limits if self.limits is not None else np.zeros((3, N_LIMITS))

    @property
    def transmission_table(self) -> np.ndarray:
        """The packed transmission table (zeros without one: what the loop gets)."""
        from workbench.models.plant.transmission import N_TRANS

        return self.transmission if self.transmission is not None else np.zeros((3, N_TRANS))


def build_plant(cfg) -> Plant:
    """Antenna section → plant parameters (SISO inertias derived from the mechanism)."""
    from workbench.models.kinematics import DHParams
    from workbench.models.kinematics_nb import pack_dh
    from workbench.models.plant.drive import (
        N_DRIVE,
        pack_drive,
        reflected_inertia,
        torque_capacity,
    )
    from workbench.models.plant.imbalance import pack_imbalance
    from workbench.models.plant.mechanism import paper_tab1, siso_inertias
    from workbench.models.plant.siso import pack_params

    a = cfg.antenna
    dt = 1.0 / cfg.rates.plant_hz
    J = np.asarray(a.inertia_kg_m2) if a.inertia_kg_m2 is not None else \
        siso_inertias(paper_tab1())
    tau_max = np.inf if a.torque_limit_nm is None else np.asarray(a.torque_limit_nm, dtype=float)
    drive = np.zeros((3, N_DRIVE))
    transmission = None
    if a.transmission is not None:
        from workbench.models.plant.transmission import pack_transmission

        # before J gains the rotor: the load (hub and modes) is J, the motor side comes on top
        transmission = pack_transmission(a.transmission, J, drive=a.drive)
        if a.drive is None:
            J = np.asarray(J, dtype=float) + np.asarray(a.transmission.motor_side_inertia_kg_m2)
    if a.drive is not None:
        # The plant's axis inertia gains the rotor's N²·J_m, and its torque limit is the lesser
        # of the demand's (torque_limit_nm) and the drive's η·N·K_t·I_max (what the controllers'
        # designs and anti-windup read from the packed parameters).
        _check_drive(a.drive, cfg.rates.plant_hz)
        drive = pack_drive(a.drive, J, dt)
        J = reflected_inertia(a.drive, J)
        tau_max = np.minimum(tau_max, torque_capacity(a.drive))
    params, law = pack_params(J, a.damping_nms, a.coulomb_nm, T_static=a.static_friction_nm,
                              width=a.friction_width_rad_s, tau_max=tau_max, law=a.friction)
    _check_step(params[0], law, dt, cfg.rates.plant_hz)
    _check_authority(params[0], a.inertia_kg_m2 is not None)
    if a.drive is not None:
        _check_back_emf(drive, params[0], dt, cfg.rates.plant_hz)
    if transmission is not None:
        _check_transmission(transmission, params[0], dt, cfg.rates.plant_hz)
    limits = None
    if a.limits is not None and any(lim is not None and lim.stop_deg is not None
                                    for lim in a.limits.axes()):
        from workbench.models.plant.limits import pack_limits

        limits = pack_limits(a.limits, params[0][:, 0])
        _check_stops(limits, params[0], dt, cfg.rates.plant_hz)
    dh = DHParams.paper(d1=a.d1_m)
    bs = np.asarray(a.boresight, dtype=float)
    return Plant(params[0], law, dh, pack_dh(dh), bs / np.linalg.norm(bs),
                 a.base_coupling, np.radians(a.initial_deg),
                 pack_imbalance(a.body_mass_kg, a.body_com_m),
                 np.asarray(a.mount_position_m, dtype=float), drive, transmission, limits)


LEAST_ACCELERATION_DEG_S2 = 5.0
"""Below this an axis's torque limit over its inertia is unlike any SOTM terminal: real ones
manage 100–300 °/s², and a ship's roll of 25° at 8 s alone asks for 15 °/s²."""


def _check_authority(params, given: bool) -> None:
    """Warn when an axis cannot accelerate like an antenna (torque limit over inertia below
    :data:`LEAST_ACCELERATION_DEG_S2`, or a torque limit at or below the Coulomb friction, so the
    axis cannot move at all): the run goes on, and its verdict will say it never pointed."""
    from workbench import AXES
    from workbench.errors import PlausibilityWarning
    from workbench.models.plant.siso import P_J, P_TC, P_TMAX

    for a, name in enumerate(AXES):
        J, tmax, tc = params[a, P_J], params[a, P_TMAX], params[a, P_TC]
        if not np.isfinite(tmax):
            continue
        alpha = math.degrees(tmax / J)
        if tmax <= tc:
            warnings.warn(PlausibilityWarning(
                f"antenna.torque_limit_nm: {tmax:g} N·m on {name} is not above its Coulomb "
                f"friction ({tc:g} N·m): the axis cannot move"), stacklevel=3)
        elif alpha < LEAST_ACCELERATION_DEG_S2:
            hint = " (g·m² typed as kg·m²?)" if given else ""
            warnings.warn(PlausibilityWarning(
                f"antenna.inertia_kg_m2: {J:g} kg·m² on {name} with a torque limit of {tmax:g} N·m "
                f"accelerates at most {alpha:.3g} °/s² — real terminals manage 100–300 °/s²; a "
                f"unit mistake{hint}"), stacklevel=3)
            break  # one line is enough to see it


def _check_drive(drive, plant_hz) -> None:
    """What the drive section cannot check alone: its current loop against the plant rate."""
    from workbench import AXES
    from workbench.errors import ParameterError

    for name, fc in zip(AXES, drive.current_bandwidth_hz, strict=True):
        if not fc < 0.5 * plant_hz:
            raise ParameterError(
                f"antenna.drive.current_bandwidth_hz: {fc:g} Hz ({name}) is not below half the "
                f"plant rate (rates.plant_hz = {plant_hz:g}): the plant step cannot resolve the "
                f"current loop; use a lower bandwidth or a higher plant rate")


BACK_EMF_STEP = 0.5
"""The largest ``dt·λ_emf`` the back-EMF's discretisation is trusted at (see
:func:`_check_back_emf`)."""


def _check_back_emf(drive, params, dt, plant_hz) -> None:
    """Warn when the back-EMF's damping is too fast for the plant step.

    Voltage-limited, the current follows ``(V − E)/R`` within ``L/R`` and the back-EMF damps the
    axis at ``λ = η·N²·K_t·K_e/(R·(J + N²·J_m))``; the loop takes ``E`` at the step's midpoint
    extrapolated from the last two rates (second order, stable for ``dt·λ < 1``)."""
    from workbench import AXES
    from workbench.errors import StabilityWarning
    from workbench.models.plant.drive import D_KD, D_KEN, D_R
    from workbench.models.plant.siso import P_J

    lam = drive[:, D_KD] * drive[:, D_KEN] / (drive[:, D_R] * params[:, P_J])
    worst = int(np.argmax(lam))
    if dt * lam[worst] > BACK_EMF_STEP:
        warnings.warn(StabilityWarning(
            f"rates.plant_hz = {plant_hz:g}: the back-EMF damps the {AXES[worst]} axis at "
            f"{lam[worst]:.4g} 1/s (η·N²·K_t²/(R·J)), more than {BACK_EMF_STEP:g}/dt; use "
            f"plant_hz >= {math.ceil(lam[worst] / BACK_EMF_STEP):d}"), stacklevel=3)


def _check_transmission(table, params, dt, plant_hz) -> None:
    """Warn (before the run) when the plant step is outside RK4's stability region on a
    transmission's eigenvalues (the chain in contact, hub viscous damping included)."""
    from workbench import AXES
    from workbench.errors import StabilityWarning
    from workbench.models.plant.siso import P_B
    from workbench.models.plant.transmission import linear_system

    for a in range(3):
        A, _ = linear_system(table, a, params[a, P_B])
        z = np.linalg.eigvals(A) * dt
        z = z[np.abs(z) > 1e-6]  # the rigid-body modes (a double zero, split by round-off)
        if z.size and np.max(_rk4_amplification(z)) > 1.0:
            fastest = float(np.max(np.abs(z)) / dt)
            warnings.warn(StabilityWarning(
                f"rates.plant_hz = {plant_hz:g}: the step {dt:g} s is outside RK4's stability "
                f"region on the {AXES[a]} transmission (its fastest eigenvalue {fastest:.4g} "
                f"1/s, {fastest / (2 * math.pi):.4g} Hz); use plant_hz >= "
                f"{math.ceil(fastest / 2.5):d} or a softer antenna.transmission"), stacklevel=3)
            return


def _rk4_amplification(z) -> np.ndarray:
    """|R(z)| of one classical RK4 step for the eigenvalues ``z = λ·dt`` (> 1: the step grows)."""
    return np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)


def _check_stops(table, params, dt, plant_hz) -> None:
    """Warn (before the run) when the plant step is outside RK4's stability region on an axis
    in contact with its end stop (``J·q̈ + (b + c)·q̇ + k·q = 0``)."""
    from workbench import AXES
    from workbench.errors import StabilityWarning
    from workbench.models.plant.limits import L_C, L_K, L_STOP
    from workbench.models.plant.siso import P_B, P_J

    for a in range(3):
        if table[a, L_STOP] == 0.0:
            continue
        z = np.roots([params[a, P_J], params[a, P_B] + table[a, L_C], table[a, L_K]]) * dt
        if np.max(_rk4_amplification(z)) > 1.0:
            fastest = float(np.max(np.abs(z)) / dt)
            warnings.warn(StabilityWarning(
                f"rates.plant_hz = {plant_hz:g}: the step {dt:g} s is outside RK4's stability "
                f"region on the {AXES[a]} end stop (its eigenvalue {fastest:.4g} 1/s in "
                f"contact); use plant_hz >= {math.ceil(fastest / 2.5):d} or a softer "
                f"antenna.limits.{AXES[a]}.stop_stiffness_nm_rad"), stacklevel=3)
            return


def _check_step(params, law, dt, plant_hz) -> None:
    """Warn (before the run) when the plant step exceeds RK4's stability bound on an axis."""
    from workbench import AXES
    from workbench.errors import StabilityWarning
    from workbench.models.plant.friction import LAWS
    from workbench.models.plant.siso import stable_step, stiffness

    bound = stable_step(params, law)
    worst = int(np.argmin(bound))
    if dt > bound[worst]:
        lam = stiffness(params, law)[worst]
        name = {code: n for n, code in LAWS.items()}[law]
        warnings.warn(StabilityWarning(
            f"rates.plant_hz = {plant_hz:g}: the step {dt:g} s exceeds the RK4 stability bound "
            f"{bound[worst]:.3g} s of the {AXES[worst]} axis (stiffness (b + friction slope)/J = "
            f"{lam:.4g} 1/s with antenna.friction = {name!r}); use plant_hz >= "
            f"{math.ceil(1.0 / bound[worst]):d} or a wider friction_width_rad_s"), stacklevel=3)


def line_of_sight(cfg) -> np.ndarray:
    """Unit vector from the site to the satellite, world (ENU) frame."""
    from workbench.models import kinematics as kin

    return kin.line_of_sight_world(np.radians(cfg.site.latitude_deg),
                                   np.radians(cfg.site.longitude_deg), cfg.site.altitude_m,
                                   np.radians(cfg.satellite.longitude_deg))
