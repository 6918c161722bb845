"""Accuracy of a 3D cable estimate against a ground-truth centre line."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.detect.spline import BSplineCurve
from cablekit.errors import InputError
from cablekit.multiview.reprojection import distance_to_polyline


@dataclass(frozen=True)
class ShapeError:
    """3D error of an estimated cable spline, metres.

    Attributes
    ----------
    mean, maximum : float
        Mean and largest distance from points of the estimated spline to the
        ground-truth centre line.
    coverage : float
        Fraction of the ground-truth centre line within ``tolerance`` of the estimate.
    """

    mean: float
    maximum: float
    coverage: float

    def to_dict(self) -> dict:
        """JSON-ready form, millimetres."""
        return {
            "mean_mm": 1e3 * self.mean,
            "max_mm": 1e3 * self.maximum,
            "coverage": self.coverage,
        }


def shape_error(
    spline: BSplineCurve, ground_truth: np.ndarray, n: int = 400, tolerance: float = 0.003
) -> ShapeError:
    """Distances between an estimated 3D spline and the true centre line.

    Parameters
    ----------
    spline : BSplineCurve
        Estimated cable, metres.
    ground_truth : (M, 3) float array
        Ordered points of the true centre line, metres, M >= 2.
    n : int
        Points sampled along the estimate.
    tolerance : float
        Distance (metres) under which a ground-truth point counts as covered.
    """
    gt = np.asarray(ground_truth, dtype=np.float64)
    if gt.ndim != 2 or gt.shape[1] != 3 or len(gt) < 2:
        raise InputError(f"ground_truth: expected an (M >= 2, 3) array, got shape {gt.shape}")
    est = spline.sample(n)
    d = distance_to_polyline(est, gt)
    back = distance_to_polyline(gt, est)
    return ShapeError(float(d.mean()), float(d.max()), float(np.mean(back <= tolerance)))
