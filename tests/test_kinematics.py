"""Tests of workbench.models.kinematics against independent references (written-out eq. 3, scipy, finite
differences, published look-angle examples, closed-form geometry)."""

import math
from dataclasses import FrozenInstanceError

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from workbench.errors import ParameterError
from workbench.models import kinematics as k

PI = math.pi
RAD = math.radians


# ---------------------------------------------------------------- independent reference: eq. (3)-(4)
def eq3_rot(theta, d):
    """T_{i-1,i'} of eq. (3), element by element."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, d], [0, 0, 0, 1]], dtype=float)


def eq3_twist(a, alpha):
    """T_{i',i} of eq. (3), element by element."""
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[1, 0, 0, a], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]], dtype=float)


def tab2(d1=0.4):
    """Tab. 2 rows: (a, d, alpha, offset)."""
    return [(0.0, d1, PI / 4, PI / 2), (0.0, 0.0, -PI / 2, PI / 2), (0.0, 0.0, PI / 2, -PI / 4)]


def ref_frames(q, d1=0.4):
    """[T_0_0, T_0_1, T_0_2, T_0_3] by eq. (4), one joint at a time."""
    frames = [np.eye(4)]
    for qi, (a, d, alpha, off) in zip(q, tab2(d1), strict=True):
        frames.append(frames[-1] @ eq3_rot(qi + off, d) @ eq3_twist(a, alpha))
    return frames


def ref_fkine(q, d1=0.4):
    return ref_frames(q, d1)[-1]


def ref_R_world_vehicle(v):
    roll, pitch, yaw = v
    return Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()


def angle_between(a, b):
    return math.atan2(np.linalg.norm(np.cross(a, b)), float(np.dot(a, b)))


def vee(S):
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2


angles = st.floats(-2 * PI, 2 * PI, allow_nan=False)


# ---------------------------------------------------------------- forward kinematics
@settings(max_examples=200, deadline=None)
@given(q=st.tuples(angles, angles, angles), d1=st.floats(0.0, 2.0))
def test_fkine_matches_written_out_eq3(q, d1):
    T = k.fkine(np.array(q), k.DHParams.paper(d1))
    np.testing.assert_allclose(T, ref_fkine(q, d1), atol=1e-12)


def test_fkine_and_frames_keep_batch_shape():
    rng = np.random.default_rng(1)
    q = rng.uniform(-PI, PI, (5, 7, 3))
    T = k.fkine(q)
    F = k.joint_frames(q)
    assert T.shape == (5, 7, 4, 4) and F.shape == (5, 7, 4, 4, 4)
    for idx in np.ndindex(5, 7):
        ref = ref_frames(q[idx])
        np.testing.assert_allclose(T[idx], ref[-1], atol=1e-12)
        for j in range(4):
            np.testing.assert_allclose(F[idx][j], ref[j], atol=1e-12)
    assert len(k.FRAME_NAMES) == 4


def test_home_pose_worked_facts():
    T = ref_fkine([0, 0, 0])
    np.testing.assert_allclose(k.fkine([0, 0, 0]), T, atol=1e-15)
    np.testing.assert_allclose(T[:3, 2], [1, 0, 0], atol=1e-15)  # boresight horizontal, forward
    np.testing.assert_allclose(T[:3, 0], [0, 0, 1], atol=1e-15)  # dish x is base up
    np.testing.assert_allclose(T[:3, 3], [0, 0, 0.4], atol=1e-15)
    # Joint-2 axis = z of frame 1: tilted 45 deg up, swinging with the azimuth.
    for q1 in np.linspace(-PI, PI, 9):
        axis = k.joint_frames([q1, 0.3, -0.2])[1, :3, 2]
        np.testing.assert_allclose(axis, np.array([math.cos(q1), math.sin(q1), 1]) / math.sqrt(2), atol=1e-15)


