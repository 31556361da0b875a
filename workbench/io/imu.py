"""IMU recordings made elsewhere: CSV (plain or gzipped) with gyro, accelerometer and a reference.

Format (header line required, any column order, extra columns ignored)::

    t,gx,gy,gz,ax,ay,az[,qw,qx,qy,qz][,valid]

``t`` in s (strictly increasing), gyro in rad/s, accelerometer (specific force) in m/s², all in
the sensor frame. ``qw..qz`` is the reference orientation sensor-to-world, scalar first, ``nan``
where the reference was lost; ``valid`` is 1 for the samples error metrics count. Errors (missing
column, non-monotonic time, a non-finite measurement) are one-line :class:`WorkbenchError` s
naming the file, line and column (see :func:`workbench.models.csvio.read_table`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import WorkbenchError
from workbench.models.csvio import read_table

REQUIRED = ("t", "gx", "gy", "gz", "ax", "ay", "az")
QUAT = ("qw", "qx", "qy", "qz")
OPTIONAL = QUAT + ("valid",)


@dataclass(frozen=True)
class ImuRecord:
    """One IMU recording, arrays in SI units.

    Attributes
    ----------
    t : (n,) float
        Sample times [s], strictly increasing.
    gyro : (n, 3) float
        Angular rate in the sensor frame [rad/s].
    accel : (n, 3) float
        Specific force in the sensor frame [m/s²] (≈ +g upwards at rest).
    q_ref : (n, 4) float or None
        Reference orientation sensor-to-world, scalar first; rows of ``nan`` where lost.
    valid : (n,) bool or None
        Samples the error metrics count.
    recovery : dict or None
        Set when the record was read with ``recover=True`` from a damaged file: what was kept
        (``rows`` or ``messages``) and where the damage starts (see :mod:`workbench.models.csvio`,
        :func:`workbench.io.log.read_log`).
    """

    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    q_ref: np.ndarray | None = None
    valid: np.ndarray | None = None
    recovery: dict | None = None

    def __len__(self) -> int:
        return len(self.t)


def read_imu_csv(path, *, recover: bool = False) -> ImuRecord:
    """Read an IMU CSV recording (see the module docstring for the format).

    ``recover``: keep the samples before the first damaged row (see :func:`read_table`)."""
    table = read_table(path, REQUIRED, OPTIONAL, time_column="t", allow_nan=QUAT, recover=recover)
    present = [c for c in QUAT if c in table]
    if present and len(present) != 4:
        absent = next(c for c in QUAT if c not in table)
        raise WorkbenchError(f"{path}: missing column {absent!r} (a reference quaternion needs "
                             f"all of qw, qx, qy, qz)")
    gyro = np.column_stack([table[c] for c in ("gx", "gy", "gz")])
    accel = np.column_stack([table[c] for c in ("ax", "ay", "az")])
    q_ref = np.column_stack([table[c] for c in QUAT]) if present else None
    if q_ref is not None and not np.all(np.isnan(q_ref) == np.isnan(q_ref[:, :1])):
        row = int(np.argmax(np.any(np.isnan(q_ref) != np.isnan(q_ref[:, :1]), axis=1)))
        raise WorkbenchError(f"{path}: data row {row + 1}: the reference quaternion is partly nan "
                             f"(all of qw, qx, qy, qz or none)")
    if q_ref is not None:
        norms = np.linalg.norm(q_ref, axis=1)
        bad = np.isfinite(norms) & (np.abs(norms - 1) > 1e-2)
        if np.any(bad):
            row = int(np.argmax(bad))
            raise WorkbenchError(f"{path}: data row {row + 1}: the reference quaternion is not a "
                                 f"unit quaternion (norm {norms[row]:.6g})")
    valid = None
    if "valid" in table:
        v = table["valid"]
        bad = (v != 0) & (v != 1)
        if np.any(bad):
            row = int(np.argmax(bad))
            raise WorkbenchError(f"{path}: data row {row + 1}, column 'valid': expected 0 or 1 "
                                 f"(got {float(v[row])!r})")
        valid = v == 1
    return ImuRecord(table["t"], gyro, accel, q_ref, valid, table.recovery)
