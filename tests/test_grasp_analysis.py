"""Tests of cablekit.grasp.analysis: Table VII categories and the multi-grasp cable spline."""

import cv2
import numpy as np
import pytest
from scipy.spatial.distance import cdist

from cablekit.errors import InputError
from cablekit.grasp.analysis import (
    CableSplineConfig,
    ProposalCategory,
    ProposalCounts,
    cable_spline,
    categorize_proposal,
    count_categories,
    endpoints_match,
    fit_spline_2d,
    instance_labels,
    mask_endpoints,
    principal_path,
)

H, W = 360, 640


def two_cables():
    a = np.zeros((H, W), bool)
    a[100:106, 50:600] = True
    b = np.zeros((H, W), bool)
    b[250:256, 50:600] = True
    return instance_labels([a, b])


def box(r0, r1, c0, c1):
    m = np.zeros((H, W), bool)
    m[r0:r1, c0:c1] = True
    return m


def test_instance_labels_and_bad_shapes():
    labels = two_cables()
    assert labels[103, 300] == 1 and labels[253, 300] == 2 and labels[0, 0] == 0
    with pytest.raises(InputError, match=r"masks\[1\]"):
        instance_labels([np.zeros((4, 4), bool), np.zeros((5, 4), bool)])


def test_categories_of_table_vii():
    labels = two_cables()
    on_a = box(98, 108, 200, 240)  # 6 of 10 rows on cable 1
    on_b = box(249, 257, 200, 240)
    off = box(160, 170, 200, 240)
    edge = box(95, 108, 200, 240)  # 6 of 13 rows = 46 % on cable 1
    assert categorize_proposal(on_a, True, labels, 1) is ProposalCategory.CORRECT_REACHABLE
    assert categorize_proposal(on_a, False, labels, 1) is ProposalCategory.CORRECT_UNREACHABLE
    assert categorize_proposal(on_b, True, labels, 1) is ProposalCategory.WRONG_CABLE
    assert categorize_proposal(on_b, True, labels, 2) is ProposalCategory.CORRECT_REACHABLE
    assert categorize_proposal(off, True, labels, 1) is ProposalCategory.BACKGROUND
    assert categorize_proposal(edge, True, labels, 1) is ProposalCategory.CORRECT_REACHABLE
    strict = categorize_proposal(edge, True, labels, 1, min_cable_fraction=0.5)
    assert strict is ProposalCategory.BACKGROUND


def test_counts_and_percentages():
    cats = [ProposalCategory.CORRECT_REACHABLE] * 20 + [ProposalCategory.CORRECT_UNREACHABLE] * 32
    cats += [ProposalCategory.WRONG_CABLE] * 2
    counts = count_categories(cats)
    assert counts == ProposalCounts(20, 32, 2, 0)
    assert counts.total == 54  # the hoses column of Table VII
    assert counts.percent(ProposalCategory.CORRECT_REACHABLE) == pytest.approx(37.04, abs=0.01)
    assert counts.percent(ProposalCategory.BACKGROUND) == 0.0
    both = counts + ProposalCounts(22, 9, 0, 0)
    assert both.total == 85 and both.count(ProposalCategory.CORRECT_UNREACHABLE) == 41
    assert ProposalCounts().percent(ProposalCategory.WRONG_CABLE) == 0.0


def sine_cable(n=300):
    t = np.linspace(0, 1, n)
    return np.column_stack([40 + 560 * t, 180 + 100 * np.sin(2 * np.pi * t)])


