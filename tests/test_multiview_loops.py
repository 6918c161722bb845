"""Loops and tight folds in the image: the 2D centre line follows them (issue 13).

A cable that crosses itself in the image, or folds back tighter than its
width, leaves a loop or lobe of the mask that the superpixel walk cuts across;
the skeleton walk (:mod:`cablekit.detect.skeleton`) passes the crossing twice
and goes out to the fold's apex.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cablekit.detect.model import CableModelConfig, cable_model_2d
from cablekit.detect.skeleton import skeleton_walk, uncovered_area
from cablekit.detect.superpixels import cable_width


def curl(
    reach: float, swing: float, radius: float = 5.0, shift: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """A curled cable in a 640x480 image: the centre line (pixels) and its mask.

    A prolate trochoid ``(reach t - swing sin t, -swing cos t)``, ``|t| <= pi``:
    with ``swing > reach`` it loops once and crosses itself; the loop is tighter
    the closer ``swing`` is to ``reach``; ``shift`` moves it down (pixels).
    """
    t = np.linspace(-np.pi, np.pi, 8000)
    line = np.column_stack([320 + reach * t - swing * np.sin(t), 240 + shift - swing * np.cos(t)])
    v, u = np.mgrid[0:480, 0:640]
    d, _ = cKDTree(line).query(np.column_stack([u.ravel(), v.ravel()]))
    return line, (d <= radius).reshape(480, 640)


def polyline_length(points: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def crossing_point(line: np.ndarray) -> np.ndarray:
    """Where the trochoid crosses itself: the point of the line's first half nearest its second."""
    half = len(line) // 2
    d, _ = cKDTree(line[half + 200 :]).query(line[: half - 200])
    return line[int(np.argmin(d))]


def passes(curve_points: np.ndarray, point: np.ndarray, radius: float) -> int:
    """How many separate runs of the sampled curve come within ``radius`` of ``point``."""
    near = np.linalg.norm(curve_points - point, axis=1) <= radius
    return int(np.count_nonzero(np.diff(near.astype(int)) == 1) + near[0])


def test_self_crossing_loop_is_traversed():
    line, mask = curl(60.0, 100.0)
    model = cable_model_2d(mask)
    pts = model.curve.sample(4000)
    true_length = polyline_length(line)
    # the tips lie a radius beyond the centre line's ends
    assert abs(model.curve.length() - (true_length + 2 * 5.0)) < 0.03 * true_length
    to_curve, _ = cKDTree(pts).query(line)
    assert to_curve.max() < 2.0  # both lobes of the loop, and the loop's top
    assert passes(pts, crossing_point(line), 4.0) == 2  # straight through, twice
    # the superpixel walk alone cuts the loop off
    cut = cable_model_2d(mask, CableModelConfig(lobe_area_widths2=np.inf))
    assert cut.curve.length() < 0.75 * true_length


@pytest.mark.parametrize("shift", [0.0, 21.0])
def test_tight_fold_reaches_the_apex(shift):
    # the loop is narrower than the cable: the mask's lobe has no hole
    line, mask = curl(60.0, 70.0, shift=shift)
    model = cable_model_2d(mask)
    pts = model.curve.sample(4000)
    to_curve, _ = cKDTree(pts).query(line)
    apex = line[np.argmin(line[:, 1])]
    assert np.linalg.norm(pts - apex, axis=1).min() < 6.0
    assert to_curve.max() < 6.0  # the strands merge: the curve runs between them
    assert abs(model.curve.length() - polyline_length(line)) < 0.1 * polyline_length(line)


@pytest.mark.parametrize("swing", [0.0, 30.0])
def test_no_lobe_no_skeleton_walk(swing):
    # a straight cable and a gentle bend: the superpixel walk covers the mask
    t = np.linspace(-np.pi, np.pi, 4000)
    line = np.column_stack([320 + 60 * t, 240 + swing * np.sin(t)])
    v, u = np.mgrid[0:480, 0:640]
    d, _ = cKDTree(line).query(np.column_stack([u.ravel(), v.ravel()]))
    mask = (d <= 5.0).reshape(480, 640)
    width = cable_width(mask)
    assert uncovered_area(mask, line[::200], width) < width**2
    a = cable_model_2d(mask)
    b = cable_model_2d(mask, CableModelConfig(lobe_area_widths2=np.inf))
    np.testing.assert_allclose(a.curve.sample(50), b.curve.sample(50))


def test_skeleton_walk_ends_at_the_terminals():
    line, mask = curl(60.0, 100.0)
    path = skeleton_walk(mask, cable_width(mask), line[[0, -1]])
    assert path is not None
    assert np.linalg.norm(path[0] - line[0]) < 8.0
    assert np.linalg.norm(path[-1] - line[-1]) < 8.0
    assert passes(path, crossing_point(line), 8.0) == 2  # junction pixels left out
