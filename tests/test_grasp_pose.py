"""Tests of cablekit.grasp.pose: geometric median, segment pose from depth."""

import numpy as np
import pytest

from cablekit.camera import Camera
from cablekit.errors import InputError
from cablekit.grasp.pose import (
    SegmentPoseConfig,
    axis_angle_to_image_plane,
    geometric_median,
    principal_axis,
    segment_pose,
)


def _objective(points, y):
    return np.linalg.norm(points - y, axis=1).sum()


def test_geometric_median_ignores_outliers():
    rng = np.random.default_rng(1)
    inliers = rng.normal([0.1, -0.2, 0.6], 0.002, size=(200, 3))
    outliers = rng.normal([2.0, 2.0, 3.0], 0.1, size=(40, 3))
    pts = np.vstack([inliers, outliers])
    med = geometric_median(pts)
    assert np.linalg.norm(med - [0.1, -0.2, 0.6]) < 0.002
    # the mean is dragged ~0.5 m away; the median is the optimum of the L1 objective
    assert np.linalg.norm(pts.mean(axis=0) - [0.1, -0.2, 0.6]) > 0.4
    for step in ([1e-4, 0, 0], [0, -1e-4, 0], [0, 0, 1e-4]):
        assert _objective(pts, med) <= _objective(pts, med + np.array(step))


def test_geometric_median_start_on_data_point_that_is_the_median():
    # the origin holds 2 of 4 points: ||R|| = sqrt(2) <= eta = 2, so it is the median
    pts = np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    med = geometric_median(pts, start=np.zeros(3))
    assert np.allclose(med, 0.0, atol=1e-12)
    assert np.all(np.isfinite(med))


def test_geometric_median_start_on_data_point_that_is_not_the_median():
    # five points on a square plus its centre; start on a corner (zero distance to it)
    pts = np.array([[0, 0], [2, 0], [0, 2], [2, 2], [1, 1]], dtype=float)
    med = geometric_median(pts, start=np.array([0.0, 0.0]))
    assert np.allclose(med, [1.0, 1.0], atol=1e-5)
    # collinear points with the default start (coordinate-wise median) on a data point
    line = np.array([[0.0], [1.0], [2.0], [10.0], [11.0]])
    assert geometric_median(line)[0] == pytest.approx(2.0, abs=1e-9)


def test_geometric_median_rejects_empty_input():
    with pytest.raises(InputError, match="points"):
        geometric_median(np.zeros((0, 3)))


def test_principal_axis_sign_and_direction():
    t = np.linspace(-1, 1, 50)
    pts = np.column_stack([t * 0.6, -t * 0.8, np.zeros_like(t)])
    axis = principal_axis(pts)
    assert np.allclose(axis, [-0.6, 0.8, 0.0], atol=1e-9)


def _render_cylinder(camera, p0, direction, radius, half_length, background_z):
    """Depth image and mask of a finite cylinder in front of a fronto-parallel plane."""
    grid = camera.pixel_grid().reshape(-1, 2)
    d = np.column_stack([camera.normalized_coordinates(grid), np.ones(len(grid))])
    a = direction / np.linalg.norm(direction)
    # ray x = s d; distance to axis = radius: |(s d - p0) x a|^2 = r^2
    dxa = np.cross(d, a)
    pxa = np.cross(p0, a)
    qa = (dxa * dxa).sum(1)
    qb = -2 * (dxa * pxa).sum(1)
    qc = (pxa * pxa).sum() - radius**2
    disc = qb * qb - 4 * qa * qc
    hit = disc >= 0
    s = np.full(len(grid), np.inf)
    s[hit] = (-qb[hit] - np.sqrt(disc[hit])) / (2 * qa[hit])
    along = np.where(hit, (np.where(hit, s, 0)[:, None] * d - p0) @ a, np.inf)
    hit &= np.abs(along) <= half_length
    z = np.where(hit, s, background_z)  # d has z = 1, so s is the z-depth
    shape = (camera.height, camera.width)
    return z.reshape(shape).astype(np.float32), hit.reshape(shape)


