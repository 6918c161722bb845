"""The 3D curve from all views at once: orientation, depth sweep, joint refinement.

:func:`joint_spline` takes the oriented views and a triangulated starting
spline (or none), builds each view's distance map, starts a second candidate
from the depth sweep along the reference view's rays
(:mod:`cablekit.multiview.sweep`), and refines against every view
(:mod:`cablekit.multiview.refine`) the one whose robust cost is lower.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from cablekit.detect.spline import BSplineCurve, fit_bspline, resample_polyline
from cablekit.errors import InputError
from cablekit.multiview.correspondence import View
from cablekit.multiview.distance import DistanceMap, centreline_distance_map
from cablekit.multiview.projection import PinholeViews
from cablekit.multiview.refine import (
    RefineConfig,
    ViewData,
    curve_tips,
    refine_spline,
    start_cost,
)
from cablekit.multiview.sweep import SweepConfig, depth_sweep


@dataclass(frozen=True)
class JointConfig:
    """Settings of :func:`joint_spline`.

    Attributes
    ----------
    refine : RefineConfig
    sweep : SweepConfig
    curve_points : int
        Dense points of each view's 2D curve.
    sweep_samples : int
        Samples of the reference curve in the depth sweep.
    """

    refine: RefineConfig = field(default_factory=RefineConfig)
    sweep: SweepConfig = field(default_factory=SweepConfig)
    curve_points: int = 400
    sweep_samples: int = 60


@dataclass(frozen=True)
class JointResult:
    """Result of :func:`joint_spline`.

    Attributes
    ----------
    spline : BSplineCurve
        Refined 3D spline, metres.
    start : str
        Which start won: ``"triangulation"`` or ``"sweep"``.
    cost : float
        Final robust cost of the winner.
    """

    spline: BSplineCurve
    start: str
    cost: float


def undistorted_curves(views: list[View], n: int) -> list[np.ndarray]:
    """Dense 2D curve of every view in undistorted pixels, ``n`` points each."""
    out = []
    for v in views:
        px = v.curve.sample(n)
        out.append(v.camera.undistort_pixels(px) if v.camera.has_distortion else px)
    return out


def view_data(views: list[View], curves: list[np.ndarray], config: JointConfig) -> list[ViewData]:
    """Distance map, curve and tips of every view; its unknown stretches left out of both."""
    out = []
    for v, c in zip(views, curves, strict=True):
        size = (v.camera.width, v.camera.height)
        dmap, known = centreline_distance_map(c, size), None
        if v.unknown and v.unknown_radius_px > 0:
            gaps = [
                v.camera.undistort_pixels(g) if v.camera.has_distortion else g for g in v.unknown
            ]
            dmap, known = hide_unknown(dmap, c, gaps, v.unknown_radius_px)
        out.append(ViewData(dmap, c, curve_tips(c, size, config.refine.border_px), known=known))
    return out


def hide_unknown(
    dmap: DistanceMap, curve_px: np.ndarray, gaps: list[np.ndarray], radius_px: float
) -> tuple[DistanceMap, np.ndarray]:
    """The distance map with pixels near the gaps not observed, and the curve points seen.

    Parameters
    ----------
    dmap : DistanceMap
    curve_px : (M, 2) float array
        The view's dense 2D curve, undistorted pixels.
    gaps : list of (K, 2) float arrays
        Polylines across the unknown stretches, undistorted pixels.
    radius_px : float
        Pixels (and curve points) within this distance of a gap are unknown.

    Returns
    -------
    dmap : DistanceMap
        Values NaN (not observed) near the gaps.
    known : (M,) bool array
        Curve points farther than ``radius_px`` from every gap.
    """
    pts = np.vstack([resample_polyline(g, 1.0) for g in gaps])
    tree = cKDTree(pts)
    known = ~np.isfinite(tree.query(curve_px, distance_upper_bound=radius_px)[0])
    h, w = dmap.values.shape
    lo = np.clip(np.floor(pts.min(axis=0) - radius_px - dmap.origin).astype(int), 0, [w, h])
    hi = np.clip(np.ceil(pts.max(axis=0) + radius_px - dmap.origin).astype(int) + 1, 0, [w, h])
    values = dmap.values.copy()
    if (hi > lo).all():
        uu, vv = np.meshgrid(np.arange(lo[0], hi[0]), np.arange(lo[1], hi[1]))
        grid = np.column_stack([uu.ravel(), vv.ravel()]) + dmap.origin
        near = np.isfinite(tree.query(grid, distance_upper_bound=radius_px)[0])
        block = values[lo[1] : hi[1], lo[0] : hi[0]]
        block[near.reshape(block.shape)] = np.nan
    return DistanceMap(values, dmap.origin, dmap.image_size, dmap.polyline), known


def depth_interval(views: PinholeViews, spline: BSplineCurve | None) -> tuple[float, float]:
    """Depths searched by the sweep: around the starting spline's, else 5 cm to 5 m."""
    if spline is None:
        return 0.05, 5.0
    z = views.project(spline.sample(50), False)[2]
    z = z[np.isfinite(z) & (z > 0)]
    if z.size == 0:
        return 0.05, 5.0
    return 0.6 * float(np.percentile(z, 2)), 1.6 * float(np.percentile(z, 98))


def joint_spline(
    views: list[View],
    start: BSplineCurve | None,
    reference: int,
    config: JointConfig | None = None,
) -> JointResult:
    """Refine the 3D spline against all views from the better of two starts.

    Parameters
    ----------
    views : list of View
        Oriented consistently (:mod:`cablekit.multiview.orientation`), in trajectory order.
    start : BSplineCurve or None
        Triangulated starting spline (metres), if any.
    reference : int
        View whose rays the depth sweep follows.
    config : JointConfig, optional
    """
    cfg = config or JointConfig()
    if len(views) < 2:
        raise InputError(f"views: expected at least 2 views, got {len(views)}")
    pin = PinholeViews.from_cameras([v.camera for v in views])
    curves = undistorted_curves(views, cfg.curve_points)
    data = view_data(views, curves, cfg)
    starts: dict[str, BSplineCurve] = {}
    if start is not None:
        starts["triangulation"] = start
    others = [i for i in range(len(views)) if i != reference]
    ref_curve = curves[reference]
    idx = np.linspace(0, len(ref_curve) - 1, cfg.sweep_samples).round().astype(int)
    ref_pin = PinholeViews.from_cameras([views[reference].camera])
    other_pin = PinholeViews.from_cameras([views[i].camera for i in others])
    pts, _ = depth_sweep(
        ref_pin,
        ref_curve[idx],
        other_pin,
        [data[i].dmap for i in others],
        depth_interval(ref_pin, start),
        cfg.sweep,
    )
    starts["sweep"] = fit_bspline(pts, n_control=cfg.refine.n_control)
    # refine the start that fits the views better (robust cost before refinement)
    costs = {name: start_cost(spline, pin, data, cfg.refine) for name, spline in starts.items()}
    name = min(costs, key=costs.get)
    refined, res = refine_spline(starts[name], pin, data, cfg.refine)
    return JointResult(refined, name, float(res.cost))
