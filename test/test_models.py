"""Built-in models: files match their definitions, singularities lie where theory says."""

import math

import numpy as np
import pytest
from singular_filter.core.errors import ModelError
from singular_filter.core.kinematics import ArmKinematics
from singular_filter.core.models import BUILTIN_MODELS, builtin_urdf_path
from singular_filter.core.models.dh import dh_forward, puma560_urdf, PUMA_DH, PUMA_LIMITS
from singular_filter.core.task_space import TaskSpace

A2, D2 = PUMA_DH[1].a, PUMA_DH[1].d
A3, D4 = PUMA_DH[2].a, PUMA_DH[3].d
# Elbow fully extended: Rz(theta3) (a3, -d4) points along x2, i.e. the wrist centre lies on
# the line of link 2 beyond the elbow (92.6 deg for Table I, not 0: a3 != 0 and alpha3 = 90).
THETA3_EXTENDED = math.atan2(D4, A3)


@pytest.fixture(scope='module')
def puma():
    return ArmKinematics.from_builtin('puma560')


@pytest.fixture(scope='module')
def planar():
    return ArmKinematics.from_builtin('planar_2link')


def sigma_min(J):
    return np.linalg.svd(J, compute_uv=False)[-1]


def wrist_centre(q):
    """Origin of DH frame 4 (= 5): where the three wrist axes meet."""
    return dh_forward(PUMA_DH[:4], q[:4])[:3, 3]


def shoulder_theta2(theta3):
    """
    theta2 that puts the wrist centre in the plane of axes 1 and 2, for a given theta3.

    In frame 1 the wrist centre is (x1, y1, d2) with x1 = A cos(theta2) + B sin(theta2),
    A = a2 + a3 cos(theta3) + d4 sin(theta3), B = d4 cos(theta3) - a3 sin(theta3).
    Axis 1 is the line x1 = z1 = 0, so the horizontal distance from axis 1 is
    sqrt(x1^2 + d2^2) >= |d2|; its minimum x1 = 0 is theta2 = atan2(-A, B).
    """
    A = A2 + A3 * math.cos(theta3) + D4 * math.sin(theta3)
    B = D4 * math.cos(theta3) - A3 * math.sin(theta3)
    return math.atan2(-A, B)


def nonsingular_samples(rng, count):
    """Random PUMA configurations far (in every sense used below) from the three singularities."""
    out = []
    while len(out) < count:
        q = rng.uniform(PUMA_LIMITS_LOWER, PUMA_LIMITS_UPPER)
        q[4] = rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 1.3)
        if abs(q[2] - THETA3_EXTENDED) < 0.6 or abs(q[2] - THETA3_EXTENDED + math.pi) < 0.6:
            continue
        wc = wrist_centre(q)
        if math.hypot(wc[0], wc[1]) < abs(D2) + 0.15:
            continue
        out.append(q)
    return out


PUMA_LIMITS_LOWER = np.array([lim.lower for lim in PUMA_LIMITS])
PUMA_LIMITS_UPPER = np.array([lim.upper for lim in PUMA_LIMITS])


def test_builtin_names_resolve_to_existing_files():
    """Every BUILTIN_MODELS entry names a URDF file that exists beside the package."""
    for name in BUILTIN_MODELS:
        assert builtin_urdf_path(name).is_file()
    with pytest.raises(ModelError, match='puma560'):
        builtin_urdf_path('puma')


def test_stored_puma_urdf_equals_generated():
    """The shipped puma560.urdf is exactly dh_to_urdf(PUMA_DH, ...), not hand-edited."""
    assert builtin_urdf_path('puma560').read_text(encoding='utf-8') == puma560_urdf()


def test_puma_forward_matches_dh_product(puma):
    """URDF/Pinocchio tip pose equals the direct product of the Table I DH matrices."""
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 6)
        R, p = puma.forward(q)
        T = dh_forward(PUMA_DH, q)
        np.testing.assert_allclose(R, T[:3, :3], atol=1e-12)
        np.testing.assert_allclose(p, T[:3, 3], atol=1e-12)


def test_puma_frame_positions_are_dh_frame_origins(puma):
    """Joint i's frame origin is DH frame i-1's origin; the last row is the tool origin."""
    q = np.random.default_rng(2).uniform(-2, 2, 6)
    pts = puma.frame_positions(q)
    assert pts.shape == (7, 3)
    for i in range(6):
        np.testing.assert_allclose(pts[i], dh_forward(PUMA_DH[:i], q[:i])[:3, 3], atol=1e-12)
    np.testing.assert_allclose(pts[6], dh_forward(PUMA_DH, q)[:3, 3], atol=1e-12)