@pytest.mark.parametrize("tilt_deg", [0.0, 20.0, 40.0])
def test_segment_pose_of_rendered_cylinder(tilt_deg):
    cam = Camera.cmcor_default()
    t = np.radians(tilt_deg)
    direction = np.array([np.cos(t) * 0.8, np.cos(t) * 0.6, np.sin(t)])
    center = np.array([0.03, -0.02, 0.55])
    radius = 0.0015
    depth, mask = _render_cylinder(cam, center, direction, radius, 0.02, 0.62)
    # a few mixed pixels at the boundary read the table behind: robust median + inliers
    rng = np.random.default_rng(3)
    assert mask.sum() > 100
    pose = segment_pose(mask, depth, cam, rng)
    assert pose is not None and pose.n_points == min(500, int(mask.sum()))
    angle = np.degrees(np.arccos(min(1.0, abs(pose.axis @ direction) / np.linalg.norm(direction))))
    assert angle < 2.0
    assert np.linalg.norm(pose.center - center) < 0.002
    assert axis_angle_to_image_plane(pose.axis, cam) == pytest.approx(tilt_deg, abs=2.0)


def test_segment_pose_robust_to_flying_depth_pixels():
    cam = Camera.cmcor_default()
    direction = np.array([1.0, 0.2, 0.1])
    depth, mask = _render_cylinder(cam, np.array([0.0, 0.0, 0.5]), direction, 0.003, 0.02, 0.70)
    clean = segment_pose(mask, depth, cam, np.random.default_rng(0))
    # a tenth of the segment's pixels read the table 0.2 m behind (mixed/flying pixels)
    rows, cols = np.nonzero(mask)
    bad = np.random.default_rng(5).random(rows.size) < 0.10
    noisy = depth.copy()
    noisy[rows[bad], cols[bad]] = 0.70
    pose = segment_pose(mask, noisy, cam, np.random.default_rng(0))
    assert np.degrees(np.arccos(abs(pose.axis @ clean.axis))) < 2.0
    assert np.linalg.norm(pose.center - clean.center) < 0.002
    # the mean of the same pixels' depths lies centimetres behind the cable
    assert noisy[mask].mean() - clean.center[2] > 0.015


def test_segment_pose_none_with_too_few_depth_points():
    cam = Camera.from_intrinsics(300, 300, 49.5, 49.5, 100, 100)
    mask = np.zeros((100, 100), bool)
    mask[40:44, 20:80] = True  # 240 pixels
    depth = np.zeros((100, 100), np.float32)
    depth[40:44, 20:27] = 0.5  # 28 valid depth points < 30
    depth[41, 30] = np.nan
    assert segment_pose(mask, depth, cam, np.random.default_rng(0)) is None
    depth[40:44, 27] = 0.5  # 32 valid points
    pose = segment_pose(mask, depth, cam, np.random.default_rng(0))
    assert pose is not None and pose.n_points == 32
    strict = SegmentPoseConfig(min_points=33)
    assert segment_pose(mask, depth, cam, np.random.default_rng(0), strict) is None


def test_segment_pose_subsamples_reproducibly():
    cam = Camera.from_intrinsics(300, 300, 99.5, 99.5, 200, 200)
    mask = np.zeros((200, 200), bool)
    mask[98:102, 10:190] = True  # 720 pixels
    depth = np.full((200, 200), 0.6, np.float32)
    a = segment_pose(mask, depth, cam, np.random.default_rng(7))
    b = segment_pose(mask, depth, cam, np.random.default_rng(7))
    assert a.n_points == 500
    assert np.array_equal(a.center, b.center) and np.array_equal(a.axis, b.axis)
    assert np.allclose(a.axis, [1, 0, 0], atol=0.01)
    with pytest.raises(InputError, match="mask, depth"):
        segment_pose(mask, depth[:10], cam, np.random.default_rng(0))


def test_axis_angle_to_image_plane_uses_camera_pose():
    cam = Camera.from_intrinsics(300, 300, 49.5, 49.5, 100, 100)
    assert axis_angle_to_image_plane(np.array([1.0, 0, 0]), cam) == pytest.approx(0.0)
    assert axis_angle_to_image_plane(np.array([0, 0, -2.0]), cam) == pytest.approx(90.0)
    # a camera rotated 90 degrees about x looks along world -y
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    assert axis_angle_to_image_plane(np.array([0, 1.0, 0]), cam.with_pose(T)) == pytest.approx(90.0)
    assert axis_angle_to_image_plane(np.array([0, 1.0, 1.0]), cam.with_pose(T)) == pytest.approx(
        45.0
    )
