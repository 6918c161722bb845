"""Multi-view geometry: trajectories, rays, nearest-point triangulation, 3D spline, reprojection."""

import numpy as np
import pytest
from multiview_oracle import nearest_point_loop

from cablekit.camera import Camera
from cablekit.detect.spline import BSplineCurve, basis_matrix, clamped_uniform_knots, fit_bspline
from cablekit.errors import InputError
from cablekit.multiview.grasp import grasp_from_spline
from cablekit.multiview.reprojection import (
    distance_to_polyline,
    reprojection_errors,
    summarize_errors,
)
from cablekit.multiview.trajectory import (
    CircularTrajectory,
    LinearTrajectory,
    interpolate_poses,
    look_at,
    matrix_from_quaternion,
    quaternion_from_matrix,
    rotation_about_axis,
    slerp,
)
from cablekit.multiview.triangulate import (
    nearest_points,
    nearest_points_or_nan,
    view_rays,
)


def camera() -> Camera:
    return Camera.from_intrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)


def sagging_curve(n: int = 200) -> np.ndarray:
    s = np.linspace(-0.1, 0.1, n)
    return np.column_stack([s, 0.01 * np.sin(15 * s), 0.3 - 0.04 * (1 - (s / 0.1) ** 2)])


# --- trajectories -----------------------------------------------------------------------


def test_slerp_endpoints_midpoint_and_unit_norm():
    q0 = quaternion_from_matrix(np.eye(3))
    q1 = quaternion_from_matrix(rotation_about_axis(np.zeros(3), [0, 0, 1], np.pi / 2)[:3, :3])
    q = slerp(q0, q1, np.linspace(0, 1, 7))
    np.testing.assert_allclose(q[0], q0, atol=1e-12)
    np.testing.assert_allclose(q[-1], q1, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    # half way is a 45 degree rotation about z
    R = matrix_from_quaternion(slerp(q0, q1, [0.5])[0])
    c = np.cos(np.pi / 4)
    np.testing.assert_allclose(R[:2, :2], [[c, -c], [c, c]], atol=1e-12)


def test_slerp_takes_the_short_arc():
    q0 = np.array([1.0, 0, 0, 0])
    q1 = -quaternion_from_matrix(rotation_about_axis(np.zeros(3), [1, 0, 0], 0.2)[:3, :3])
    mid = matrix_from_quaternion(slerp(q0, q1, [0.5])[0])
    np.testing.assert_allclose(
        mid, rotation_about_axis(np.zeros(3), [1, 0, 0], 0.1)[:3, :3], atol=1e-12
    )


def test_interpolate_poses_linear_position_and_endpoints():
    T0 = look_at([0, -0.05, 0.6], [0, -0.05, 0.3], [0, 1, 0])
    T1 = rotation_about_axis([0, 0, 0.3], [1, 0, 0], 0.5) @ T0
    poses = interpolate_poses(T0, T1, 5)
    np.testing.assert_allclose(poses[0], T0, atol=1e-12)
    np.testing.assert_allclose(poses[-1], T1, atol=1e-12)
    np.testing.assert_allclose(poses[2, :3, 3], 0.5 * (T0[:3, 3] + T1[:3, 3]), atol=1e-12)
    for R in poses[:, :3, :3]:
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)


def test_linear_trajectory_10cm_fixed_orientation():
    ref = look_at([0, 0, 0.6], [0, 0, 0.3], [0, 1, 0])
    poses = LinearTrajectory(ref).poses(11)
    np.testing.assert_allclose(poses[-1, :3, 3] - poses[0, :3, 3], [0, 0.1, 0], atol=1e-12)
    np.testing.assert_allclose(
        poses[:, :3, :3], np.broadcast_to(ref[:3, :3], (11, 3, 3)), atol=1e-12
    )


