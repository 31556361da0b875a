"""The signal bus: one float64 vector that every compiled stage reads and writes.

The loop block at the front (:data:`LOOP`) is the loop's own: the clock, the true state the loop
writes every plant step (joint angles and rates, the applied torque, the vehicle motion, the chain
at the true angles, and on log ticks the true boresight and pointing error) and the two command
signals the loop carries between stages — the joint reference ``q_ref`` (driven by the tracker)
and the torque command ``tau_cmd`` (driven by the controller, read by the plant). After it, every
component instance gets the slots its :class:`~workbench.components.contract.Output` declarations
ask for, named after the instance (``sensors.gyro``, ``estimator``, ``controller``), allocated by
:class:`BusLayout` in stage order. A log tick copies the whole bus into a record row, so every
signal a component declares is logged without the runner knowing it.

Only sensors read the truth (they are what measures it): the wiring refuses an input of any other
component on a truth signal unless that component says why (an "ideal sensor" study mode,
labelled in the config and the log).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from workbench import AXES
from workbench.components.contract import FLAG, STEP_FUNCTION, STEP_SIGNATURE, Fields, column_units  # noqa: F401

LOOP = Fields(time=1, q=3, qd=3, tau=3, tau_cmd=3, vehicle_rpy=3, vehicle_omega=3,
              vehicle_alpha=3, q_ref=3, vehicle_accel=3, boresight=3, pointing_error=1,
              r_vehicle_dish=9, joint_axes=9, transmit=1, vehicle_velocity=3, line_of_sight=3,
              slant_range=1, motor_current=3, motor_q=3, motor_qd=3, shaft_torque=3,
              contact=3, stop_torque=3, disturbance_torque=3)
"""The loop block of the bus (SI units):

``time`` [s]; ``q``, ``qd`` joint angles [rad] and rates [rad/s]; ``tau`` the torque applied over
this step after latency and saturation [N·m]; ``tau_cmd`` the controller's output [N·m];
``vehicle_rpy`` roll, pitch, yaw [rad]; ``vehicle_omega``, ``vehicle_alpha`` body-frame angular
velocity and acceleration; ``q_ref`` the joint reference the controller tracks [rad];
``vehicle_accel`` linear acceleration, world frame, without gravity [m/s²]; ``boresight`` (world)
and ``pointing_error`` [rad], computed on log ticks only (scoring); ``r_vehicle_dish`` (row-major)
and ``joint_axes`` (z_0, z_1, z_2 in vehicle coordinates) at the true angles, once per step;
``transmit`` the terminal's transmit state (1 on, 0 muted), driven by its monitor;
``vehicle_velocity`` the velocity of the vehicle reference point, world frame [m/s] (what a GNSS
receiver measures, :mod:`workbench.sensors.gnss`); ``line_of_sight`` the unit vector from the
vehicle to the satellite in the local ENU at the vehicle and ``slant_range`` [m] (the true
geometry, :mod:`workbench.sim.exo`: what an RF receiver sees, what the pointing is scored on);
``motor_current`` the drive's motor current per axis at ``t_k`` [A] (zero without a drive,
:mod:`workbench.models.plant.drive`; then ``tau`` is the load torque the drive delivers);
``motor_q``, ``motor_qd`` the motor side's angle [rad] and rate [rad/s] referred to the load,
``shaft_torque`` the torque the belt or gear transmits [N·m] and ``contact`` its flank in contact
(+1, −1; 0 in the backlash gap; +1 without backlash), at ``t_k``, with a transmission
(:mod:`workbench.models.plant.transmission`; all zero without one; ``q``, ``qd`` are then the
load hub's); ``stop_torque`` the end stops' torque on each axis at ``t_k`` [N·m] (zero off the
stops and without ``[antenna.limits]`` stops, :mod:`workbench.models.plant.limits`);
``disturbance_torque`` the external torque on each axis at ``t_k`` (the wind's,
:mod:`workbench.models.plant.disturbances`; zero without ``[disturbances.wind]``) [N·m]."""

T = LOOP.at
# The offsets as module constants, for the compiled code (numba freezes module globals).
TIME, Q, QD, TAU, TAU_CMD = T.time, T.q, T.qd, T.tau, T.tau_cmd
VEH_RPY, VEH_OMEGA, VEH_ALPHA, Q_REF, VEH_ACCEL = (T.vehicle_rpy, T.vehicle_omega,
                                                   T.vehicle_alpha, T.q_ref, T.vehicle_accel)
BORESIGHT, POINTING_ERROR, R_VD, JOINT_AXES = (T.boresight, T.pointing_error,
                                               T.r_vehicle_dish, T.joint_axes)
TRANSMIT = T.transmit
VEH_VEL = T.vehicle_velocity
LOS, SLANT_RANGE = T.line_of_sight, T.slant_range
MOTOR_CURRENT = T.motor_current
MOTOR_Q, MOTOR_QD, SHAFT_TORQUE, CONTACT = T.motor_q, T.motor_qd, T.shaft_torque, T.contact
STOP_TORQUE, DISTURBANCE_TORQUE = T.stop_torque, T.disturbance_torque
TRUTH_SIZE = LOOP.size

COMMANDS = ("q_ref", "tau_cmd", "transmit")
"""Signals of the loop block that a stage drives (:attr:`Output.signal`)."""
CLOCK = ("time",)
TRUTH = tuple(n for n in LOOP.sizes if n not in COMMANDS + CLOCK)
"""The true state: read by sensors, scored, plotted — never by the terminal's decisions."""


@dataclass
class Slot:
    """A named group of bus entries: ``bus[offset : offset + size]``."""

    name: str
    offset: int
    columns: list[str]
    unit: str | dict = ""  # one unit for all columns, or by column group (contract.column_units)
    owner: str = ""  # the stage that writes it ("" for the loop's own)
    diagnostic: bool = False

    @property
    def units(self) -> tuple[str, ...]:
        """The unit of each column."""
        return column_units(self.unit, self.columns)

    @property
    def size(self) -> int:
        return len(self.columns)

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.size)

    def group(self, prefix: str) -> list[int]:
        """Offsets of the columns ``<prefix>_*``."""
        return [self.offset + j for j, c in enumerate(self.columns) if c.startswith(prefix + "_")]


