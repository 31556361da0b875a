"""Compiled kinematics against the numpy reference of workbench.models.kinematics."""

import numpy as np

from workbench.models import kinematics as kin
from workbench.models.kinematics_nb import dish_rotation, joint_axes, joint_rates, pack_dh

DH = pack_dh(kin.DHParams.paper())


def test_dish_rotation_and_axes_match_fkine():
    rng = np.random.default_rng(0)
    for q in rng.uniform(-3, 3, (50, 3)):
        R = np.empty(9)
        dish_rotation(DH, q, R)
        np.testing.assert_allclose(R.reshape(3, 3), kin.fkine(q)[:3, :3], atol=1e-14)
        axes, R2 = np.empty((3, 3)), np.empty(9)
        joint_axes(DH, q, axes, R2)
        frames = kin.joint_frames(q)
        for j in range(3):
            np.testing.assert_allclose(axes[j], frames[j][:3, 2], atol=1e-14)


def test_joint_rates_invert_the_velocity_kinematics():
    rng = np.random.default_rng(1)
    for _ in range(50):
        q, qd = rng.uniform(-1.2, 1.2, 3), rng.normal(0, 1, 3)
        w_base = rng.normal(0, 0.5, 3)  # vehicle angular velocity, vehicle frame
        omega_rel_dish, _ = kin.velocity(q, qd)  # dish w.r.t. vehicle, dish frame
        R = kin.fkine(q)[:3, :3]
        omega_dish = omega_rel_dish + R.T @ w_base  # what a dish gyro sees
        out = np.empty(3)
        joint_rates(DH, q, omega_dish, w_base, out, np.empty(18))
        np.testing.assert_allclose(out, qd, atol=1e-10)


def test_compiled_ikine_equals_the_numpy_reference():
    from workbench.models.kinematics_nb import ikine

    rng = np.random.default_rng(2)
    for _ in range(300):
        el = rng.uniform(-0.2, np.pi / 2)
        az = rng.uniform(-np.pi, np.pi)
        d = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        rpy = rng.uniform([-0.4, -0.3, -np.pi], [0.4, 0.3, np.pi])
        hold = rng.uniform(-np.pi, np.pi)
        for use_hold in (False, True):
            out = np.empty(3)
            ikine(d, rpy, np.radians(80.0), hold, use_hold, out)
            ref = kin.ikine(d, rpy, azimuth_hold=hold if use_hold else None)
            np.testing.assert_allclose(out, ref, atol=1e-12)


def test_quaternion_rotation_is_scipys_matrix_and_feeds_the_same_ik():
    """``quaternion_rotation`` against scipy's rotation matrix of the quaternion; the tracker's
    IK from that rotation equals the IK from the quaternion's Euler angles to rounding."""
    from scipy.spatial.transform import Rotation

    from workbench.models.kinematics_nb import (
        ikine,
        ikine_rotation,
        quaternion_rotation,
        rpy_rotation,
    )

    rng = np.random.default_rng(5)
    los = np.array([0.3, 0.6, 0.5]) / np.linalg.norm([0.3, 0.6, 0.5])
    for _ in range(200):
        rot = Rotation.from_euler("ZYX", rng.uniform([-3, -0.6, -0.4], [3, 0.6, 0.4]))
        x, y, z, w = rot.as_quat()
        R = quaternion_rotation(w, x, y, z)
        np.testing.assert_allclose(np.reshape(R, (3, 3)), rot.as_matrix(), rtol=0, atol=2e-15)
        yaw, pitch, roll = rot.as_euler("ZYX")
        a, b = np.empty(6), np.empty(6)
        ikine(los, np.array([roll, pitch, yaw]), 1.2, 0.0, False, a)
        ikine_rotation(los, R, 1.2, 0.0, False, b)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-14)
        ikine_rotation(los, rpy_rotation(roll, pitch, yaw), 1.2, 0.0, False, b)
        np.testing.assert_array_equal(b, a)
