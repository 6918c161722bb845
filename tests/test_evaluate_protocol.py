"""Test-split evaluation, Table III / IV / VI analogues and the claims check."""

import numpy as np
import pytest

from cablekit.evaluate.metrics import Confusion, SegmentationMetrics
from cablekit.evaluate.multigrasp import (
    MultiGraspCable,
    table_viii,
    table_viii_csv_rows,
    votes_metrics,
)
from cablekit.evaluate.protocol import (
    SequenceEvaluation,
    evaluate_sequence,
    table_iii,
    table_iv,
    table_vi,
)
from cablekit.evaluate.report import qualitative_claims, table_iii_markdown, table_iv_markdown
from cablekit.evaluate.scores import SequenceScores
from cablekit.evaluate.search import ThresholdChoice


def _scores():
    gt = np.zeros((4, 5), bool)
    gt[0] = True
    c0 = np.zeros((2, 4, 5), np.float32)
    r2 = np.zeros((2, 4, 5), np.float32)
    c0[0, 0, :3], r2[0, 0, :3] = 0.5, 0.95  # action 0 sees 3 cable pixels
    c0[1, 0, 2:], r2[1, 0, 2:] = 0.5, 0.95  # action 1 sees 3, one in common
    c0[1, 2, 0], r2[1, 2, 0] = 0.5, 0.95  # and one false positive
    zeros = np.zeros((2, 4, 5), np.float32)
    return SequenceScores("s", gt, c0, r2, zeros, np.array([10, 10]), zeros)


def _choice(method, beta, **th):
    return ThresholdChoice(method, beta, th, SegmentationMetrics(0, 0, 0, 0, beta))


def test_evaluate_sequence_union_and_intersection():
    choices = {("mcor", 0.4): _choice("mcor", 0.4, c0_min=0.18, r2_min=0.86)}
    ev = evaluate_sequence(_scores(), choices)
    assert ev.confusions[("mcor", 0.4, "union")] == Confusion(tp=5, fp=1, fn=0)
    assert ev.confusions[("mcor", 0.4, "intersection")] == Confusion(tp=1, fp=0, fn=4)


def test_table_iv_means_order_and_claims():
    evs = [
        SequenceEvaluation(
            "a",
            {
                ("mseg", 0.4, "union"): Confusion(8, 8, 2),
                ("mcor", 0.4, "union"): Confusion(5, 1, 5),
                ("mcor", 0.4, "intersection"): Confusion(0, 0, 10),
            },
        ),
        SequenceEvaluation(
            "b",
            {
                ("mseg", 0.4, "union"): Confusion(10, 10, 0),
                ("mcor", 0.4, "union"): Confusion(6, 0, 4),
                ("mcor", 0.4, "intersection"): Confusion(2, 0, 8),
            },
        ),
    ]
    rows = table_iv(evs, [0.4])
    assert [(r.method, r.combine) for r in rows] == [
        ("mseg", "union"),
        ("mcor", "union"),
        ("mcor", "intersection"),
    ]
    mseg, mcor, inter = rows
    assert mseg.metrics.recall == pytest.approx(0.9)
    assert mseg.metrics.precision == pytest.approx(0.5)
    assert mcor.metrics.precision == pytest.approx((5 / 6 + 1) / 2)
    assert inter.n_empty == 1 and inter.metrics.precision == pytest.approx(0.5)
    claims = dict(qualitative_claims(rows))
    assert claims["MCor more precise than MSeg"] is True
    assert claims["MSeg higher recall than MCor"] is True
    md = table_iv_markdown(rows)
    assert "| MCor ∪ | 0.4 | 0.5500 | 0.9167 |" in md
    assert "0.494 / 0.774 / 0.689 / 0.429" in md  # the paper's row beside ours


def test_table_iii_and_vi():
    choices = {
        ("mseg", 0.4): _choice("mseg", 0.4, tau_s=0.5),
        ("mcor", 0.4): _choice("mcor", 0.4, c0_min=0.2, r2_min=0.8),
    }
    rows = table_iii(choices)
    assert rows[0]["tau_s"] == 0.5 and rows[0]["c0_min"] == 0.2
    assert rows[0]["paper"] == {"tau_s": 0.47, "c0_min": 0.18, "r2_min": 0.86}
    assert "0.200 (0.18)" in table_iii_markdown(rows)
    t6 = table_vi(
        [
            {"frames": 100, "flow_s": 2.0, "correlation_s": 0.5, "wall_s": 2.2, "read_s": 1.0},
            {"frames": 300, "flow_s": 6.0, "correlation_s": 1.5, "wall_s": 6.6, "read_s": 3.0},
        ]
    )
    assert t6[0].seconds_per_image == pytest.approx(0.02)
    assert t6[1].seconds_per_image == pytest.approx(0.005)
    assert t6[3].images == 400


def test_multigrasp_votes_at_action_thresholds():
    """Table VIII rows of one cable (cablekit.evaluate.multigrasp, shared by evaluate and
    explore): 1st-grasp rows against grasp 1's truth, all-grasp rows against the last."""
    gt = np.zeros((1, 6), bool)
    gt[0, :4] = True
    g1 = [np.array([[1, 1, 0, 0, 0, 1]], bool), np.array([[1, 0, 0, 0, 0, 0]], bool)]
    g2 = [np.array([[0, 1, 1, 1, 0, 0]], bool), np.array([[1, 1, 0, 1, 0, 0]], bool)]
    # votes of all grasps: [3, 3, 1, 2, 0, 1]
    other = MultiGraspCable("c", "", [g1, g2], [np.zeros_like(gt), gt])
    assert votes_metrics([other], 1, 1).precision == 0.0  # scored on grasp 1's (empty) truth
    cable = MultiGraspCable("c", "", [g1, g2], [gt, gt])
    rows = {(r.grasps, r.threshold): r.metrics for r in table_viii([cable], beta=0.4)}
    assert (rows["first", 1].recall, rows["first", 1].precision) == (0.5, pytest.approx(2 / 3))
    assert (rows["first", 2].recall, rows["first", 2].precision) == (0.25, 1.0)
    assert (rows["all", 1].recall, rows["all", 1].precision) == (1.0, pytest.approx(0.8))
    assert (rows["all", 3].recall, rows["all", 3].precision) == (0.5, 1.0)
    assert rows["all", 4].recall == 0.0
    assert list(rows)[:3] == [("first", 1), ("all", 1), ("first", 2)]  # the paper's order
    csv = table_viii_csv_rows(table_viii([cable], beta=0.4))
    assert csv[1]["paper_recall"] == 0.7394 and csv[1]["precision"] == 0.8