_COLUMNS = {"time": ["t"], "vehicle_rpy": ["roll", "pitch", "yaw"],
            "pointing_error": ["error"],
            "r_vehicle_dish": [f"r{i}{j}" for i in range(3) for j in range(3)],
            "joint_axes": [f"z{j}_{c}" for j in range(3) for c in "xyz"], "transmit": ["on"],
            "line_of_sight": ["east", "north", "up"], "slant_range": ["range"]}
_UNITS: dict[str, str | dict] = {
          "time": "s", "q": "rad", "qd": "rad/s", "tau": "N·m", "tau_cmd": "N·m",
          "vehicle_rpy": "rad", "vehicle_omega": "rad/s", "vehicle_alpha": "rad/s²",
          "q_ref": "rad", "vehicle_accel": "m/s²", "pointing_error": "rad", "vehicle_velocity": "m/s",
          "transmit": FLAG, "slant_range": "m", "motor_current": "A",
          "motor_q": "rad", "motor_qd": "rad/s", "shaft_torque": "N·m",
          "contact": "+1, -1 flank, 0 gap", "stop_torque": "N·m",
          "disturbance_torque": "N·m", "boresight": "1", "line_of_sight": "1",
          "r_vehicle_dish": "1", "joint_axes": "1"}
_AXIS_SLOTS = ("q", "qd", "tau", "tau_cmd", "q_ref", "motor_current", "motor_q", "motor_qd",
               "shaft_torque", "contact", "stop_torque", "disturbance_torque")

TRUTH_SLOTS = [Slot(name, LOOP.offsets[name],
                    _COLUMNS.get(name, list(AXES) if name in _AXIS_SLOTS else ["x", "y", "z"]),
                    _UNITS.get(name, ""))
               for name in LOOP.sizes]
"""The slots of the loop block (``time``, ``q``, …), in bus order."""


@dataclass
class BusLayout:
    """Allocates bus slots to stages; ``size`` is the bus length the loop allocates."""

    slots: list[Slot] = field(default_factory=lambda: list(TRUTH_SLOTS))
    size: int = TRUTH_SIZE

    def add(self, name: str, columns, unit: str | dict = "", owner: str = "",
            diagnostic: bool = False) -> Slot:
        """Reserve ``len(columns)`` entries called ``name`` (e.g. ``"sensors.gyro"``)."""
        if any(s.name == name for s in self.slots):
            raise ValueError(f"bus slot {name!r} allocated twice")
        slot = Slot(name, self.size, list(columns), unit, owner, diagnostic)
        self.slots.append(slot)
        self.size += slot.size
        return slot

    def get(self, name: str) -> Slot:
        """The slot called ``name`` (``KeyError`` otherwise)."""
        for slot in self.slots:
            if slot.name == name:
                return slot
        raise KeyError(name)

    def find(self, name: str) -> Slot | None:
        """The slot called ``name``, or ``None``."""
        return next((s for s in self.slots if s.name == name), None)

    @property
    def component_slots(self) -> list[Slot]:
        """The slots after the loop block (every stage's outputs)."""
        return self.slots[len(TRUTH_SLOTS):]