@pytest.mark.parametrize("q1", np.linspace(-PI, PI, 13))
@pytest.mark.parametrize("q3", np.linspace(-PI / 2, PI / 2, 11))
def test_boresight_is_az_el_at_zero_cross_level(q1, q3):
    expected = [math.cos(q3) * math.cos(q1), math.cos(q3) * math.sin(q1), math.sin(q3)]
    np.testing.assert_allclose(ref_fkine([q1, 0, q3])[:3, 2], expected, atol=1e-14)
    np.testing.assert_allclose(k.boresight([q1, 0, q3], [0, 0, 0]), expected, atol=1e-14)


# ---------------------------------------------------------------- roll-pitch-yaw
def test_rpy_matches_scipy_zyx():
    R = Rotation.random(500, random_state=2)
    ypr = R.as_euler("ZYX")  # intrinsic ZYX: Rz(yaw)·Ry(pitch)·Rx(roll)
    got = k.rpy(R.as_matrix())
    np.testing.assert_allclose(got, ypr[:, ::-1], atol=1e-12)
    T = np.tile(np.eye(4), (500, 1, 1))
    T[:, :3, :3] = R.as_matrix()
    np.testing.assert_allclose(k.rpy(T), got, atol=0)


def test_rpy_matrix_matches_scipy_and_round_trips():
    rng = np.random.default_rng(3)
    x = np.stack([rng.uniform(-PI, PI, 400), rng.uniform(-RAD(89), RAD(89), 400),
                  rng.uniform(-PI, PI, 400)], axis=-1)
    M = k.rpy_matrix(x)
    np.testing.assert_allclose(M, Rotation.from_euler("ZYX", x[:, ::-1]).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(k.rpy(M), x, atol=1e-12)
    np.testing.assert_allclose(k.vehicle_transform(x)[:, :3, :3], M, atol=0)
    Tw = k.vehicle_transform(x)
    np.testing.assert_array_equal(Tw[:, 3], np.broadcast_to([0.0, 0, 0, 1], (400, 4)))
    np.testing.assert_array_equal(Tw[:, :3, 3], 0.0)


# ---------------------------------------------------------------- velocity kinematics
def _samples(n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-PI, PI, (n, 3)), rng.uniform(-2, 2, (n, 3))


def test_fkine_dot_and_omega_against_finite_differences():
    q, qd = _samples(50, 4)
    h = 1e-6
    Tdot_fd = (k.fkine(q + h * qd) - k.fkine(q - h * qd)) / (2 * h)
    np.testing.assert_allclose(k.fkine_dot(q, qd), Tdot_fd, atol=1e-8)
    omega, _ = k.velocity(q, qd)
    for i in range(len(q)):
        R = ref_fkine(q[i])[:3, :3]
        omega_fd = vee(R.T @ Tdot_fd[i, :3, :3])
        np.testing.assert_allclose(omega[i], omega_fd, atol=1e-8)


def test_rpy_rates_against_finite_differences():
    q, qd = _samples(200, 5)
    h = 1e-6
    att = k.rpy(k.fkine(q))
    ok = np.abs(np.cos(att[:, 1])) > 0.2  # away from the gimbal lock of the ZYX angles
    assert ok.sum() > 50
    rates_fd = k.wrap_angle(k.rpy(k.fkine(q + h * qd)) - k.rpy(k.fkine(q - h * qd))) / (2 * h)
    _, rates = k.velocity(q, qd)
    np.testing.assert_allclose(rates[ok], rates_fd[ok], atol=1e-6)


def test_world_angular_velocity_against_finite_differences():
    rng = np.random.default_rng(6)
    q, qd = _samples(30, 7)
    v = np.stack([rng.uniform(-0.4, 0.4, 30), rng.uniform(-0.4, 0.4, 30), rng.uniform(-PI, PI, 30)], -1)
    vd = rng.uniform(-1, 1, (30, 3))
    h = 1e-6
    got = k.angular_velocity_world(q, qd, v, vd)
    for i in range(30):
        def R(t):
            return ref_R_world_vehicle(v[i] + t * vd[i]) @ ref_fkine(q[i] + t * qd[i])[:3, :3]  # noqa: B023
        Rdot = (R(h) - R(-h)) / (2 * h)
        np.testing.assert_allclose(got[i], vee(Rdot @ R(0).T), atol=1e-8)


# ---------------------------------------------------------------- satellite geometry
# Published worked examples. Tolerances cover the published rounding plus the spherical-earth model
# used by the textbooks (Re = 6371 or 6378 km) versus our WGS-84 site (differs by up to ~0.2 deg).
PUBLISHED = [
    # Roddy, "Satellite Communications", 4th ed., McGraw-Hill, Examples 3.1 and 3.2 (pp. 82-83):
    # GEO at 90 W, station 35 N 100 W -> Az = 162.9 deg, El "= 48 deg" (printed to the whole degree).
    # https://digilib.universitaspertamina.ac.id/ebook/Satellite%20Communications/files/basic-html/page103.html
    (35.0, -100.0, -90.0, 162.9, 0.1, 48.0, 0.5),
    # freeclassnotesonline.com "Satellite Earth Station Problem": station 37.229 N 80.438 W, GEO at
    # 121 W -> Az = 234.74 deg, El = 29.69 deg (printed as "cos(El) = 29.69 degrees").
    # http://www.freeclassnotesonline.com/Satellite-Earth-Station.php
    (37.229, -80.438, -121.0, 234.74, 0.1, 29.69, 0.1),
]


@pytest.mark.parametrize("lat, lon, sat, az, az_tol, el, el_tol", PUBLISHED)
def test_look_angles_published_examples(lat, lon, sat, az, az_tol, el, el_tol):
    got_az, got_el = k.look_angles(RAD(lat), RAD(lon), 0.0, RAD(sat))
    assert abs(math.degrees(got_az) - az) < az_tol
    assert abs(math.degrees(got_el) - el) < el_tol


def test_look_angles_tutorialsweb_example():
    # tutorialsweb.com "Example For Calculation Of Look Angles" (Roddy's method): station 20 S 30 W,
    # GEO at 30 E -> Az = 78.83 deg. Its printed El = 18.86 deg is a slip: its own intermediate
    # cos(El) = 0.9405 gives acos(0.9405) = 19.85 deg, which is what we compare with.
    # https://tutorialsweb.com/satcom/example-calculation-look-angles.htm
    az, el = k.look_angles(RAD(-20), RAD(-30), 0.0, RAD(30))
    assert abs(math.degrees(az) - 78.83) < 0.1
    assert abs(math.degrees(el) - math.degrees(math.acos(0.9405))) < 0.1


def test_look_angles_equator_closed_form():
    # On the equator the WGS-84 site radius is exactly a, so the spherical formula is exact.
    gamma = np.radians(np.array([0.0, 1.0, 10.0, 45.0, 80.0, 81.0, 85.0, 90.0, 120.0, 179.0]))
    for sign, az_expected in ((1.0, PI / 2), (-1.0, 3 * PI / 2)):
        az, el = k.look_angles(0.0, 0.3, 0.0, 0.3 + sign * gamma)
        expected = np.arctan((np.cos(gamma) - k.WGS84_A / 42164.17e3) / np.sin(np.maximum(gamma, 1e-300)))
        np.testing.assert_allclose(el[1:], expected[1:], atol=1e-12)
        np.testing.assert_allclose(az[1:], az_expected, atol=1e-12)
    assert abs(el[0] - PI / 2) < 1e-12
    _, el90 = k.look_angles(0.0, 0.0, 0.0, np.radians([90.0, -95.0]))
    assert np.all(el90 < 0)


def test_line_of_sight_matches_look_angles():
    lat, lon, sat = np.radians([[50.0, 14.4, 23.5], [-33.9, 18.4, -5.0], [10.0, -70.0, -100.0]]).T
    az, el = k.look_angles(lat, lon, 100.0, sat)
    los = k.line_of_sight_world(lat, lon, 100.0, sat)
    np.testing.assert_allclose(los, np.stack([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el),
                                              np.sin(el)], -1), atol=1e-14)
    assert np.all((az >= 0) & (az < 2 * PI))


