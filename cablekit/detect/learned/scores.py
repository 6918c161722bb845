"""Scores of a predicted cable mask against the true one: IoU and boundary distance."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cablekit.errors import InputError


@dataclass(frozen=True)
class MaskScores:
    """Agreement of a predicted and a true ``(H, W)`` mask.

    Parameters
    ----------
    iou : float
        |P & T| / |P | T| (1 when both are empty).
    precision, recall : float
        |P & T| / |P| and |P & T| / |T| (1 when the denominator is 0).
    boundary_distance_px : float
        Mean symmetric distance between the two boundaries in pixels: the mean,
        over the boundary pixels of each mask, of the distance to the other
        mask's boundary. NaN when exactly one of them is empty.
    intersection, union : int
        Pixel counts, to pool IoU over many images.
    """

    iou: float
    precision: float
    recall: float
    boundary_distance_px: float
    intersection: int
    union: int


def mask_boundary(mask: np.ndarray) -> np.ndarray:
    """Pixels of ``mask`` with a 4-neighbour outside it (the image border counts as outside)."""
    m = np.pad(mask.astype(np.uint8), 1)
    eroded = cv2.erode(m, np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8))
    return (m - eroded)[1:-1, 1:-1].astype(bool)


def boundary_distance(pred: np.ndarray, truth: np.ndarray) -> float:
    """Mean symmetric boundary distance in pixels (NaN when exactly one mask is empty)."""
    bp, bt = mask_boundary(pred), mask_boundary(truth)
    if not bp.any() and not bt.any():
        return 0.0
    if not bp.any() or not bt.any():
        return float("nan")
    to_truth = cv2.distanceTransform((~bt).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    to_pred = cv2.distanceTransform((~bp).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    distances = np.concatenate([to_truth[bp], to_pred[bt]])
    return float(distances.mean())


def mask_scores(pred: np.ndarray, truth: np.ndarray) -> MaskScores:
    """Score a predicted ``(H, W)`` bool mask against the true one.

    Raises
    ------
    InputError
        When the masks are not 2D or differ in shape.
    """
    pred, truth = np.asarray(pred, bool), np.asarray(truth, bool)
    if pred.ndim != 2 or pred.shape != truth.shape:
        raise InputError(
            f"mask scores: expected two equal (H, W) masks, got {pred.shape} and {truth.shape}"
        )
    inter = int(np.count_nonzero(pred & truth))
    union = int(np.count_nonzero(pred | truth))
    npred, ntruth = int(np.count_nonzero(pred)), int(np.count_nonzero(truth))
    return MaskScores(
        iou=inter / union if union else 1.0,
        precision=inter / npred if npred else 1.0,
        recall=inter / ntruth if ntruth else 1.0,
        boundary_distance_px=boundary_distance(pred, truth),
        intersection=inter,
        union=union,
    )


def pooled_iou(scores: list[MaskScores]) -> float:
    """IoU of all pixels of many images together (sum of intersections / sum of unions)."""
    union = sum(s.union for s in scores)
    return sum(s.intersection for s in scores) / union if union else 1.0
