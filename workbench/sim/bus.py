"""The signal bus: one float64 vector that every compiled component reads and writes.

The runner's compiled loop keeps the whole state of the signal flow in one array ``bus``. The
truth block at the front is written by the loop itself every plant step; each component (sensor,
estimator, controller) gets named slots allocated by :class:`BusLayout` at build time, and learns
its offsets through its integer parameter array. A log tick copies the whole bus into a record
row, so every signal a component declares is logged without the runner knowing it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from numba import types

from workbench import AXES

STEP_SIGNATURE = types.void(types.float64[::1], types.int64[::1], types.float64[::1],
                            types.float64[::1], types.int64)
"""``step(f, i, s, bus, k)`` of every component: float params, int params (bus offsets …), state,
the bus, the global plant step. Compile components eagerly with it,
``@numba.njit(STEP_SIGNATURE, cache=True)``: the runner's loop takes them as first-class
function values of this one type, so it is compiled once and cached on disk for every combination
(a loop specialised per component dispatcher would recompile in every new process)."""

STEP_FUNCTION = types.FunctionType(STEP_SIGNATURE)

# Truth block, written by the loop (fixed offsets: compiled code uses these constants).
TIME = 0  # t [s]
Q = 1  # joint angles [rad] (3)
QD = 4  # joint rates [rad/s] (3)
TAU = 7  # torque applied to the plant over this step, after latency and saturation [N·m] (3)
TAU_CMD = 10  # controller output [N·m] (3); stays 0 without a controller
VEH_RPY = 13  # vehicle roll, pitch, yaw [rad] (3)
VEH_OMEGA = 16  # vehicle angular velocity, body frame [rad/s] (3)
VEH_ALPHA = 19  # vehicle angular acceleration, body frame [rad/s²] (3)
Q_REF = 22  # joint reference the controller tracks [rad] (3); 0 without a controller
VEH_ACCEL = 25  # vehicle linear acceleration, world frame, without gravity [m/s²] (3)
BORESIGHT = 28  # dish boresight, world frame (3); computed on log ticks only (scoring)
POINTING_ERROR = 31  # angle between boresight and line of sight [rad]; log ticks only (scoring)
R_VD = 32  # R_vehicle_dish at the true joint angles, row-major (9): for sensors, once per step
JOINT_AXES = 41  # the joint axes z_0, z_1, z_2 in vehicle coordinates at the true angles (9)
TRUTH_SIZE = 50

TRUTH_LAYOUT = (TIME, Q, QD, TAU, TAU_CMD, VEH_RPY, VEH_OMEGA, VEH_ALPHA, Q_REF, VEH_ACCEL,
                BORESIGHT, POINTING_ERROR, R_VD, JOINT_AXES, TRUTH_SIZE)


def check_layout(module: str, compiled_with: tuple) -> None:
    """Guard against stale compiled kernels after a change of the truth block.

    numba bakes these offsets into the machine code it caches, and it invalidates a cache only
    when the kernel's own file changes. So every kernel module keeps a literal copy of
    :data:`TRUTH_LAYOUT` and calls this at import: after editing the offsets here, the copy must be
    updated there too, which also refreshes that module's cache.
    """
    if tuple(compiled_with) != TRUTH_LAYOUT:
        raise RuntimeError(f"{module}: bus truth layout {tuple(compiled_with)} differs from "
                           f"workbench.sim.bus.TRUTH_LAYOUT {TRUTH_LAYOUT}; update it in {module}")


@dataclass
class Slot:
    """A named group of bus entries: ``bus[offset : offset + size]``."""

    name: str
    offset: int
    columns: list[str]
    unit: str = ""

    @property
    def size(self) -> int:
        return len(self.columns)

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.size)


TRUTH_SLOTS = [
    Slot("time", TIME, ["t"], "s"),
    Slot("q", Q, list(AXES), "rad"),
    Slot("qd", QD, list(AXES), "rad/s"),
    Slot("tau", TAU, list(AXES), "N·m"),
    Slot("tau_cmd", TAU_CMD, list(AXES), "N·m"),
    Slot("vehicle_rpy", VEH_RPY, ["roll", "pitch", "yaw"], "rad"),
    Slot("vehicle_omega", VEH_OMEGA, ["x", "y", "z"], "rad/s"),
    Slot("vehicle_alpha", VEH_ALPHA, ["x", "y", "z"], "rad/s²"),
    Slot("q_ref", Q_REF, list(AXES), "rad"),
    Slot("vehicle_accel", VEH_ACCEL, ["x", "y", "z"], "m/s²"),
    Slot("boresight", BORESIGHT, ["x", "y", "z"], ""),
    Slot("pointing_error", POINTING_ERROR, ["error"], "rad"),
    Slot("r_vehicle_dish", R_VD, [f"r{i}{j}" for i in range(3) for j in range(3)], ""),
    Slot("joint_axes", JOINT_AXES, [f"z{j}_{c}" for j in range(3) for c in "xyz"], ""),
]


@dataclass
class BusLayout:
    """Allocates bus slots to components; ``size`` is the bus length the loop allocates."""

    slots: list[Slot] = field(default_factory=lambda: list(TRUTH_SLOTS))
    size: int = TRUTH_SIZE

    def add(self, name: str, columns, unit: str = "") -> Slot:
        """Reserve ``len(columns)`` entries called ``name`` (e.g. ``"sensors.gyro"``)."""
        if any(s.name == name for s in self.slots):
            raise ValueError(f"bus slot {name!r} allocated twice")
        slot = Slot(name, self.size, list(columns), unit)
        self.slots.append(slot)
        self.size += slot.size
        return slot

    def get(self, name: str) -> Slot:
        """The slot called ``name``."""
        for slot in self.slots:
            if slot.name == name:
                return slot
        raise KeyError(name)