@pytest.mark.parametrize("angle", [1e-9, 1e-12, 3e-5, PI / 2, PI - 1e-9])
def test_pointing_error_accurate_for_all_angles(angle):
    a = np.array([1.0, 0.0, 0.0])
    b = np.array([math.cos(angle), math.sin(angle), 0.0])
    assert k.pointing_error(a, b) == pytest.approx(angle, rel=1e-9)
    assert k.pointing_error(3 * a, 0.5 * b) == pytest.approx(angle, rel=1e-9)
    assert k.pointing_error(a, a) == 0.0


# ---------------------------------------------------------------- inverse kinematics
def _direction(az, el):
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


KH = RAD(80)
ELEVATIONS = [RAD(e) for e in (-10, 0, 10, 30, 45, 60, 75, 79.9)] + [KH - 1e-9, KH, KH + 1e-9] + [
    RAD(e) for e in (85, 89.9)] + [PI / 2]
AZIMUTHS = np.radians(np.arange(0, 360, 30)).tolist() + [PI]
ATTITUDES = [(0, 0, 0), (RAD(25), 0, 1.0), (0, RAD(-25), -2.0), (RAD(-25), RAD(25), PI),
             (RAD(10), RAD(-20), 0.3), (RAD(25), RAD(25), -PI / 2)]


