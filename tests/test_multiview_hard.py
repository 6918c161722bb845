"""Hard tube scenes of issue 13: a cable crossed by another one, tight bends, the self-check."""

import numpy as np
from scipy import ndimage

from cablekit.detect.bridge import BridgeConfig, chain_components, curve_ends, end_pair_cost
from cablekit.detect.model import CableModelConfig, cable_model_2d
from cablekit.detect.spline import fit_bspline
from cablekit.multiview.study import tube_scene_row


def _band(mask: np.ndarray, points: np.ndarray, half_width: float) -> np.ndarray:
    """``mask`` with the pixels within ``half_width`` of a dense polyline set."""
    seed = np.ones(mask.shape, dtype=bool)
    cells = np.round(points).astype(int)
    seed[cells[:, 1], cells[:, 0]] = False
    return mask | (ndimage.distance_transform_edt(seed) <= half_width)


def _arc(t: np.ndarray) -> np.ndarray:
    return np.column_stack([60 + 400 * t, 200 + 60 * np.sin(np.pi * t)])


def test_a_cable_split_by_a_crossing_cable_is_bridged():
    mask = _band(np.zeros((400, 520), dtype=bool), _arc(np.linspace(0, 1, 4000)), 7.5)
    # a crossing cable (above) hides a slanted 18 px wide stripe of it
    rows, cols = np.mgrid[0:400, 0:520]
    mask &= np.abs((cols - 260) + 0.4 * (rows - 260)) > 9
    assert ndimage.label(mask, structure=np.ones((3, 3)))[1] == 2
    model = cable_model_2d(mask)
    assert len(model.gaps) == 1
    ends = np.sort(model.curve.sample(2)[:, 0])
    np.testing.assert_allclose(ends, [52.5, 467.5], atol=2.0)  # the tips of both pieces
    truth = _arc(np.linspace(0, 1, 2000))
    d = np.linalg.norm(model.curve.sample(3000)[None] - truth[::4, None], axis=2).min(axis=1)
    assert d.max() < 1.0  # every point of the centre line, across the gap too
    plain = cable_model_2d(mask, CableModelConfig(bridge=BridgeConfig(enabled=False)))
    assert plain.gaps == () and np.ptp(plain.curve.sample(50)[:, 0]) < 260


def test_pieces_that_do_not_face_each_other_are_not_bridged():
    t = np.linspace(0, 1, 50)
    a = fit_bspline(np.column_stack([100 + 150 * t, np.full(50, 200.0)]), n_control=6)
    parallel = fit_bspline(np.column_stack([100 + 150 * t, np.full(50, 240.0)]), n_control=6)
    ahead = fit_bspline(np.column_stack([280 + 150 * t, np.full(50, 201.0)]), n_control=6)
    cfg = BridgeConfig()
    ea, ep, eh = (curve_ends(c, 15.0) for c in (a, parallel, ahead))
    # end of a (u = 1, pointing +u) faces the start of the piece ahead, not the parallel one
    assert np.isfinite(end_pair_cost(ea[0][1], ea[1][1], eh[0][0], eh[1][0], 15.0, cfg))
    for k in range(2):
        assert not np.isfinite(end_pair_cost(ea[0][1], ea[1][1], ep[0][k], ep[1][k], 15.0, cfg))
    members, bridges = chain_components([ea, ep, eh], np.array([3000, 2000, 2500]), 15.0, cfg)
    assert members == [0, 2] and len(bridges) == 1


def test_a_tight_bend_gets_a_denser_2d_spline():
    # a hairpin-like bend of radius 25 px on a 15 px wide cable
    t = np.linspace(0.0, np.pi, 400)
    bend = np.column_stack([300 + 25 * np.sin(t), 200 - 25 * np.cos(t)])
    legs = [np.column_stack([np.linspace(100, 300, 400), np.full(400, y)]) for y in (175, 225)]
    line = np.vstack([legs[0], bend, legs[1][::-1]])
    mask = _band(np.zeros((400, 500), dtype=bool), line, 7.5)
    model = cable_model_2d(mask)
    d = np.linalg.norm(model.curve.sample(3000)[:, None] - line[None, ::3], axis=2).min(axis=0)
    assert d.max() < 1.0


def test_crossing_capture_is_reconstructed_on_both_sides_of_the_occluder():
    for trajectory in ("linear", "circular"):
        row = tube_scene_row("crossing", trajectory, 3, seed=501)
        assert row["within_2mm"] >= 0.95 and row["mean_3d_mm"] <= 1.0, row
        assert row["meets_target"]


