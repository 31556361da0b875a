"""Orientation error metrics with the conventions of public IMU benchmarks (BROAD).

Conventions of D. Laidig et al., "BROAD—A Benchmark for Robust Inertial Orientation Estimation",
Data 6(7), 2021 (their ``broad_utils.py``):

- quaternions are sensor-to-world, scalar first ``[w, x, y, z]``;
- the error quaternion is expressed in the world frame, ``q_e = q_est ⊗ q_ref⁻¹``;
- total error ``2·acos(|w_e|)``, heading error ``2·atan(|z_e / w_e|)`` (the rotation about the
  world vertical), inclination error ``2·acos(√(w_e² + z_e²))`` (the part that is not about the
  vertical; it does not depend on heading, so it is *the* figure for 6D gyro+accel filters);
- RMSE in degrees over the counted samples whose reference is finite.

BROAD reports the heading error raw: a 6D filter that starts with heading 0 carries the unknown
initial heading offset in ``heading_rmse_deg`` and ``total_rmse_deg``. ``align_heading=True``
removes one constant heading offset (a rotation about the world vertical, the circular mean
over the counted samples) first — useful to look at heading *drift*; not BROAD's figure.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from workbench.errors import WorkbenchError


def error_quaternion(q_est, q_ref) -> np.ndarray:
    """World-frame error quaternions ``q_est ⊗ q_ref⁻¹`` (scalar first, ``w ≥ 0``), shape (n, 4)."""
    q_est = np.atleast_2d(np.asarray(q_est, float))
    q_ref = np.atleast_2d(np.asarray(q_ref, float))
    r = Rotation.from_quat(q_est, scalar_first=True) * \
        Rotation.from_quat(q_ref, scalar_first=True).inv()
    q = r.as_quat(scalar_first=True, canonical=True)
    return q


def error_angles(q_e) -> dict[str, np.ndarray]:
    """Per-sample total, heading and inclination error [rad] of world-frame error quaternions."""
    q_e = np.atleast_2d(np.asarray(q_e, float))
    w, z = np.abs(q_e[:, 0]), q_e[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        heading = 2.0 * np.arctan(np.abs(z) / w)  # w = 0 → atan(inf) = π/2 → π
    return dict(
        total=2.0 * np.arccos(np.clip(w, 0.0, 1.0)),
        heading=np.where(w > 0, heading, np.pi),
        inclination=2.0 * np.arccos(np.clip(np.sqrt(w ** 2 + z ** 2), 0.0, 1.0)),
    )


def _counted(q_ref, valid, n):
    finite = np.all(np.isfinite(q_ref), axis=1)
    if valid is None:
        return finite
    valid = np.asarray(valid, bool).reshape(-1)
    if valid.shape != (n,):
        raise WorkbenchError(f"valid has {valid.size} samples, the orientations have {n}")
    return finite & valid


def orientation_errors(q_est, q_ref, valid=None, *, align_heading: bool = False) -> dict:
    """RMSE of the orientation error in degrees (BROAD conventions; see the module docstring).

    Parameters
    ----------
    q_est, q_ref : (n, 4) array_like
        Estimated and reference orientation, sensor-to-world, scalar first. Reference rows with a
        non-finite entry are not counted.
    valid : (n,) bool array_like, optional
        Samples to count (e.g. the movement phase); all when omitted.
    align_heading : bool
        Remove one constant heading offset before computing the errors (not BROAD's figure).

    Returns
    -------
    dict
        ``inclination_rmse_deg``, ``heading_rmse_deg``, ``total_rmse_deg`` and ``samples`` (the
        number of counted samples; the RMSEs are ``nan`` when it is 0).
    """
    q_est = np.atleast_2d(np.asarray(q_est, float))
    q_ref = np.atleast_2d(np.asarray(q_ref, float))
    if q_est.shape != q_ref.shape or q_est.shape[1:] != (4,):
        raise WorkbenchError(f"orientations must both be (n, 4) (got {q_est.shape} and "
                             f"{q_ref.shape})")
    mask = _counted(q_ref, valid, len(q_ref))
    if not np.all(np.isfinite(q_est[mask])):
        raise WorkbenchError("the estimated orientation is not finite at a counted sample")
    n = int(mask.sum())
    if n == 0:
        return dict(inclination_rmse_deg=float("nan"), heading_rmse_deg=float("nan"),
                    total_rmse_deg=float("nan"), samples=0)
    q_e = error_quaternion(q_est[mask], q_ref[mask])
    if align_heading:
        q_e = _remove_heading_offset(q_e)
    angles = error_angles(q_e)

    def rmse(x):
        return float(np.degrees(np.sqrt(np.mean(x ** 2))))

    return dict(inclination_rmse_deg=rmse(angles["inclination"]),
                heading_rmse_deg=rmse(angles["heading"]),
                total_rmse_deg=rmse(angles["total"]), samples=n)


def _remove_heading_offset(q_e):
    # heading part of each error: the swing-twist twist about world z, angle 2·atan2(z, w)
    psi = 2.0 * np.arctan2(q_e[:, 3], q_e[:, 0])
    offset = np.arctan2(np.mean(np.sin(psi)), np.mean(np.cos(psi)))
    r = Rotation.from_rotvec([0.0, 0.0, -offset]) * Rotation.from_quat(q_e, scalar_first=True)
    return r.as_quat(scalar_first=True, canonical=True)
