"""Signed distance to a view's 2D cable centre line, sampled sub-pixel with its gradient.

The joint refinement (:mod:`cablekit.multiview.refine`) and the depth sweep
(:mod:`cablekit.multiview.sweep`) score a projected 3D curve by how far it
falls from each view's 2D centre line. The distance is precomputed once per
view on the pixels of a band around the curve and sampled bilinearly; farther
samples count as not observed. It is *signed* (positive on the left of the curve's
direction): an unsigned distance has a kink on the line that bilinear
interpolation blunts into a flat valley a pixel wide, while the signed one is
linear across the line and interpolates exactly there.

Exact distances: the nearest cell of a 1-pixel raster of the curve
(:func:`scipy.ndimage.distance_transform_edt` with indices) names a curve
vertex; the distance is then taken to the polyline segments around it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from cablekit.errors import InputError


@dataclass(frozen=True)
class DistanceMap:
    """Signed distance (pixels) to a 2D centre line on a pixel window.

    Attributes
    ----------
    values : (h, w) float array
        Signed distance at the pixel centres of the window, pixels.
    origin : (2,) float array
        Pixel ``(u, v)`` of ``values[0, 0]``.
    image_size : (2,) int tuple
        ``(width, height)`` of the image; samples outside it are not observed.
    polyline : (M, 2) float array
        The centre line, pixels ``(u, v)``, about 1 pixel apart.
    """

    values: np.ndarray
    origin: np.ndarray
    image_size: tuple[int, int]
    polyline: np.ndarray

    def sample(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bilinear signed distance and its gradient at pixels ``(u, v)``.

        Parameters
        ----------
        uv : (N, 2) float array

        Returns
        -------
        d : (N,) float array
            Signed distance, pixels (0 where not observed).
        grad : (N, 2) float array
            ``(dd/du, dd/dv)`` of the bilinear interpolant (0 where not observed).
        observed : (N,) bool array
            Inside the image and the window, finite.
        """
        uv = np.asarray(uv, dtype=np.float64)
        h, w = self.values.shape
        x = uv[:, 0] - self.origin[0]
        y = uv[:, 1] - self.origin[1]
        W, H = self.image_size
        with np.errstate(invalid="ignore"):
            observed = (
                (x >= 0)
                & (x < w - 1)
                & (y >= 0)
                & (y < h - 1)
                & (uv[:, 0] >= -0.5)
                & (uv[:, 0] <= W - 0.5)
                & (uv[:, 1] >= -0.5)
                & (uv[:, 1] <= H - 0.5)
            )
        x = np.where(observed, x, 0.0)
        y = np.where(observed, y, 0.0)
        c0 = np.minimum(x.astype(int), w - 2)
        r0 = np.minimum(y.astype(int), h - 2)
        fx, fy = x - c0, y - r0
        v = self.values
        v00, v01 = v[r0, c0], v[r0, c0 + 1]
        v10, v11 = v[r0 + 1, c0], v[r0 + 1, c0 + 1]
        observed &= np.isfinite(v00) & np.isfinite(v01) & np.isfinite(v10) & np.isfinite(v11)
        d = (1 - fx) * (1 - fy) * v00 + fx * (1 - fy) * v01 + (1 - fx) * fy * v10 + fx * fy * v11
        gx = (1 - fy) * (v01 - v00) + fy * (v11 - v10)
        gy = (1 - fx) * (v10 - v00) + fx * (v11 - v01)
        grad = np.column_stack([gx, gy])
        d = np.where(observed, d, 0.0)
        grad[~observed] = 0.0
        grad = np.nan_to_num(grad)
        return d, grad, observed


def resample_polyline(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points ``spacing`` apart (same unit) along an ordered polyline, ``(M, D)``."""
    p = np.asarray(points, dtype=np.float64)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    if s[-1] <= 0:
        return p[:1]
    t = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / spacing)) + 1))
    return np.column_stack([np.interp(t, s, p[:, k]) for k in range(p.shape[1])])


def signed_segment_distance(
    points: np.ndarray, polyline: np.ndarray, vertex: np.ndarray, reach: int = 3
) -> np.ndarray:
    """Signed distance of points to the polyline segments near a given vertex, ``(N,)``.

    Parameters
    ----------
    points : (N, 2) float array
    polyline : (M, 2) float array, M >= 2
    vertex : (N,) int array
        A vertex near each point's nearest point.
    reach : int
        Segments ``vertex - reach .. vertex + reach`` are tried.

    Returns
    -------
    (N,) float array, positive where ``(segment direction) x (point - foot) > 0``.
    """
    m = len(polyline)
    best = np.full(len(points), np.inf)
    signed = np.zeros(len(points))
    for off in range(-reach, reach):
        k = np.clip(vertex + off, 0, m - 2)
        a, b = polyline[k], polyline[k + 1]
        ab = b - a
        t = np.clip(((points - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0, 1)
        foot = a + t[:, None] * ab
        rel = points - foot
        dist = np.linalg.norm(rel, axis=1)
        cross = ab[:, 0] * rel[:, 1] - ab[:, 1] * rel[:, 0]
        better = dist < best
        best = np.where(better, dist, best)
        signed = np.where(better, np.where(cross >= 0, dist, -dist), signed)
    return signed


def centreline_distance_map(
    curve_px: np.ndarray, image_size: tuple[int, int], margin: float = 12.0
) -> DistanceMap:
    """The :class:`DistanceMap` of a 2D centre line over its bounding box plus ``margin``.

    Parameters
    ----------
    curve_px : (N, 2) float array
        Dense ordered points of the centre line, pixels ``(u, v)`` (undistorted).
    image_size : (width, height)
    margin : float
        Width of the band around the curve where the distance is computed,
        pixels; samples farther away are not observed.
    """
    pts = np.asarray(curve_px, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2 or not np.isfinite(pts).all():
        raise InputError(f"curve_px: expected (N >= 2, 2) finite points, got shape {pts.shape}")
    poly = resample_polyline(pts, 1.0)
    if len(poly) < 2:
        poly = np.vstack([pts[0], pts[0] + [1e-3, 0.0]])
    lo = np.floor(poly.min(axis=0) - margin)
    hi = np.ceil(poly.max(axis=0) + margin)
    w, h = int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1
    raster = np.full((h, w), -1, dtype=np.int64)
    cells = np.round(poly - lo).astype(int)
    raster[cells[:, 1], cells[:, 0]] = np.arange(len(poly))
    approx, (ri, ci) = ndimage.distance_transform_edt(raster < 0, return_indices=True)
    vertex = raster[ri, ci].ravel()
    uu, vv = np.meshgrid(np.arange(w) + lo[0], np.arange(h) + lo[1])
    grid = np.column_stack([uu.ravel(), vv.ravel()])
    # exact values in a band around the line (NaN beyond: not observed)
    band = np.flatnonzero(approx.ravel() <= margin)
    values = np.full(h * w, np.nan)
    values[band] = signed_segment_distance(grid[band], poly, vertex[band], reach=3)
    values = values.reshape(h, w)
    return DistanceMap(values, lo, (int(image_size[0]), int(image_size[1])), poly)