def test_puma_limits_cover_the_singular_configurations(puma):
    """The PUMA ranges contain theta5 = 0 with both signs, and the elbow extension angle."""
    assert puma.lower[4] < 0.0 < puma.upper[4]
    assert puma.lower[2] < THETA3_EXTENDED < puma.upper[2]
    assert np.all(puma.velocity_limits > 0) and np.all(np.isfinite(puma.velocity_limits))
    np.testing.assert_allclose(puma.lower, PUMA_LIMITS_LOWER)
    np.testing.assert_allclose(puma.upper, PUMA_LIMITS_UPPER)


def test_puma_wrist_singularity_at_theta5_zero(puma):
    """theta5 = 0 aligns axes 4 and 6: sigma_min of the 6x6 Jacobian is 0, > 0 at theta5 = 0.2."""
    for q in nonsingular_samples(np.random.default_rng(3), 10):
        q[4] = 0.0
        assert sigma_min(puma.jacobian(q)) < 1e-12
        q[4] = 0.2
        assert sigma_min(puma.jacobian(q)) > 1e-3


def test_puma_elbow_singularity_at_full_extension(puma):
    """Wrist centre on the line of link 2 (theta3 = atan2(d4, a3)): the Jacobian loses rank."""
    for q in nonsingular_samples(np.random.default_rng(4), 10):
        q[2] = THETA3_EXTENDED
        # Independent check of the angle: fully extended, the wrist centre is at the largest
        # distance a2 + sqrt(a3^2 + d4^2) from the shoulder (frame 1's origin) in the arm plane.
        wc_in_1 = np.linalg.solve(dh_forward(PUMA_DH[:1], q[:1]), np.append(wrist_centre(q), 1))
        np.testing.assert_allclose(
            math.hypot(wc_in_1[0], wc_in_1[1]), A2 + math.hypot(A3, D4), atol=1e-12
        )
        assert sigma_min(puma.jacobian(q)) < 1e-12
        q[2] = THETA3_EXTENDED - 0.2
        assert sigma_min(puma.jacobian(q)) > 1e-3


def test_puma_shoulder_singularity_wrist_centre_in_plane_of_axes_1_and_2(puma):
    """
    Shoulder singularity of Table I (offset d2 = 0.149 m).

    The wrist centre can never reach axis 1: its horizontal distance from that axis is at
    least |d2| (see shoulder_theta2). "Wrist centre on the axis of the shoulder" therefore
    means this minimum, where the wrist centre lies in the plane spanned by axes 1 and 2;
    there joints 1-3 all move the wrist centre within the vertical plane of the arm, and the
    horizontal direction along the offset (toward/away from the base axis) is lost.
    """
    for q in nonsingular_samples(np.random.default_rng(5), 10):
        q[1] = shoulder_theta2(q[2])
        wc = wrist_centre(q)
        np.testing.assert_allclose(math.hypot(wc[0], wc[1]), abs(D2), atol=1e-12)
        U, s, _ = np.linalg.svd(puma.jacobian(q))
        assert s[-1] < 1e-12
        lost_linear = U[:3, -1] / np.linalg.norm(U[:3, -1])
        toward_base_axis = np.array([wc[0], wc[1], 0.0]) / abs(D2)
        assert abs(lost_linear @ toward_base_axis) == pytest.approx(1.0, abs=1e-9)
        q[1] += 0.2
        assert sigma_min(puma.jacobian(q)) > 1e-3


def test_planar_reach_and_zero_pose(planar):
    """Straight arm reaches 2.10 m along base x; link lengths are 1.10 m and 1.00 m."""
    R, p = planar.forward([0.0, 0.0])
    np.testing.assert_allclose(p, [2.10, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(R, np.eye(3), atol=1e-12)
    pts = planar.frame_positions([0.0, math.pi / 2])
    np.testing.assert_allclose(pts, [[0, 0, 0], [1.10, 0, 0], [1.10, 1.00, 0]], atol=1e-12)
    assert planar.joint_names == ('joint1', 'joint2')
    np.testing.assert_allclose(planar.lower, [-2 * math.pi] * 2)
    np.testing.assert_allclose(planar.upper, [2 * math.pi] * 2)
    np.testing.assert_allclose(planar.velocity_limits, [3.0, 3.0])


def test_planar_singular_at_elbow_straight_and_folded(planar):
    """The [vx, vy] Jacobian is singular at theta2 = 0, +-pi; |det| = l1 l2 |sin theta2|."""
    task = TaskSpace.parse('vx,vy')
    for theta1 in np.linspace(-3, 3, 7):
        for theta2 in (0.0, math.pi, -math.pi):
            assert sigma_min(task.select(planar.jacobian([theta1, theta2]))) < 1e-12
        for theta2 in (0.3, 2.0, -1.0):
            J = task.select(planar.jacobian([theta1, theta2]))
            # |det J| = l1 l2 |sin theta2| for the planar two-link arm.
            assert abs(np.linalg.det(J)) == pytest.approx(1.10 * 1.00 * abs(math.sin(theta2)))
            assert sigma_min(J) > 0.1
