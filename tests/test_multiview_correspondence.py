"""Correspondence across views: the paper's same parameters vs epipolar matching with rejection."""

import numpy as np
import pytest

from cablekit.camera import Camera
from cablekit.detect.spline import fit_bspline
from cablekit.errors import InputError
from cablekit.multiview.correspondence import (
    View,
    epipolar_correspondences,
    essential_matrix,
    orient_curves,
)
from cablekit.multiview.metrics import shape_error
from cablekit.multiview.shape import ShapeConfig, estimate_shape
from cablekit.multiview.trajectory import (
    CircularTrajectory,
    LinearTrajectory,
    look_at,
    rotation_about_axis,
)

CAM = Camera.from_intrinsics(610.0, 610.0, 319.5, 239.5, 640, 480)
REF = look_at([0, 0, 0.48], [0, 0, 0.18], [0, 1, 0])


def cable(n: int = 400) -> np.ndarray:
    s = np.linspace(-0.11, 0.11, n)
    return np.column_stack(
        [s, 0.02 * np.cos(np.pi * s / 0.22), 0.2 - 0.035 * np.cos(np.pi * s / 0.22)]
    )


def views_of(poses: np.ndarray, truth: np.ndarray, crop=None, noise: float = 0.0, seed: int = 0):
    rng = np.random.default_rng(seed)
    out = []
    for i, T in enumerate(poses):
        cam = CAM.with_pose(T)
        uv, _ = cam.project(truth)
        keep = cam.in_image(uv)
        if crop is not None:
            keep &= crop(i, uv)
        uv = uv[keep] + rng.normal(0, noise, (keep.sum(), 2))
        out.append(View(cam, fit_bspline(uv, n_control=12)))
    return out


def test_essential_matrix_maps_points_to_their_epipolar_lines():
    a = CAM.with_pose(REF)
    b = CAM.with_pose(LinearTrajectory(REF).poses(2)[1])
    x = cable(7)
    xa = np.column_stack([a.normalized_coordinates(a.project(x)[0]), np.ones(7)])
    xb = np.column_stack([b.normalized_coordinates(b.project(x)[0]), np.ones(7)])
    np.testing.assert_allclose(
        np.einsum("ni,ij,nj->n", xb, essential_matrix(a, b), xa), 0, atol=1e-12
    )


def test_epipolar_matches_are_the_true_projections():
    truth = cable()
    views = views_of(LinearTrajectory(REF).poses(5), truth)
    obs = epipolar_correspondences(views, 20, reference=2)
    # every match of sample j projects from the same 3D point: triangulate and compare
    est = estimate_shape(views, ShapeConfig(n_samples=20))
    assert np.isfinite(obs).all()
    err = shape_error(est.spline, truth)
    assert err.mean < 2e-5 and err.maximum < 1e-4
    assert est.summary.maximum < 0.05


def test_orient_curves_reverses_against_the_reference():
    views = views_of(LinearTrajectory(REF).poses(3), cable())
    flipped = [views[0], View(views[1].camera, views[1].curve.reversed()), views[2]]
    oriented = orient_curves(flipped, 0)
    np.testing.assert_allclose(oriented[1].curve(0.0), views[1].curve(0.0), atol=1e-9)


def test_truncated_views_break_same_parameter_but_not_epipolar():
    truth = cable()
    poses = LinearTrajectory(REF).poses(9)

    def crop(i, uv):  # view i loses a different stretch of the cable's left end
        return uv[:, 0] > 40 + 25 * i

    views = views_of(poses, truth, crop=crop, noise=0.1)
    paper = estimate_shape(views, ShapeConfig(correspondence="same_parameter", refine=False))
    ours = estimate_shape(views, ShapeConfig(correspondence="epipolar"))
    e_paper = shape_error(paper.spline, truth)
    e_ours = shape_error(ours.spline, truth)
    assert e_paper.mean > 1e-3  # millimetres off: samples do not correspond
    assert paper.summary.mean > 2.0
    # the joint refinement also reconstructs the stretch only the least truncated
    # views show (coverage), less precisely than the rest
    assert e_ours.mean < 0.25e-3
    assert e_ours.coverage > e_paper.coverage
    assert ours.summary.mean < 0.3
    # samples the truncated views do not see are simply not observed there
    assert (~np.isfinite(ours.observations).all(axis=2)).sum() > 0


def test_miscalibrated_view_is_rejected_at_2px():
    truth = cable()
    poses = LinearTrajectory(REF).poses(7)
    # the robot's idea of view 5 is tilted by half a degree (~5 px in the image)
    wrong = poses[5] @ rotation_about_axis(np.zeros(3), [1.0, 0.0, 0.0], np.deg2rad(0.5))
    views = views_of(poses, truth, noise=0.05)
    views[5] = View(CAM.with_pose(wrong), views[5].curve)
    est = estimate_shape(views, ShapeConfig())
    assert not est.views_kept[5]
    assert est.views_kept.sum() == 6
    assert shape_error(est.spline, truth).mean < 0.1e-3


def test_circular_trajectory_reconstructs_within_tenth_of_a_mm():
    truth = cable()
    traj = CircularTrajectory(REF, axis_point=[0, 0, 0.18])
    views = views_of(traj.poses(5), truth, noise=0.2)
    for mode in ("epipolar", "same_parameter"):
        est = estimate_shape(views, ShapeConfig(correspondence=mode))
        assert shape_error(est.spline, truth).mean < 0.3e-3, mode
    est = estimate_shape(views, ShapeConfig())
    assert shape_error(est.spline, truth).mean < 0.1e-3
    assert abs(est.grasp.position[0]) < 2e-3  # the middle of a symmetric cable


def test_shape_config_is_validated():
    with pytest.raises(InputError, match="correspondence"):
        ShapeConfig(correspondence="nearest")
    with pytest.raises(InputError, match="at least 2 views"):
        estimate_shape(views_of(LinearTrajectory(REF).poses(2), cable())[:1])


def test_lens_distortion_is_undone_before_triangulation():
    truth = cable()
    lens = Camera(CAM.K, 640, 480, distortion=[-0.2, 0.05, 0.001, -0.001, 0.0])
    views = []
    for T in LinearTrajectory(REF).poses(5):
        cam = lens.with_pose(T)
        uv, _ = cam.project(truth)  # distorted pixels, as a real lens shows them
        views.append(View(cam, fit_bspline(uv[cam.in_image(uv)], n_control=14)))
    est = estimate_shape(views, ShapeConfig())
    assert shape_error(est.spline, truth).mean < 20e-6
    assert est.summary.mean < 0.05
    # the same pixels taken as distortion-free are millimetres off
    ideal = [View(CAM.with_pose(v.camera.world_T_camera), v.curve) for v in views]
    assert shape_error(estimate_shape(ideal, ShapeConfig()).spline, truth).mean > 0.5e-3
