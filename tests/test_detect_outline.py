"""The 2D centre line fitted to the mask's outline (detect/silhouette.py)."""

from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial import cKDTree

from cablekit.detect.model import CableModelConfig, cable_model_2d
from cablekit.detect.silhouette import OutlineFitConfig, fit_to_outline, outline_points

OFF = CableModelConfig(outline=OutlineFitConfig(enabled=False))


def tube(polyline: np.ndarray, radius: float, shape=(200, 260)) -> tuple[np.ndarray, np.ndarray]:
    """A union of discs along the polyline (pixel centres within ``radius`` of it), and
    the polyline sampled every quarter pixel."""
    pieces = []
    for a, b in itertools.pairwise(polyline):
        t = np.linspace(0.0, 1.0, int(np.linalg.norm(b - a) * 4) + 2)[:, None]
        pieces.append(a + t * (b - a))
    centre = np.vstack(pieces)
    yy, xx = np.mgrid[: shape[0], : shape[1]]
    dist = cKDTree(centre).query(np.column_stack([xx.ravel(), yy.ravel()]))[0]
    return dist.reshape(shape) <= radius, centre


def vee(angle_deg: float, arm: float = 110.0) -> np.ndarray:
    """A polyline with one sharp corner of ``angle_deg`` at (130, 150)."""
    a = np.deg2rad(angle_deg / 2.0)
    apex = np.array([130.0, 150.0])
    return np.array(
        [
            apex + arm * np.array([-np.sin(a), -np.cos(a)]),
            apex,
            apex + arm * np.array([np.sin(a), -np.cos(a)]),
        ]
    )


def test_outline_points_are_the_midpoints_of_the_pixel_cracks():
    mask = np.zeros((4, 5), dtype=bool)
    mask[1:3, 1:3] = True  # pixel centres (1..2, 1..2)
    pts = outline_points(mask)
    expected = {
        (0.5, 1.0),
        (2.5, 1.0),
        (0.5, 2.0),
        (2.5, 2.0),
        (1.0, 0.5),
        (2.0, 0.5),
        (1.0, 2.5),
        (2.0, 2.5),
    }
    assert {tuple(p) for p in pts.tolist()} == expected
    # the image border is no crack
    full = np.ones((3, 3), dtype=bool)
    assert outline_points(full).shape == (0, 2)


def test_a_corner_tighter_than_the_half_width_is_followed_not_cut():
    """A 60-degree corner of a tube 16 px wide: the cross-section midpoints cut it by 5 px;
    fitted to the outline, the centre line passes within a pixel of the apex."""
    polyline = vee(60.0)
    mask, centre = tube(polyline, 8.0)
    inner = centre[np.linalg.norm(centre - polyline[0], axis=1) > 20]
    inner = inner[np.linalg.norm(inner - polyline[2], axis=1) > 20]
    cut = cable_model_2d(mask, OFF).curve.sample(3000)
    fitted = cable_model_2d(mask).curve.sample(3000)
    assert cKDTree(cut).query(polyline[1])[0] > 3.0
    assert cKDTree(fitted).query(polyline[1])[0] < 1.0
    assert cKDTree(fitted).query(inner)[0].max() < 1.2
    # the tips stay at the mask's ends (a radius beyond the polyline's ends)
    ends = fitted[[0, -1]]
    tips = polyline[[0, 2]] + 8.0 * (polyline[[0, 2]] - polyline[1]) / 110.0
    assert np.sort(np.linalg.norm(ends[:, None] - tips[None], axis=2).min(axis=1)).max() < 1.5


def test_a_curve_that_explains_the_outline_is_kept_as_it_is():
    t = np.linspace(0.0, 1.0, 400)
    polyline = np.column_stack([30 + 200 * t, 100 + 30 * np.sin(2 * np.pi * t)])
    mask, _ = tube(polyline, 6.0)
    model = cable_model_2d(mask, OFF)
    assert fit_to_outline(model.curve, model.mask, model.width, model.gaps) is model.curve
    # the fit is refused where it would move the curve farther than allowed
    polyline = vee(60.0)
    mask, _ = tube(polyline, 8.0)
    model = cable_model_2d(mask, OFF)
    tight = OutlineFitConfig(max_shift_widths=0.05)
    assert fit_to_outline(model.curve, model.mask, model.width, (), tight) is model.curve
