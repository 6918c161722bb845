"""Joint refinement pieces: distance maps, orientation, projection Jacobian, the refinement, the
self-check, and the tube capture generator."""

import numpy as np
import pytest

from cablekit.camera import Camera
from cablekit.detect.spline import BSplineCurve, fit_bspline
from cablekit.multiview.distance import centreline_distance_map
from cablekit.multiview.metrics import shape_error
from cablekit.multiview.orientation import orient_curves_consistently, tangent_agreement
from cablekit.multiview.pipeline import detect_views, reconstruct
from cablekit.multiview.projection import PinholeViews
from cablekit.multiview.refine import RefineConfig, ViewData, _problem, curve_tips
from cablekit.multiview.selfcheck import self_check
from cablekit.multiview.study import meets_target, tube_scene_row
from cablekit.multiview.synthetic import (
    TubeCaptureConfig,
    render_mask,
    trajectory_poses,
    tube_capture,
    tube_curve,
)
from cablekit.multiview.trajectory import look_at

CAM = Camera.from_intrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)


def test_signed_distance_map_is_exact_between_pixels():
    line = np.column_stack([np.linspace(20.0, 300.0, 50), np.full(50, 100.3)])
    dmap = centreline_distance_map(line, (640, 480))
    d, grad, obs = dmap.sample(np.array([[50.0, 102.0], [150.25, 99.05], [160.0, 130.0]]))
    # left of the direction of travel (+u) in image coordinates (v down) is +v
    np.testing.assert_allclose(d[:2], [1.7, -1.25], atol=1e-9)
    np.testing.assert_allclose(grad[:2], [[0.0, 1.0], [0.0, 1.0]], atol=1e-9)
    assert obs.tolist() == [True, True, False]  # 29.7 px away: outside the band


def test_distance_map_of_a_curve_thrown_far_off_stays_image_sized():
    # a 2D spline overshooting by 80 000 px (a bad mask) once asked for an 18 GiB raster
    line = np.column_stack([np.linspace(100.0, 80000.0, 400), np.linspace(200.0, 30000.0, 400)])
    dmap = centreline_distance_map(line, (640, 480), margin=12.0)
    assert dmap.values.shape[0] <= 480 + 25 and dmap.values.shape[1] <= 640 + 25
    # still exact near the part inside the image: 5 px off the line along its normal
    on_line = np.array([300.0, 200.0 + 200.0 * 29800 / 79900])
    normal = np.array([29800.0, -79900.0]) / np.hypot(29800.0, 79900.0)
    d, _, obs = dmap.sample((on_line + 5 * normal)[None])
    assert obs[0] and abs(abs(d[0]) - 5.0) < 1e-6
    far = centreline_distance_map(line + 1e5, (640, 480))
    assert not far.sample(np.array([[320.0, 240.0]]))[2][0]


def test_orientation_flips_reversed_views_and_reports_agreement():
    t = np.linspace(0, 1, 40)
    base = np.column_stack([100 + 300 * t, 200 + 60 * np.sin(2 * np.pi * t)])
    curves = [fit_bspline(base + np.array([15.0 * k, 2.0 * k]), n_control=10) for k in range(5)]
    flipped = [c.reversed() if k in (1, 4) else c for k, c in enumerate(curves)]
    out = orient_curves_consistently(flipped, reference=2)
    assert out.reversed.tolist() == [False, True, False, False, True]
    assert out.oriented.all() and out.agreement.min() > 0.9
    for k in range(5):
        np.testing.assert_allclose(out.curves[k](0.3), curves[k](0.3), atol=1e-9)
    assert tangent_agreement(curves[0], curves[0].reversed()) < -0.9


def test_projection_jacobian_matches_finite_differences():
    poses = trajectory_poses("circular", 3, TubeCaptureConfig())
    views = PinholeViews.from_cameras([CAM.with_pose(T) for T in poses])
    X = np.array([[0.01, -0.02, 0.01], [0.05, 0.03, 0.02]])
    uv, J, _ = views.project(X)
    for i, cam in enumerate([CAM.with_pose(T) for T in poses]):
        np.testing.assert_allclose(uv[i], cam.project(X)[0], atol=1e-9)
    h = 1e-7
    for k in range(3):
        dX = np.zeros(3)
        dX[k] = h
        num = (views.project(X + dX)[0] - views.project(X - dX)[0]) / (2 * h)
        np.testing.assert_allclose(J[..., k], num, rtol=1e-5, atol=1e-3)


def _tube_views(kind, traj, n, seed):
    cfg = TubeCaptureConfig()
    curve = tube_curve(kind, np.random.default_rng(seed))
    cap = tube_capture(curve, trajectory_poses(traj, n, cfg), cfg)
    return cap, curve