def test_ikine_round_trip_grid():
    dirs = np.array([_direction(a, e) for a in AZIMUTHS for e in ELEVATIONS])
    for v in ATTITUDES:
        q = k.ikine(dirs, np.array(v))
        assert q.shape == dirs.shape
        assert np.all((q > -PI) & (q <= PI))
        Rw = ref_R_world_vehicle(v)
        for d, qi in zip(dirs, q, strict=True):
            b = Rw @ ref_fkine(qi)[:3, 2]
            assert angle_between(b, d) < 1e-9
            d_base = Rw.T @ d
            el_base = math.atan2(d_base[2], math.hypot(d_base[0], d_base[1]))
            if el_base < KH:
                assert qi[1] == 0.0
                assert abs(qi[2] - el_base) < 1e-12
        assert np.all(k.pointing_error(k.boresight(q, np.array(v)), dirs) < 1e-9)


def test_ikine_exact_zenith():
    q = k.ikine([0.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    assert q[0] == 0.0
    assert angle_between(ref_fkine(q)[:3, 2], [0, 0, 1]) < 1e-12
    q = k.ikine([0.0, 0.0, 5.0], [0.0, 0.0, 0.0], azimuth_hold=2.0)
    assert q[0] == pytest.approx(2.0, abs=1e-15)
    assert angle_between(ref_fkine(q)[:3, 2], [0, 0, 1]) < 1e-12


@pytest.mark.parametrize("v", ATTITUDES)
@pytest.mark.parametrize("az", np.radians([0, 37, 135, 181, 300]))
def test_ikine_continuous_across_keyhole(v, az):
    Rw = ref_R_world_vehicle(v)
    sols = []
    for el in (KH - 1e-10, KH, KH + 1e-10):
        d_world = Rw @ _direction(az, el)  # elevation `el` above the base x-y plane
        sols.append(k.ikine(d_world, np.array(v), azimuth_hold=az))
    assert sols[0][1] == 0.0 and abs(sols[2][0] - k.wrap_angle(az)) < 1e-15
    np.testing.assert_allclose(sols[1], sols[0], atol=1e-8)
    np.testing.assert_allclose(sols[2], sols[0], atol=1e-8)


def test_ikine_keyhole_any_held_azimuth_points_exactly_and_avoids_joint2_singularity():
    rng = np.random.default_rng(8)
    n = 2000
    az = rng.uniform(-PI, PI, n)
    el = rng.uniform(KH, PI / 2, n)
    hold = rng.uniform(-PI, PI, n)
    dirs = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], -1)
    q = k.ikine(dirs, np.zeros(3), azimuth_hold=hold)
    np.testing.assert_allclose(q[:, 0], k.wrap_angle(hold), atol=1e-15)
    for d, qi in zip(dirs, q, strict=True):
        F = ref_frames(qi)
        assert angle_between(F[-1][:3, 2], d) < 1e-9
        # The (q2, q3) singularity is target parallel to the joint-2 axis: >= 35 deg away here.
        assert angle_between(F[1][:3, 2], d) > KH - PI / 4 - 1e-9