def test_selfcheck_flags_a_loop3d_miss_and_passes_a_clear_s_bend():
    miss = tube_scene_row("loop3d", "circular", 2, seed=400)  # two views, one folded
    assert not miss["meets_target"] and miss["flagged"] and miss["warnings"], miss
    good = tube_scene_row("s_bend", "circular", 5, seed=400)
    assert good["meets_target"] and not good["flagged"] and good["confidence"] == "high", good


def test_loop3d_whose_image_loops_cut_the_2d_walk_now_meets_the_target():
    # seed 400, circular, 3 views: the loop crosses itself (or folds tighter than
    # the cable) in two views; the superpixel walk cut it off (9.8 mm mean before)
    row = tube_scene_row("loop3d", "circular", 3, seed=400)
    assert row["meets_target"] and row["mean_3d_mm"] <= 1.0 and row["within_2mm"] >= 0.95, row


def test_a_view_does_not_constrain_what_it_sees_only_through_a_bridged_gap():
    """predicted_sigma: points whose projection lies in a view's bridged gap get no constraint
    from that view; hidden in every view they are unconstrained (huge predicted error)."""
    from cablekit.camera import Camera
    from cablekit.multiview.selfcheck import predicted_sigma
    from cablekit.multiview.synthetic import trajectory_poses

    cam = Camera.from_intrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)
    cams = [cam.with_pose(T) for T in trajectory_poses("circular", 3)]
    t = np.linspace(-0.1, 0.1, 41)
    points = np.column_stack([t, 0.03 * np.sin(20 * t), np.zeros_like(t)])
    curves = [c.project(points)[0] for c in cams]
    free = predicted_sigma(cams, points, curves, 0.3)
    assert free.max() < 1e-3  # three views fix every point to well under 1 mm
    mid = slice(18, 23)
    gaps = [((curve[mid].copy(),), 3.0) for curve in curves]  # the middle hidden in every view
    hidden = predicted_sigma(cams, points, curves, 0.3, gaps=gaps)
    assert hidden[20] > 1.0 and np.all(hidden[mid] > 1.0)
    np.testing.assert_allclose(hidden[:12], free[:12])  # the ends are seen as before
    one = predicted_sigma(cams, points, curves, 0.3, gaps=[gaps[0], None, None])
    assert free[20] < one[20] < 1e-3  # hidden in one view only: two views still fix it


def test_a_stretch_hidden_in_every_view_is_flagged_only_where_its_ends_are_loose():
    """self_check: a hidden stretch over 5 % of the curve gives a warning when the views fix
    its ends poorly (linear baseline along the cable), not when they fix them well."""
    from cablekit.camera import Camera
    from cablekit.multiview.selfcheck import (
        SelfCheckConfig,
        anchor_sigma,
        hidden_stretch,
        predicted_sigma,
        self_check,
    )
    from cablekit.multiview.synthetic import trajectory_poses

    cam = Camera.from_intrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)
    t = np.linspace(-0.1, 0.1, 300)
    points = np.column_stack([t, 0.03 * np.sin(20 * t), 0.01 * np.cos(15 * t)])
    spline = fit_bspline(points, n_control=24)
    pts = spline.sample(SelfCheckConfig().n_points)
    mid = slice(135, 165)  # 10 % of the curve
    verdicts = {}
    for trajectory in ("circular", "linear"):
        cams = [cam.with_pose(T) for T in trajectory_poses(trajectory, 5)]
        curves = [c.project(pts)[0] for c in cams]
        gaps = [((curve[mid].copy(),), 3.0) for curve in curves]
        stretch = hidden_stretch(cams, pts, gaps)
        assert 0.08 < (stretch.stop - stretch.start) / len(pts) < 0.12
        assert hidden_stretch(cams, pts, None) == slice(0, 0)
        sigma = predicted_sigma(cams, pts, curves, 0.3, 7.0, gaps)
        check = self_check(cams, list(range(5)), spline, curves, gaps=gaps)
        assert abs(check.hidden_share - 0.1) < 0.02
        verdicts[trajectory] = (anchor_sigma(sigma, stretch), check.warnings)
    anchor, warnings = verdicts["circular"]
    assert anchor < 1e-3 and not any("hidden in every view" in w for w in warnings)
    anchor, warnings = verdicts["linear"]
    assert anchor > 1e-3 and any("hidden in every view" in w for w in warnings)
