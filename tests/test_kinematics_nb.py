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
