"""Segmentation metrics of paper 000, Sec. V: recall, precision, F-beta and IoU.

Every metric is computed per sequence on the target image from the confusion
counts of a predicted mask against the ground-truth mask, then averaged over
sequences (the paper's tables report such means: their F-beta is the mean of
the per-sequence F-beta, not the F-beta of the mean recall and precision).

Undefined values (one rule, applied everywhere, also inside the threshold search)
---------------------------------------------------------------------------------
A ratio whose denominator is zero is undefined. cablekit scores it **1 when the
prediction and the ground truth are both empty** (nothing to find, nothing
found: a perfect answer) and **0 otherwise**:

========================  ======  =========  ======  =====
case                      recall  precision  F-beta  IoU
========================  ======  =========  ======  =====
empty prediction, GT > 0  0       0          0       0
empty GT, prediction > 0  0       0          0       0
both empty                1       1          1       1
========================  ======  =========  ======  =====

F-beta is 0 whenever recall or precision is 0 (the harmonic form has a zero
denominator term there). An empty prediction therefore counts as a failure, so
the threshold search cannot win by predicting nothing on hard sequences; no
sequence is ever dropped from a mean.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from cablekit.errors import InputError
from cablekit.interactive.config import TABLE_III

#: The F-beta weights of Tables III and IV of paper 000.
PAPER_BETAS: tuple[float, ...] = tuple(TABLE_III)


@dataclass(frozen=True)
class Confusion:
    """Pixel counts of one predicted mask against its ground truth.

    Attributes
    ----------
    tp, fp, fn : int
        True positives (predicted and in the ground truth), false positives,
        false negatives.
    """

    tp: int
    fp: int
    fn: int

    @property
    def predicted(self) -> int:
        return self.tp + self.fp

    @property
    def positives(self) -> int:
        return self.tp + self.fn


@dataclass(frozen=True)
class SegmentationMetrics:
    """Recall, precision, F-beta and IoU of one sequence or a mean over sequences."""

    recall: float
    precision: float
    f_beta: float
    iou: float
    beta: float

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


def confusion(prediction: np.ndarray, ground_truth: np.ndarray) -> Confusion:
    """Confusion counts of a predicted mask against the ground-truth mask.

    Parameters
    ----------
    prediction, ground_truth : (H, W) bool
        The predicted moving-cable mask and the annotation of the target image.
    """
    prediction = np.asarray(prediction)
    ground_truth = np.asarray(ground_truth)
    if prediction.shape != ground_truth.shape or prediction.ndim != 2:
        raise InputError(
            f"prediction: expected an HxW mask of the ground truth's shape {ground_truth.shape}, "
            f"got {prediction.shape}"
        )
    p = prediction.astype(bool, copy=False)
    g = ground_truth.astype(bool, copy=False)
    tp = int(np.count_nonzero(p & g))
    return Confusion(tp=tp, fp=int(np.count_nonzero(p)) - tp, fn=int(np.count_nonzero(g)) - tp)


def _ratio(num: np.ndarray, den: np.ndarray, both_empty: np.ndarray) -> np.ndarray:
    """num / den, with 0/0 scored 1 where prediction and GT are both empty and 0 elsewhere."""
    num = np.asarray(num, dtype=np.float64)
    den = np.asarray(den, dtype=np.float64)
    out = np.divide(num, den, out=np.zeros(np.broadcast(num, den).shape), where=den > 0)
    return np.where(both_empty & (den == 0), 1.0, out)


def recall_precision_f_iou(
    tp: np.ndarray, fp: np.ndarray, fn: np.ndarray, beta: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Recall, precision, F-beta and IoU from confusion counts, element-wise.

    F_beta = (1 + beta^2) / (beta^2 / R + 1 / P) (paper 000, Sec. V), written as
    (1 + beta^2) P R / (beta^2 P + R) so that it is 0 where R or P is 0.
    Undefined ratios follow the module's rule (both empty -> 1, otherwise 0).

    Parameters
    ----------
    tp, fp, fn : array_like of int, any (equal or broadcastable) shape
        Confusion counts, e.g. (n_sequences, n_thresholds) in the threshold search.
    beta : float
        F-beta weight (> 0); beta < 1 weighs precision more than recall.

    Returns
    -------
    recall, precision, f_beta, iou : float64 arrays of the broadcast shape
    """
    if not beta > 0:
        raise InputError(f"beta: expected a positive number, got {beta!r}")
    tp = np.asarray(tp, dtype=np.float64)
    fp = np.asarray(fp, dtype=np.float64)
    fn = np.asarray(fn, dtype=np.float64)
    both_empty = (tp + fp == 0) & (tp + fn == 0)
    recall = _ratio(tp, tp + fn, both_empty)
    precision = _ratio(tp, tp + fp, both_empty)
    b2 = beta * beta
    den = b2 * precision + recall
    f_beta = np.divide((1.0 + b2) * precision * recall, den, out=np.zeros_like(den), where=den > 0)
    iou = _ratio(tp, tp + fp + fn, both_empty)
    return recall, precision, f_beta, iou