def test_wrap_angle():
    x = np.array([PI, -PI, 3 * PI, -3 * PI, 0.0, 2 * PI, 1.0, -1.0, 7.5, -7.5])
    w = k.wrap_angle(x)
    assert np.all((w > -PI) & (w <= PI))
    np.testing.assert_allclose(w[:4], PI)
    np.testing.assert_allclose(np.cos(w), np.cos(x), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(x), atol=1e-12)


def _ulps(a, b):
    """Distance between two doubles in units in the last place of the larger."""
    if a == b:
        return 0.0
    return abs(a - b) / math.ulp(max(abs(a), abs(b)))


@settings(max_examples=2000, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False, width=64),
       st.floats(allow_nan=False, allow_infinity=False, width=64))
def test_atan2_fast_is_libm_atan2_to_two_ulps(y, x):
    from workbench.models.angles import atan2_fast

    assert _ulps(atan2_fast(y, x), math.atan2(y, x)) <= 2.0


@pytest.mark.parametrize("y, x", [(0.0, 1.0), (-0.0, 1.0), (0.0, -1.0), (-0.0, -1.0), (0.0, 0.0),
                                  (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0), (1.0, 0.0), (-1.0, -0.0),
                                  (math.inf, math.inf), (-math.inf, math.inf), (math.inf, -math.inf),
                                  (1.0, math.inf), (1.0, -math.inf), (math.inf, 1.0), (1e308, 1e-308),
                                  (-1e308, -1e-308), (5e-324, 1.0), (1.0, 5e-324), (math.nan, 1.0),
                                  (1.0, math.nan)])
def test_atan2_fast_keeps_atan2_at_zeros_infinities_and_nan(y, x):
    from workbench.models.angles import atan2_fast

    got, want = atan2_fast(y, x), math.atan2(y, x)
    if math.isnan(want):
        assert math.isnan(got)
    else:
        assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)


# ---------------------------------------------------------------- parameters and errors
def test_dhparams_frozen_and_read_only():
    dh = k.DHParams.paper(0.7)
    assert dh.d[0] == 0.7
    with pytest.raises(FrozenInstanceError):
        dh.d = np.zeros(3)
    with pytest.raises(ValueError):
        dh.alpha[0] = 1.0


@pytest.mark.parametrize("call, name", [
    (lambda: k.fkine([math.nan, 0, 0]), "q"),
    (lambda: k.fkine([0, 0]), "q"),
    (lambda: k.velocity([0, 0, 0], [0, math.inf, 0]), "qd"),
    (lambda: k.DHParams.paper(d1=math.inf), "d1"),
    (lambda: k.ikine([0, 0, 0], [0, 0, 0]), "direction"),
    (lambda: k.ikine([1, 0, 0], [0, math.nan, 0]), "vehicle_rpy"),
    (lambda: k.ikine([1, 0, 0], [0, 0, 0], keyhole_elevation=RAD(40)), "keyhole_elevation"),
    (lambda: k.ikine([1, 0, 1], [0, 0, 0], azimuth_hold=math.nan), "azimuth_hold"),
    (lambda: k.ikine([1, 0, 0], [0, 0, 0], k.DHParams(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))), "dh"),
    (lambda: k.look_angles(2.0, 0.0, 0.0, 0.0), "lat"),
    (lambda: k.look_angles(0.5, 0.0, math.nan, 0.0), "alt"),
    (lambda: k.pointing_error([0, 0, 0], [1, 0, 0]), "boresight_vec"),
    (lambda: k.rpy(np.eye(2)), "T"),
])
def test_bad_input_raises_parameter_error_naming_it(call, name):
    with pytest.raises(ParameterError, match=name):
        call()


def test_the_elevation_axis_in_the_dish_frame_is_the_chains_z2():
    """``elevation_axis`` (closed form from α₃) against the chain: frame 2's z seen from the dish
    frame, at random joint angles."""
    from workbench.models.kinematics import elevation_axis, joint_frames

    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, (20, 3)):
        frames = joint_frames(q)
        z2_in_dish = frames[3, :3, :3].T @ frames[2, :3, 2]
        np.testing.assert_allclose(z2_in_dish, elevation_axis(), atol=1e-12)
