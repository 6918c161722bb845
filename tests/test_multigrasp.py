"""Multi-grasp results (cablekit.evaluate.multigrasp) on hand-made masks."""

from __future__ import annotations

import numpy as np
import pytest

from cablekit.errors import InputError
from cablekit.evaluate.multigrasp import (
    PAPER_TABLE_VIII,
    MultiGraspCable,
    grasp_curve,
    grasp_curve_figure,
    table_vii,
    table_vii_markdown,
    table_viii,
    table_viii_markdown,
    warp_mask,
)
from cablekit.evaluate.multigrasp_spline import spline_check, spline_checks, spline_markdown
from cablekit.grasp import ProposalCategory, end_error

H, W = 20, 40
C = ProposalCategory


def _band(c0: int, c1: int, rows=(9, 11)) -> np.ndarray:
    m = np.zeros((H, W), bool)
    m[rows[0] : rows[1], c0:c1] = True
    return m


@pytest.fixture
def cables():
    gt = _band(0, 40)  # 80 cable pixels
    fp = np.zeros((H, W), bool)
    fp[0, 0:5] = True
    a = MultiGraspCable(
        "a",
        "hose",
        action_masks=[[_band(0, 10), _band(0, 5) | fp], [_band(10, 30), _band(10, 20)]],
        ground_truths=[gt, gt],
        categories=[C.CORRECT_REACHABLE.value, C.CORRECT_UNREACHABLE.value, C.WRONG_CABLE.value],
    )
    b = MultiGraspCable("b", "rope", [[gt, gt]], [gt], categories=[C.BACKGROUND.value])
    return [a, b]


def test_votes_and_ground_truth(cables):
    a = cables[0]
    assert a.n_grasps == 2
    assert int(a.votes(1).sum()) == 20 + 15 and int(a.votes().sum()) == 35 + 60
    assert a.votes()[9, 2] == 2 and a.votes()[9, 15] == 2 and a.votes()[9, 25] == 1
    with pytest.raises(InputError):
        a.votes(3)
    with pytest.raises(InputError):
        MultiGraspCable("x", "hose", [[a.ground_truths[0]]], [])


def test_table_vii_counts_by_kind(cables):
    t = table_vii(cables)
    assert (t["hose"].correct_reachable, t["hose"].correct_unreachable) == (1, 1)
    assert (t["hose"].wrong_cable, t["hose"].background, t["hose"].total) == (1, 0, 3)
    assert (t["rope"].background, t["rope"].total) == (1, 1)
    assert t["all"].total == 4
    md = table_vii_markdown(t)
    assert "| Total grasp proposals | 3 (54) | 100 (100) | 1 (31) | 100 (100) |" in md
    assert "| Correct & unreachable | 1 (32) | 33 (59) | 0 (9) | 0 (29) |" in md


def test_table_viii_first_and_all_grasps(cables):
    rows = {(r.grasps, r.threshold): r.metrics for r in table_viii(cables)}
    # cable a: first grasp @1: tp 20, fp 5, fn 60; cable b: perfect
    assert rows[("first", 1)].recall == pytest.approx((0.25 + 1) / 2)
    assert rows[("first", 1)].precision == pytest.approx((0.8 + 1) / 2)
    f_a = 1.16 * 0.8 * 0.25 / (0.16 * 0.8 + 0.25)
    assert rows[("first", 1)].f_beta == pytest.approx((f_a + 1) / 2)
    # first grasp @2: a keeps its 10 two-vote pixels
    assert rows[("first", 2)].recall == pytest.approx((0.125 + 1) / 2)
    assert rows[("first", 2)].precision == pytest.approx(1.0)
    # all grasps @1: a has 60 of 80 and the 5 false pixels
    assert rows[("all", 1)].recall == pytest.approx((0.75 + 1) / 2)
    assert rows[("all", 1)].precision == pytest.approx((60 / 65 + 1) / 2)
    # all grasps @2: 10 + 20 two-vote pixels on a
    assert rows[("all", 2)].recall == pytest.approx((0.375 + 1) / 2)
    # @3: a has no pixel with 3 votes (an empty prediction scores 0), b has none either
    assert rows[("all", 3)].recall == 0.0 and rows[("all", 3)].f_beta == 0.0
    md = table_viii_markdown(table_viii(cables))
    assert "| 1st grasp @ 1 | 0.6250 (0.5382) |" in md
    assert f"({PAPER_TABLE_VIII[('all', 2)][2]:.4f})" in md


