"""Which 2D point of each view shows which 3D cable sample (Sec. III-B and beyond).

Two ways:

* :func:`same_parameter_correspondences`, the paper's assumption: the same
  portion of the cable is seen in every image, so sample ``j`` is the point of
  every 2D spline at the same fraction ``u_j`` of its length. Views that
  truncate or foreshorten the cable differently break it.
* :func:`epipolar_correspondences`: samples of a reference view are matched in
  every other view where their epipolar line crosses that view's 2D spline
  (the journal follow-up's approach). A crossing at a grazing angle, or none
  (the cable leaves that image), leaves the observation out.

Both return ``(n_p, n_s, 2)`` pixel observations, NaN where a sample is not
seen in a view. Pixels are as observed (distorted); epipolar geometry is done in
undistorted normalised coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.camera import Camera, invert_transform
from cablekit.detect.spline import BSplineCurve, chord_length_parameters
from cablekit.errors import InputError


@dataclass(frozen=True)
class View:
    """One image of the cable: the camera (with its pose) and the 2D cable spline.

    Parameters
    ----------
    camera : Camera
        Calibrated camera, ``world_T_camera`` set to this view's pose.
    curve : BSplineCurve
        2D spline ``p_i(u)`` of the cable in pixels ``(u, v)`` (Sec. II).
    unknown : tuple of (K, 2) float arrays
        Polylines (observed pixels) across stretches where the curve is
        interpolated, not seen (gaps bridged under a crossing cable); the
        joint refinement ignores the view within ``unknown_radius_px`` of them.
    unknown_radius_px : float
    """

    camera: Camera
    curve: BSplineCurve
    unknown: tuple[np.ndarray, ...] = ()
    unknown_radius_px: float = 0.0


def orient_curves(views: list[View], reference: int) -> list[View]:
    """Reverse the curves that run against the reference view's curve in the image.

    A curve is reversed when the vector from its start to its end points away
    from the reference curve's (views along a trajectory see the cable in similar
    directions).
    """
    ref = views[reference].curve
    d_ref = ref(1.0)[0] - ref(0.0)[0]
    out = []
    for view in views:
        d = view.curve(1.0)[0] - view.curve(0.0)[0]
        curve = view.curve.reversed() if float(d @ d_ref) < 0 else view.curve
        out.append(View(view.camera, curve, view.unknown, view.unknown_radius_px))
    return out


def same_parameter_correspondences(views: list[View], n_samples: int) -> np.ndarray:
    """Sample every 2D spline at the same length fractions ``u_j = j / (n_s - 1)`` (Sec. III-B).

    Returns
    -------
    (n_p, n_s, 2) float array of pixels ``p_ij = p_i(u_j)``.
    """
    fractions = np.linspace(0.0, 1.0, int(n_samples))
    return np.stack([v.curve(v.curve.arclength_parameters(fractions)) for v in views])


def essential_matrix(camera_from: Camera, camera_to: Camera) -> np.ndarray:
    """``E = [t]_x R`` with ``x_to^T E x_from = 0`` for normalised coordinates, (3, 3)."""
    T = invert_transform(camera_to.world_T_camera) @ camera_from.world_T_camera
    R, t = T[:3, :3], T[:3, 3]
    tx = np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])
    return tx @ R


@dataclass(frozen=True)
class EpipolarConfig:
    """Settings of :func:`epipolar_correspondences`.

    Attributes
    ----------
    n_curve_points : int
        Polyline resolution of each 2D spline for the line crossings.
    min_angle_deg : float
        Smallest angle between the epipolar line and the curve at a crossing;
        flatter crossings locate the match badly along the cable and are dropped.
    end_margin_px : float
        The reference samples start and stop this far (pixels, along the curve)
        from the reference curve's ends, where an occluder or the image border
        cuts the cable and the centre line is least certain.
    """

    n_curve_points: int = 600
    min_angle_deg: float = 15.0
    end_margin_px: float = 6.0


def _crossings(lines: np.ndarray, poly: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where lines cross a polyline: (line index, fractional vertex index, |sin angle|)."""
    homo = np.column_stack([poly, np.ones(len(poly))])
    s = lines @ homo.T  # (n_s, M) signed (unnormalised) distances
    change = (s[:, :-1] * s[:, 1:]) <= 0
    change &= (s[:, :-1] != 0) | (s[:, 1:] != 0)
    rows, k = np.nonzero(change)
    s0, s1 = s[rows, k], s[rows, k + 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(s0 != s1, s0 / (s0 - s1), 0.0)
    seg = poly[k + 1] - poly[k]
    line_dir = np.column_stack([lines[rows, 1], -lines[rows, 0]])
    cross = np.abs(seg[:, 0] * line_dir[:, 1] - seg[:, 1] * line_dir[:, 0])
    sin = cross / np.maximum(np.linalg.norm(seg, axis=1) * np.linalg.norm(line_dir, axis=1), 1e-300)
    return rows, k + frac, sin


def epipolar_correspondences(
    views: list[View],
    n_samples: int,
    reference: int,
    config: EpipolarConfig | None = None,
) -> np.ndarray:
    """Match samples of the reference view along epipolar lines in every other view.

    The ``n_s`` samples are evenly spaced along the reference curve (less
    ``end_margin_px`` at both ends); in view ``i`` it is where the epipolar line of that sample crosses the
    view's curve, the crossing nearest to the same length fraction when the
    line crosses the curve several times.

    Parameters
    ----------
    views : list of n_p View
    n_samples : int
        Number of samples ``n_s`` along the reference curve.
    reference : int
        Index of the reference view.
    config : EpipolarConfig, optional

    Returns
    -------
    (n_p, n_s, 2) float array of pixels; NaN where unmatched.
    """
    cfg = config or EpipolarConfig()
    if not 0 <= reference < len(views):
        raise InputError(f"reference: expected a view index in [0, {len(views)}), got {reference}")
    n_s = int(n_samples)
    ref = views[reference]
    margin = min(cfg.end_margin_px / max(ref.curve.length(), 1e-9), 0.25)
    fractions = np.linspace(margin, 1.0 - margin, n_s)
    ref_px = ref.curve(ref.curve.arclength_parameters(fractions))
    ref_xy = np.column_stack([ref.camera.normalized_coordinates(ref_px), np.ones(n_s)])
    out = np.full((len(views), n_s, 2), np.nan)
    out[reference] = ref_px
    min_sin = np.sin(np.deg2rad(cfg.min_angle_deg))
    u_grid = np.linspace(0.0, 1.0, cfg.n_curve_points)
    for i, view in enumerate(views):
        if i == reference:
            continue
        px = view.curve(u_grid)
        poly = view.camera.normalized_coordinates(px)
        lines = ref_xy @ essential_matrix(ref.camera, view.camera).T
        rows, pos, sin = _crossings(lines, poly)
        keep = sin >= min_sin
        rows, pos = rows[keep], pos[keep]
        if rows.size == 0:
            continue
        arc = chord_length_parameters(px)
        k = np.minimum(pos.astype(int), cfg.n_curve_points - 2)
        f = pos - k
        arc_at = arc[k] * (1 - f) + arc[k + 1] * f
        cost = np.abs(arc_at - fractions[rows])
        order = np.lexsort((cost, rows))
        first = np.ones(order.size, dtype=bool)
        first[1:] = rows[order][1:] != rows[order][:-1]
        best = order[first]
        out[i, rows[best]] = px[k[best]] * (1 - f[best, None]) + px[k[best] + 1] * f[best, None]
    return out