def test_refinement_jacobian_is_the_analytic_derivative():
    cap, curve = _tube_views("s_bend", "linear", 3, 7)
    views = PinholeViews.from_cameras(cap.cameras)
    data = []
    for cam in cap.cameras:
        px = cam.project(curve)[0]
        data.append(
            ViewData(centreline_distance_map(px, (640, 480)), px, curve_tips(px, (640, 480), 3))
        )
    start = fit_bspline(curve[::10] + np.array([0.0, 0.0005, 0.001]), n_control=12)
    problem, P0 = _problem(start, views, data, RefineConfig(n_control=12))
    x = P0.ravel()
    J = problem.jacobian(x)
    n_data = 3 * problem.cfg.n_eval
    n_cov = 3 * problem.cfg.n_coverage * 2
    h = 1e-7
    for k in (0, 7, 20, 35):
        e = np.zeros_like(x)
        e[k] = h
        plus = problem._evaluate((x + e).reshape(-1, 3))[0]
        minus = problem._evaluate((x - e).reshape(-1, 3))[0]
        num = (plus - minus) / (2 * h)
        scale = np.abs(J[:, k]).max()
        # data term (basis x distance gradient x projection): exact but where a sample
        # crosses a pixel edge of the bilinear map
        ok = np.abs(num[:n_data] - J[:n_data, k]) <= 1e-3 * scale + 1e-2
        assert ok.mean() > 0.95
        # ends and bending: exact
        np.testing.assert_allclose(
            J[n_data + n_cov :, k], num[n_data + n_cov :], atol=1e-4 * scale + 1e-3
        )


@pytest.mark.parametrize(("traj", "n", "seed"), [("linear", 3, 31), ("circular", 2, 32)])
def test_joint_reconstruction_of_unseen_tubes_is_sub_millimetre(traj, n, seed):
    cap, curve = _tube_views("s_bend", traj, n, seed)
    models = detect_views([None] * n, cap.masks)
    result = reconstruct(cap.cameras, models, masks=cap.masks)
    err = shape_error(result.estimate.spline, curve, tolerance=0.002)
    assert err.mean < 1e-3 and err.coverage >= 0.95
    if traj == "circular":  # 3 views along an S-bend leave stretches weakly constrained
        assert result.check.confidence in ("high", "medium")
    assert all(v.coverage > 0.95 and v.chamfer_px < 1.0 for v in result.check.views)


def test_self_check_flags_a_wrong_shape_and_passes_the_right_one():
    cap, curve = _tube_views("s_bend", "circular", 3, 33)
    curves = [cam.project(curve)[0] for cam in cap.cameras]
    right = fit_bspline(curve, n_control=20)
    good = self_check(cap.cameras, [0, 1, 2], right, curves, cap.masks)
    assert good.confidence == "high" and not good.warnings
    # the same curve lifted by 1 cm in the middle: off in every view
    lifted = curve + np.exp(-((np.linspace(-1, 1, len(curve)) / 0.3) ** 2))[:, None] * [0, 0, 0.01]
    bad = self_check(cap.cameras, [0, 1, 2], fit_bspline(lifted, n_control=20), curves, cap.masks)
    assert bad.confidence == "low" and any("disagree" in w for w in bad.warnings)
    assert max(v.chamfer_px for v in bad.views) > 1.5


def test_self_check_flags_a_cable_along_the_baseline_seen_twice():
    row = tube_scene_row("baseline", "linear", 2, seed=34)
    assert row["flagged"] and row["confidence"] == "low"
    assert any("poorly constrained" in w for w in row["warnings"])


def test_self_check_flags_a_loop_missed_by_a_millimetre():
    # tuning capture: 5 views of the 3D loop along the linear baseline, 1.1 mm mean and only
    # about 80 % within 2 mm; one view's chamfer (0.84 px) exceeds the calibrated 0.6 px
    # (a met target stays <= 0.3 px with rendered masks)
    row = tube_scene_row("loop3d", "linear", 5, seed=100)
    assert not row["meets_target"] and row["within_2mm"] < 0.9
    assert row["flagged"] and row["confidence"] == "low"
    assert any("disagree" in w for w in row["warnings"])


def test_meets_target():
    assert meets_target(2, 2.9, 0.1) and not meets_target(2, 3.1, 1.0)
    assert meets_target(15, 0.9, 0.96) and not meets_target(15, 0.9, 0.90)


def test_rendered_tube_has_the_expected_width_and_length():
    cam = CAM.with_pose(look_at([0, 0, 0.3], [0, 0, 0], [0, 1, 0]))
    line = np.column_stack([np.linspace(-0.05, 0.05, 200), np.zeros(200), np.zeros(200)])
    mask = render_mask(cam, line, TubeCaptureConfig())
    # 10 cm + two 4 mm caps at 2 px/mm, 8 mm wide = 16 px (the caps round off a little)
    width = mask[:, 320].sum()
    length = mask[240].sum()
    assert width == 16
    assert abs(length - 216) <= 1
    area = mask.sum()
    assert abs(area - (200 * 16 + np.pi * 8**2)) < 40


def test_spline_behind_the_cameras_is_not_confident():
    cap, curve = _tube_views("s_bend", "linear", 3, 35)
    curves = [cam.project(curve)[0] for cam in cap.cameras]
    above = BSplineCurve.from_dict(
        fit_bspline(curve + np.array([0.0, 0.0, 0.5]), n_control=12).to_dict()
    )
    check = self_check(cap.cameras, [0, 1, 2], above, curves, cap.masks)
    assert check.confidence == "low"