def test_grasp_curve_carries_finished_cables(cables):
    pts = grasp_curve(cables, threshold=2)
    assert [p.grasps for p in pts] == [1, 2]
    assert [p.n_reached for p in pts] == [2, 1]
    assert pts[0].carried.recall == pytest.approx((0.125 + 1) / 2)
    # cable b stopped after one grasp and keeps its perfect result
    assert pts[1].carried.recall == pytest.approx((0.375 + 1) / 2)
    assert pts[1].reached is not None and pts[1].reached.recall == pytest.approx(0.375)
    fig = grasp_curve_figure(pts)
    assert len(fig.axes) == 1 and len(fig.axes[0].lines) == 4 + 4


def test_spline_endpoints_match_and_miss():
    band = _band(5, 35, rows=(8, 12))
    true_ends = np.array([[5.0, 9.5], [34.0, 9.5]])
    cab = MultiGraspCable("s", "hose", [[band, band]] * 3, [band] * 3, [], true_ends, 4.0)
    check = spline_check(cab)
    assert check.spline is not None and check.matched
    assert check.end_error_px <= 4.0
    far = MultiGraspCable(
        "f", "rope", [[band, band]] * 3, [band] * 3, [], np.array([[-5.0, 9.5], [45.0, 9.5]]), 4.0
    )
    miss = spline_check(far)
    assert not miss.matched and 8.0 <= miss.end_error_px <= 14.0
    one = MultiGraspCable("o", "rope", [[band, band]], [band], [], true_ends, 4.0)
    checks = spline_checks([cab, far, one], min_grasps=3)
    assert [c.name for c in checks] == ["s", "f"]
    assert "**1 of 2**" in spline_markdown(checks)


def test_spline_needs_two_votes():
    single = _band(5, 35)
    cab = MultiGraspCable(
        "n",
        "hose",
        [[single, np.zeros((H, W), bool)]],
        [single],
        [],
        np.array([[5.0, 9.5], [34.0, 9.5]]),
        4.0,
    )
    check = spline_check(cab)
    assert check.spline is None and not check.matched and check.end_error_px == float("inf")


def test_end_error_pairs_ends_either_way():
    ends = np.array([[0.0, 0.0], [10.0, 0.0]])
    assert end_error(ends, ends[::-1]) == 0.0
    assert end_error(ends, np.array([[10.0, 3.0], [0.0, 4.0]])) == pytest.approx(4.0)


def test_warp_mask_follows_the_flow_convention():
    m = np.zeros((4, 6), bool)
    m[1, 3] = True
    flow = np.zeros((4, 6, 2), np.float32)
    flow[..., 0] = 2.0  # the surface at target pixel p is at p + (2, 0) in image k
    out = warp_mask(m, flow)
    assert np.argwhere(out).tolist() == [[1, 1]]
    assert np.argwhere(warp_mask(m, -flow)).tolist() == [[1, 5]]
    with pytest.raises(InputError):
        warp_mask(m, flow[:, :5])


def test_aligned_votes_replace_plain_votes(cables):
    a = cables[0]
    aligned = [np.full((H, W), 1, np.uint16), np.full((H, W), 3, np.uint16)]
    b = MultiGraspCable(a.name, a.kind, a.action_masks, a.ground_truths, aligned_votes=aligned)
    assert int(b.votes(1).max()) == 1 and int(b.votes().min()) == 3
    with pytest.raises(InputError):
        MultiGraspCable(a.name, a.kind, a.action_masks, a.ground_truths, aligned_votes=aligned[:1])