def segmentation_metrics(
    prediction: np.ndarray, ground_truth: np.ndarray, beta: float = 0.4
) -> SegmentationMetrics:
    """Recall, precision, F-beta and IoU of one predicted mask (one sequence's target image).

    Parameters
    ----------
    prediction, ground_truth : (H, W) bool
    beta : float
        F-beta weight (Table IV uses 1.0, 0.5, 0.4, 0.3).

    Examples
    --------
    >>> import numpy as np
    >>> gt = np.zeros((4, 4), bool); gt[0] = True            # 4 cable pixels
    >>> pred = np.zeros((4, 4), bool); pred[0, :2] = pred[1, 0] = True
    >>> m = segmentation_metrics(pred, gt, beta=1.0)         # tp 2, fp 1, fn 2
    >>> round(m.recall, 3), round(m.precision, 3), round(m.f_beta, 3), round(m.iou, 3)
    (0.5, 0.667, 0.571, 0.4)
    """
    return metrics_from_confusion(confusion(prediction, ground_truth), beta)


def metrics_from_confusion(c: Confusion, beta: float) -> SegmentationMetrics:
    """:class:`SegmentationMetrics` of one sequence's confusion counts."""
    r, p, f, i = recall_precision_f_iou(c.tp, c.fp, c.fn, beta)
    return SegmentationMetrics(float(r), float(p), float(f), float(i), float(beta))


def mean_metrics(confusions: list[Confusion], beta: float) -> SegmentationMetrics:
    """Mean over sequences of each per-sequence metric (Tables IV, V, VIII of paper 000)."""
    if not confusions:
        raise InputError("confusions: expected at least one sequence")
    tp = np.array([c.tp for c in confusions])
    fp = np.array([c.fp for c in confusions])
    fn = np.array([c.fn for c in confusions])
    r, p, f, i = recall_precision_f_iou(tp, fp, fn, beta)
    return SegmentationMetrics(
        float(r.mean()), float(p.mean()), float(f.mean()), float(i.mean()), float(beta)
    )


def union_mask(masks: np.ndarray) -> np.ndarray:
    """Union of the per-action masks M_a: V(p) >= 1.

    Parameters
    ----------
    masks : (A, H, W) bool
    """
    return np.asarray(masks, dtype=bool).any(axis=0)


def intersection_mask(masks: np.ndarray) -> np.ndarray:
    """Intersection of the per-action masks: V(p) == A (for A = 2 actions, V(p) = 2)."""
    return np.asarray(masks, dtype=bool).all(axis=0)


def vote_threshold_confusions(
    votes: np.ndarray, ground_truth: np.ndarray, thresholds: list[int] | tuple[int, ...]
) -> list[Confusion]:
    """Confusion counts of a vote image at action thresholds V(p) >= t (Table VIII).

    Parameters
    ----------
    votes : (H, W) int
        Vote image V = sum of the per-action masks, over every action of every grasp.
    ground_truth : (H, W) bool
    thresholds : sequence of int >= 1
        Action thresholds t.

    Returns
    -------
    list of Confusion, one per threshold
    """
    votes = np.asarray(votes)
    out = []
    for t in thresholds:
        if int(t) < 1:
            raise InputError(f"thresholds: action thresholds must be >= 1, got {t}")
        out.append(confusion(votes >= int(t), ground_truth))
    return out