def test_circular_trajectory_keeps_radius_and_sweeps_90_degrees():
    ref = look_at([0, 0, 0.6], [0, 0, 0.3], [0, 1, 0])
    poses = CircularTrajectory(ref, axis_point=[0, 0, 0.3]).poses(9)
    rel = poses[:, :3, 3] - [0, 0, 0.3]
    np.testing.assert_allclose(np.linalg.norm(rel[:, 1:], axis=1), 0.3, atol=1e-12)
    np.testing.assert_allclose(rel[:, 0], 0.0, atol=1e-12)
    a0 = np.arctan2(rel[0, 1], rel[0, 2])
    a1 = np.arctan2(rel[-1, 1], rel[-1, 2])
    assert abs(a1 - a0) == pytest.approx(np.pi / 2)
    # every camera still looks at the axis: its optical axis passes through it
    for T in poses:
        z = T[:3, 2]
        to_axis = np.array([0, 0, 0.3]) - T[:3, 3]
        np.testing.assert_allclose(np.cross(z, to_axis)[0], 0.0, atol=1e-12)
        assert np.linalg.norm(np.cross(z, to_axis)) == pytest.approx(0.0, abs=1e-12)


def test_interpolate_poses_rejects_one_pose():
    with pytest.raises(InputError, match="at least 2"):
        interpolate_poses(np.eye(4), np.eye(4), 1)


# --- rays and triangulation ---------------------------------------------------------------


def test_rays_of_known_pixels():
    cam = camera().with_pose(look_at([0, 0, 1.0], [0, 0, 0], [0, 1, 0]))
    origins, dirs = cam.rays(np.array([[319.5, 239.5], [919.5, 239.5]]))
    np.testing.assert_allclose(origins, [[0, 0, 1.0], [0, 0, 1.0]])
    np.testing.assert_allclose(dirs[0], [0, 0, -1.0], atol=1e-12)
    # 600 px right of the centre with f = 600 px: 45 degrees off the optical axis
    np.testing.assert_allclose(dirs[1], np.array([1.0, 0, -1.0]) / np.sqrt(2), atol=1e-12)


def test_nearest_point_of_intersecting_rays_is_the_intersection():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(30, 3))
    centres = rng.normal(size=(6, 3)) + np.array([0, 0, 5])
    o = np.broadcast_to(centres, (30, 6, 3)).copy()
    d = x[:, None] - o
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    np.testing.assert_allclose(nearest_points(o, d), x, atol=1e-10)
    np.testing.assert_allclose(nearest_point_loop(o, d), x, atol=1e-10)


def test_nearest_point_of_two_skew_lines_is_the_midpoint():
    o = np.array([[[0.0, 0, 0], [0.0, 0, 1]]])
    d = np.array([[[1.0, 0, 0], [0.0, 1, 0]]])
    np.testing.assert_allclose(nearest_points(o, d), [[0, 0, 0.5]], atol=1e-12)


def test_noisy_rays_within_expected_error():
    # camera 0.3 m away, 10 cm baseline, 15 views, 0.3 px pixel noise
    rng = np.random.default_rng(2)
    cam = camera()
    poses = LinearTrajectory(look_at([0, 0, 0.6], [0, 0, 0.3], [0, 1, 0])).poses(15)
    cams = [cam.with_pose(T) for T in poses]
    x = sagging_curve(100)
    px = np.stack([c.project(x)[0] for c in cams]) + rng.normal(0, 0.3, (15, 100, 2))
    est = nearest_points(*view_rays(cams, px))
    err = np.linalg.norm(est - x, axis=1)
    # lateral sigma ~ 0.3 px * 0.3 m / 600 px / sqrt(15) = 0.04 mm; depth ~ 10x that
    assert 0.05e-3 < err.mean() < 0.5e-3
    assert err.max() < 1.5e-3


def test_weights_leave_rays_out():
    o = np.array([[[0.0, 0, 0], [0.0, 0, 1], [5.0, 5, 5]]])
    d = np.array([[[1.0, 0, 0], [0.0, 1, 0], [0.0, 0, 1]]])
    np.testing.assert_allclose(nearest_points(o, d, np.array([[1.0, 1.0, 0.0]])), [[0, 0, 0.5]])
    d[0, 2] = np.nan
    np.testing.assert_allclose(nearest_points(o, d), [[0, 0, 0.5]], atol=1e-12)


def test_parallel_rays_raise_a_clear_error():
    o = np.array([[[0.0, 0, 0], [0.0, 0.001, 0]], [[0.0, 0, 0], [1.0, 0, 0]]])
    d = np.array([[[0.0, 0, 1], [0.0, 0, 1]], [[0.0, 0, 1], [0.0, 1, 0]]])
    with pytest.raises(InputError, match=r"sample 0 .*parallel"):
        nearest_points(o, d)
    out = nearest_points_or_nan(o, d)
    assert np.isnan(out[0]).all()
    assert np.isfinite(out[1]).all()


