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

from cablekit.detect.spline import resample_polyline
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


@dataclass(frozen=True)
class DistanceStack:
    """The distance maps of several views in one flat array, sampled in one call.

    Attributes
    ----------
    values : (sum h_i w_i,) float array
        Every view's window, row by row, one after the other.
    offset : (n,) int array
        Start of view ``i``'s window in ``values``.
    shape : (n, 2) int array
        ``(h_i, w_i)`` of each window.
    origin : (n, 2) float array
        Pixel ``(u, v)`` of each window's first value.
    image_size : (n, 2) float array
        ``(width, height)`` of each image.
    """

    values: np.ndarray
    offset: np.ndarray
    shape: np.ndarray
    origin: np.ndarray
    image_size: np.ndarray

    @classmethod
    def from_maps(cls, maps: list[DistanceMap]) -> DistanceStack:
        sizes = np.array([m.values.size for m in maps], dtype=np.int64)
        return cls(
            np.concatenate([m.values.ravel() for m in maps]),
            np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64),
            np.array([m.values.shape for m in maps], dtype=np.int64),
            np.stack([np.asarray(m.origin, dtype=np.float64) for m in maps]),
            np.array([m.image_size for m in maps], dtype=np.float64),
        )

    def sample(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`DistanceMap.sample` of every view at once.

        Parameters
        ----------
        uv : (n, N, 2) float array
            Pixels ``(u, v)`` per view; NaN counts as not observed.

        Returns
        -------
        d : (n, N) float array
        grad : (n, N, 2) float array
        observed : (n, N) bool array
        """
        uv = np.asarray(uv, dtype=np.float64)
        h = self.shape[:, 0, None]
        w = self.shape[:, 1, None]
        x = uv[..., 0] - self.origin[:, 0, None]
        y = uv[..., 1] - self.origin[:, 1, None]
        W, H = self.image_size[:, 0, None], self.image_size[:, 1, None]
        with np.errstate(invalid="ignore"):
            observed = (
                (x >= 0)
                & (x < w - 1)
                & (y >= 0)
                & (y < h - 1)
                & (uv[..., 0] >= -0.5)
                & (uv[..., 0] <= W - 0.5)
                & (uv[..., 1] >= -0.5)
                & (uv[..., 1] <= H - 0.5)
            )
        x = np.where(observed, x, 0.0)
        y = np.where(observed, y, 0.0)
        c0 = np.minimum(x.astype(np.int64), w - 2)
        r0 = np.minimum(y.astype(np.int64), h - 2)
        fx, fy = x - c0, y - r0
        k = self.offset[:, None] + r0 * w + c0
        v = self.values
        v00, v01 = v[k], v[k + 1]
        v10, v11 = v[k + w], v[k + w + 1]
        observed &= np.isfinite(v00) & np.isfinite(v01) & np.isfinite(v10) & np.isfinite(v11)
        d = (1 - fx) * (1 - fy) * v00 + fx * (1 - fy) * v01 + (1 - fx) * fy * v10 + fx * fy * v11
        gx = (1 - fy) * (v01 - v00) + fy * (v11 - v10)
        gy = (1 - fx) * (v10 - v00) + fx * (v11 - v01)
        d = np.where(observed, d, 0.0)
        grad = np.stack([np.where(observed, gx, 0.0), np.where(observed, gy, 0.0)], axis=-1)
        return d, grad, observed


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
    k = np.clip(np.asarray(vertex)[:, None] + np.arange(-reach, reach), 0, m - 2)  # (N, 2 reach)
    a = polyline[k]
    ab = polyline[k + 1] - a
    rel = points[:, None, :] - a
    t = (rel * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12)
    t = np.clip(t, 0.0, 1.0)
    rel -= t[..., None] * ab  # point - foot
    dist2 = (rel * rel).sum(-1)
    best = dist2.argmin(axis=1)
    rows = np.arange(len(points))
    r, d = rel[rows, best], np.sqrt(dist2[rows, best])
    e = ab[rows, best]
    cross = e[:, 0] * r[:, 1] - e[:, 1] * r[:, 0]
    return np.where(cross >= 0, d, -d)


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
    # the window: the curve's bounding box plus the margin, inside the image plus the margin
    # (a 2D spline thrown far off by a bad mask must not allocate its whole extent)
    size = np.asarray(image_size, dtype=np.float64)
    lo = np.clip(np.floor(poly.min(axis=0) - margin), -margin, size + margin)
    hi = np.clip(np.ceil(poly.max(axis=0) + margin), -margin, size + margin)
    w, h = int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1
    raster = np.full((h, w), -1, dtype=np.int64)
    cells = np.round(poly - lo).astype(int)
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < w) & (cells[:, 1] >= 0) & (cells[:, 1] < h)
    if not inside.any():  # the curve never comes near the image: nothing is observed
        empty = np.full((max(h, 2), max(w, 2)), np.nan)
        return DistanceMap(empty, lo, (int(image_size[0]), int(image_size[1])), poly)
    raster[cells[inside, 1], cells[inside, 0]] = np.flatnonzero(inside)
    approx, (ri, ci) = ndimage.distance_transform_edt(raster < 0, return_indices=True)
    vertex = raster[ri, ci].ravel()
    uu, vv = np.meshgrid(np.arange(w) + lo[0], np.arange(h) + lo[1])
    grid = np.column_stack([uu.ravel(), vv.ravel()])
    # exact values in a band around the line (NaN beyond: not observed)
    band = np.flatnonzero(approx.ravel() <= margin)
    values = np.full(h * w, np.nan)
    values[band] = signed_segment_distance(grid[band], poly, vertex[band], reach=2)
    values = values.reshape(h, w)
    return DistanceMap(values, lo, (int(image_size[0]), int(image_size[1])), poly)