def test_spline_through_two_vote_segments_across_gaps():
    true = sine_cable()
    pts = true.astype(np.int32)
    votes = np.zeros((H, W), np.uint8)
    for a, b in [(0, 90), (110, 200), (215, 300)]:  # three grasps' segments with gaps
        cv2.polylines(votes, [pts[a:b]], False, 2, 9)
    cv2.polylines(votes, [pts[50:250] + np.array([0, 40], np.int32)], False, 1, 9)  # 1 vote
    cv2.circle(votes, (320, 40), 2, 3, -1)  # a speck with many votes
    spline = cable_spline(votes)
    assert spline is not None and spline.samples.shape == (200, 2)
    # it follows the cable (not the 1-vote neighbour, not the speck) and is ordered along it
    assert cdist(spline.samples, true).min(axis=1).max() < 5.0
    du = np.diff(spline.samples[:, 0])
    assert np.all(du > 0) or np.all(du < 0)
    assert endpoints_match(spline.endpoints, true[[0, -1]], tolerance_px=10)
    assert endpoints_match(spline.endpoints, true[[-1, 0]], tolerance_px=10)
    # a cable whose true end lies 100 px beyond the last voted segment does not match
    assert not endpoints_match(spline.endpoints, [true[0], true[-1] + [100, 0]], tolerance_px=10)
    assert np.allclose(spline.evaluate([0.0, 1.0]), spline.endpoints)


def test_spline_needs_two_votes():
    votes = np.zeros((H, W), np.uint8)
    cv2.polylines(votes, [sine_cable().astype(np.int32)], False, 1, 9)
    assert cable_spline(votes) is None
    assert cable_spline(votes, CableSplineConfig(min_votes=1)) is not None


def test_principal_path_drops_side_branches():
    main = np.column_stack([np.arange(0, 100, 2.0), np.zeros(50)])
    branch = np.column_stack([np.full(10, 50.0), np.arange(2, 22, 2.0)])
    rng = np.random.default_rng(0)
    pts = np.vstack([main, branch])[rng.permutation(60)]
    path = principal_path(pts)
    assert {tuple(path[0]), tuple(path[-1])} == {(0.0, 0.0), (98.0, 0.0)}
    assert len(path) == 50


def test_mask_endpoints_of_a_curved_mask():
    true = sine_cable()
    gt = np.zeros((H, W), np.uint8)
    cv2.polylines(gt, [true.astype(np.int32)], False, 1, 9)
    ends = mask_endpoints(gt.astype(bool))
    assert endpoints_match(ends, true[[0, -1]], tolerance_px=6)
    assert mask_endpoints(np.zeros((H, W), bool)) is None


def test_fit_spline_degenerate_input():
    assert fit_spline_2d(np.array([[3.0, 4.0], [3.0, 4.0]])) is None
    line = fit_spline_2d(np.array([[0.0, 0.0], [10.0, 0.0]]), smoothing_px=0.0)
    assert np.allclose(line.endpoints, [[0, 0], [10, 0]])


def test_draw_multigrasp_marks_votes_grasps_and_spline():
    from cablekit.camera import Camera
    from cablekit.grasp.overlay import draw_multigrasp
    from cablekit.grasp.sampler import GraspSampler

    true = sine_cable()
    votes = np.zeros((H, W), np.uint8)
    cv2.polylines(votes, [true.astype(np.int32)], False, 2, 9)
    spline = cable_spline(votes)
    cam = Camera.from_intrinsics(500.0, 500.0, 319.5, 179.5, W, H)
    proposals = [GraspSampler(votes, np.full((H, W), 0.6, np.float32), cam).next_proposal()]
    rgb = np.full((H, W, 3), 60, np.uint8)
    out = draw_multigrasp(rgb, votes, np.array([[320.0, 330.0]]), proposals, spline)
    assert out.shape == rgb.shape and out.dtype == np.uint8
    assert np.array_equal(out[5, 5], [60, 60, 60])  # untouched background
    u, v = np.round(spline.samples[100]).astype(int)
    assert tuple(out[v, u]) == (255, 0, 0)
    assert tuple(out[330, 320]) == (255, 255, 255)
    voted = (votes > 0) & (out[..., 0] < 60)
    assert voted.sum() > 0.5 * (votes > 0).sum()  # green shade over voted pixels
    assert (out == [255, 220, 0]).all(axis=2).sum() > 20  # the proposal's outline
    with pytest.raises(InputError, match="rgb, votes"):
        draw_multigrasp(rgb[..., 0], votes)