def test_single_ray_counts_as_parallel():
    with pytest.raises(InputError, match="parallel or fewer than two"):
        nearest_points(np.zeros((1, 1, 3)), np.array([[[0.0, 0, 1]]]))


# --- 3D spline, reprojection, grasp -----------------------------------------------------


def test_spline_fit_reproduces_a_known_spline():
    rng = np.random.default_rng(3)
    knots = clamped_uniform_knots(7)
    truth = BSplineCurve(knots, rng.normal(size=(7, 3)))
    u = np.linspace(0, 1, 60)
    fitted = fit_bspline(truth(u), u, n_control=7)
    np.testing.assert_allclose(fitted.control_points, truth.control_points, atol=1e-9)
    np.testing.assert_allclose(
        fitted(np.linspace(0, 1, 13)), truth(np.linspace(0, 1, 13)), atol=1e-9
    )


def test_basis_matrix_rows_sum_to_one():
    B = basis_matrix(np.linspace(0, 1, 25), clamped_uniform_knots(9))
    assert B.shape == (25, 9)
    np.testing.assert_allclose(B.sum(axis=1), 1.0)


def test_spline_fit_of_sagging_curve_within_ten_micrometres():
    x = sagging_curve(200)
    spline = fit_bspline(x, n_control=10)
    assert distance_to_polyline(spline.sample(300), x).max() < 1e-5


def test_reprojection_of_known_curve_is_exact_without_noise():
    cams = [
        camera().with_pose(T)
        for T in LinearTrajectory(look_at([0, 0, 0.6], [0, 0, 0.3], [0, 1, 0])).poses(4)
    ]
    x = sagging_curve(20)
    obs = np.stack([c.project(x)[0] for c in cams])
    err = reprojection_errors(cams, x, obs)
    assert err.shape == (4, 20)
    assert err.max() < 1e-9
    shifted = obs.copy()
    shifted[1, :, 0] += 3.0
    s = summarize_errors(reprojection_errors(cams, x, shifted))
    assert s.mean == pytest.approx(0.75)
    np.testing.assert_allclose(s.per_view, [0, 3, 0, 0], atol=1e-9)
    assert s.paper_norm == pytest.approx(np.sqrt(20 * 9) / 80)


def test_grasp_at_middle_with_tangent_axis():
    x = np.column_stack([np.linspace(0, 0.2, 50), np.zeros(50), np.full(50, 0.1)])
    g = grasp_from_spline(fit_bspline(x, n_control=5))
    np.testing.assert_allclose(g.position, [0.1, 0, 0.1], atol=1e-9)
    np.testing.assert_allclose(g.axis, [1, 0, 0], atol=1e-9)
    np.testing.assert_allclose(g.pose[:3, 2], [0, 0, -1], atol=1e-9)
    np.testing.assert_allclose(g.pose[:3, :3] @ g.pose[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(g.pose[:3, :3]) == pytest.approx(1.0)


def test_baseline_across_cable_is_perpendicular_to_it_in_the_world():
    from cablekit.multiview.trajectory import baseline_across_cable

    cam = camera().with_pose(look_at([0, 0, 0.6], [0, 0, 0.3], [0, 1, 0]))
    # a cable along world (1, 1, 0) / sqrt(2), seen from above
    s = np.linspace(-0.05, 0.05, 30)
    cable = np.column_stack([s, s, np.full(30, 0.3)])
    d = baseline_across_cable(cam, cam.project(cable)[0])
    np.testing.assert_allclose(abs(d @ [1, 1, 0]), 0.0, atol=1e-9)
    np.testing.assert_allclose(abs(d @ [1, -1, 0]) / np.sqrt(2), 1.0, atol=1e-9)


def test_look_at_keeps_world_up_at_the_top_of_the_image():
    cam = camera().with_pose(look_at([0, 0, 0.6], [0, 0, 0.3], [0, 1, 0]))
    (u0, v0), (u1, v1) = cam.project(np.array([[0, 0, 0.3], [0, 0.05, 0.3]]))[0]
    assert v1 < v0 and u1 == pytest.approx(u0)
    ((u2, _),) = cam.project(np.array([[0.05, 0, 0.3]]))[0]
    assert u2 > u0  # world +x to the right
