"""Metrics of paper 000 Sec. V on hand-counted masks, including the empty cases."""

import numpy as np
import pytest

from cablekit.errors import InputError
from cablekit.evaluate.metrics import (
    Confusion,
    confusion,
    intersection_mask,
    mean_metrics,
    recall_precision_f_iou,
    segmentation_metrics,
    union_mask,
    vote_threshold_confusions,
)


def _masks():
    gt = np.zeros((5, 6), bool)
    gt[1, :] = True  # 6 cable pixels
    pred = np.zeros((5, 6), bool)
    pred[1, :4] = True  # 4 true positives
    pred[3, :2] = True  # 2 false positives
    return pred, gt


def test_hand_counted_confusion_and_metrics():
    pred, gt = _masks()
    assert confusion(pred, gt) == Confusion(tp=4, fp=2, fn=2)
    m = segmentation_metrics(pred, gt, beta=1.0)
    assert m.recall == pytest.approx(4 / 6)
    assert m.precision == pytest.approx(4 / 6)
    assert m.f_beta == pytest.approx(4 / 6)
    assert m.iou == pytest.approx(4 / 8)


def test_f_beta_matches_paper_formula():
    # R = 0.5, P = 0.8: F_b = (1 + b^2) / (b^2 / R + 1 / P)
    r, p, f, _ = recall_precision_f_iou(4, 1, 4, beta=0.4)
    assert (r, p) == (0.5, 0.8)
    assert f == pytest.approx(1.16 / (0.16 / 0.5 + 1 / 0.8))
    assert f == pytest.approx(0.7389, abs=1e-4)


def test_empty_prediction_scores_zero():
    _, gt = _masks()
    m = segmentation_metrics(np.zeros_like(gt), gt, beta=0.4)
    assert (m.recall, m.precision, m.f_beta, m.iou) == (0.0, 0.0, 0.0, 0.0)


def test_empty_ground_truth_scores_zero():
    pred, _ = _masks()
    m = segmentation_metrics(pred, np.zeros_like(pred), beta=0.4)
    assert (m.recall, m.precision, m.f_beta, m.iou) == (0.0, 0.0, 0.0, 0.0)


def test_both_empty_scores_one():
    empty = np.zeros((3, 3), bool)
    m = segmentation_metrics(empty, empty, beta=0.3)
    assert (m.recall, m.precision, m.f_beta, m.iou) == (1.0, 1.0, 1.0, 1.0)


def test_mean_is_over_per_sequence_metrics():
    pred, gt = _masks()
    c_good = confusion(pred, gt)  # R 2/3, P 2/3
    c_empty = confusion(np.zeros_like(gt), gt)  # all 0
    m = mean_metrics([c_good, c_empty], beta=1.0)
    assert m.recall == pytest.approx(1 / 3)
    assert m.precision == pytest.approx(1 / 3)
    assert m.f_beta == pytest.approx(1 / 3)
    assert m.iou == pytest.approx(0.25)


def test_union_intersection_and_vote_thresholds():
    masks = np.zeros((2, 2, 3), bool)
    masks[0, 0, :2] = True
    masks[1, 0, 1:] = True
    assert union_mask(masks).tolist() == [[True, True, True], [False, False, False]]
    assert intersection_mask(masks).tolist() == [[False, True, False], [False, False, False]]
    votes = np.array([[0, 1, 2], [3, 4, 1]])
    gt = np.array([[False, True, True], [True, False, False]])
    c1, c2, c3 = vote_threshold_confusions(votes, gt, [1, 2, 3])
    assert c1 == Confusion(tp=3, fp=2, fn=0)
    assert c2 == Confusion(tp=2, fp=1, fn=1)
    assert c3 == Confusion(tp=1, fp=1, fn=2)


def test_bad_input_raises():
    with pytest.raises(InputError, match="prediction"):
        confusion(np.zeros((2, 2), bool), np.zeros((3, 3), bool))
    with pytest.raises(InputError, match="beta"):
        recall_precision_f_iou(1, 1, 1, beta=0.0)
    with pytest.raises(InputError, match="thresholds"):
        vote_threshold_confusions(np.zeros((2, 2)), np.zeros((2, 2), bool), [0])
