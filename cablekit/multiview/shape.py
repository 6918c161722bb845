"""3D cable shape from 2D splines in several calibrated views (Sec. III of the multi-view paper).

Steps: correspondence (:mod:`cablekit.multiview.correspondence`), rays and
nearest-point triangulation of every sample (Eq. 2-5), least-squares 3D
B-spline (Eq. 6), reprojection error (Eq. 7-9) and the grasp at ``u = 0.5``.
With ``correspondence="epipolar"`` observations and views whose reprojection
error exceeds ``reject_px`` (2 px) are dropped and the samples re-triangulated.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cablekit.detect.spline import BSplineCurve, chord_length_parameters, fit_bspline
from cablekit.errors import InputError
from cablekit.multiview.choices import CORRESPONDENCES
from cablekit.multiview.correspondence import (
    EpipolarConfig,
    View,
    epipolar_correspondences,
    same_parameter_correspondences,
)
from cablekit.multiview.grasp import SplineGrasp, grasp_from_spline
from cablekit.multiview.joint import JointConfig, joint_spline
from cablekit.multiview.orientation import orient_curves_consistently
from cablekit.multiview.reprojection import (
    ReprojectionSummary,
    reprojection_errors,
    summarize_errors,
)
from cablekit.multiview.triangulate import nearest_points, nearest_points_or_nan, view_rays


@dataclass(frozen=True)
class ShapeConfig:
    """Settings of :func:`estimate_shape`.

    Attributes
    ----------
    correspondence : str
        ``"epipolar"`` (matching along epipolar lines with 2 px rejection) or
        ``"same_parameter"`` (the paper's assumption, no rejection).
    n_samples : int
        Samples ``n_s`` along the cable (the paper's Fig. 3 used 15; 50 averages
        the 2D noise better at no real cost).
    n_control : int
        Control points ``n_u`` of the 3D spline (Eq. 6).
    reject_px : float
        Observations and views with reprojection error above this are dropped
        (journal follow-up: 2 px); epipolar mode only.
    iterations : int
        Rounds of rejection and re-triangulation.
    min_views : int
        A sample needs at least this many observations to be triangulated.
    min_ray_angle_deg : float
        Rays spanning less than this angle count as parallel (Eq. 5 undefined).
    reference_view : int or None
        Reference view for epipolar matching; None = the middle view.
    grasp_u : float
        Spline parameter of the grasp (paper: 0.5).
    epipolar : EpipolarConfig
    refine : bool
        Refine the spline jointly against every view (:mod:`cablekit.multiview.joint`);
        False = the triangulated spline alone (the paper's method).
    joint : JointConfig
    min_orientation_agreement : float
        Views whose curve direction agrees less than this with their
        neighbours' (:func:`~cablekit.multiview.orientation.tangent_agreement`)
        cannot be oriented and are dropped.
    """

    correspondence: str = "epipolar"
    n_samples: int = 50
    n_control: int = 10
    reject_px: float = 2.0
    iterations: int = 3
    min_views: int = 2
    min_ray_angle_deg: float = 0.5
    reference_view: int | None = None
    grasp_u: float = 0.5
    epipolar: EpipolarConfig = field(default_factory=EpipolarConfig)
    refine: bool = True
    joint: JointConfig = field(default_factory=JointConfig)
    min_orientation_agreement: float = 0.3

    def __post_init__(self) -> None:
        if self.correspondence not in CORRESPONDENCES:
            raise InputError(
                f"correspondence: expected one of {', '.join(CORRESPONDENCES)}, "
                f"got {self.correspondence!r}"
            )
        if self.n_samples < 4:
            raise InputError(f"n_samples: expected at least 4, got {self.n_samples}")
        if self.n_control < 4:
            raise InputError(f"n_control: expected at least 4, got {self.n_control}")


@dataclass(frozen=True)
class ShapeEstimate:
    """Result of :func:`estimate_shape`.

    Attributes
    ----------
    spline : BSplineCurve
        3D cable spline ``q(u)``, metres, world frame.
    points : (n_s, 3) float array
        Triangulated samples ``x~_j`` (Eq. 5); NaN for samples left out.
    u : (n_s,) float array
        Spline parameter of each sample (NaN where left out).
    observations : (n_p, n_s, 2) float array
        2D samples ``p_ij`` (pixels); NaN where not seen.
    used : (n_p, n_s) bool array
        Observations kept after rejection.
    views_kept : (n_p,) bool array
        Views kept after rejection.
    errors : (n_p, n_s) float array
        ``e_ij = |p_ij - p~_ij|`` of the spline sample ``q(u_j)`` (Eq. 7-9), pixels,
        for every observation (used or not); NaN where not observed.
    summary : ReprojectionSummary
        Statistics of ``errors`` over the used observations.
    grasp : SplineGrasp
    correspondence : str
    views_oriented : (n_p,) bool array or None
        Views whose 2D curve could be oriented like the others (the rest are dropped).
    refined_from : str or None
        The start the joint refinement kept (``"triangulation"`` or ``"sweep"``);
        None without refinement.
    """

    spline: BSplineCurve
    points: np.ndarray
    u: np.ndarray
    observations: np.ndarray
    used: np.ndarray
    views_kept: np.ndarray
    errors: np.ndarray
    summary: ReprojectionSummary
    grasp: SplineGrasp
    correspondence: str
    views_oriented: np.ndarray | None = None
    refined_from: str | None = None


def triangulate_observations(
    views: list[View], observations: np.ndarray, used: np.ndarray, config: ShapeConfig
) -> np.ndarray:
    """Nearest point to the rays of every sample's used observations (Eq. 2-5), ``(n_s, 3)``.

    Samples with fewer than ``min_views`` used observations, or (near) parallel
    rays, are NaN.
    """
    obs = np.where(used[..., None], observations, np.nan)
    origins, directions = view_rays([v.camera for v in views], obs)
    weights = used.T.astype(np.float64)
    points = nearest_points_or_nan(origins, directions, weights, config.min_ray_angle_deg)
    points[used.sum(axis=0) < config.min_views] = np.nan
    return points


def point_errors(cameras: list, points: np.ndarray, observations: np.ndarray) -> np.ndarray:
    """Reprojection errors (Eq. 7-9) of triangulated points, ``(n_p, n_s)``; NaN for NaN points."""
    ok = np.isfinite(points).all(axis=1)
    err = reprojection_errors(cameras, np.where(ok[:, None], points, 0.0), observations)
    err[:, ~ok] = np.nan
    return err


def reject_outliers(
    views: list[View], observations: np.ndarray, used: np.ndarray, config: ShapeConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drop observations, then views, above ``reject_px`` of reprojection error.

    Per round: triangulate, drop every observation whose triangulated point
    reprojects more than ``reject_px`` away; at the end drop every view whose
    mean error still exceeds it.

    Returns
    -------
    points : (n_s, 3) float array
    used : (n_p, n_s) bool array
    views_kept : (n_p,) bool array
    """
    cameras = [v.camera for v in views]
    used = used.copy()
    points = triangulate_observations(views, observations, used, config)
    err = point_errors(cameras, points, observations)
    for _ in range(max(0, config.iterations)):
        bad = used & (err > config.reject_px)
        if not bad.any():
            break
        used &= ~bad
        points = triangulate_observations(views, observations, used, config)
        err = point_errors(cameras, points, observations)
    summary = summarize_errors(np.where(used, err, np.nan))
    views_kept = ~(summary.per_view > config.reject_px)
    if not views_kept.all():
        used &= views_kept[:, None]
        points = triangulate_observations(views, observations, used, config)
    return points, used, views_kept & used.any(axis=1)


def fit_shape_spline(
    points: np.ndarray, u: np.ndarray | None, n_control: int
) -> tuple[BSplineCurve, np.ndarray]:
    """3D B-spline through the triangulated samples, ``q_v = B^# x~_v`` (Eq. 6).

    Parameters
    ----------
    points : (n_s, 3) float array
        Ordered samples, NaN rows skipped.
    u : (n_s,) float array or None
        Their parameters (the paper's shared ``u_j``); None = chord length of the
        valid samples.
    n_control : int

    Returns
    -------
    spline : BSplineCurve
    u : (n_s,) float array
        Parameter of each sample, NaN for the skipped ones.
    """
    ok = np.isfinite(points).all(axis=1)
    if ok.sum() < 4:
        raise InputError(
            f"views: only {int(ok.sum())} cable samples could be triangulated, need at least 4; "
            "check that the views overlap and the cameras are calibrated"
        )
    uu = np.full(len(points), np.nan)
    if u is None:
        uu[ok] = chord_length_parameters(points[ok])
    else:
        uu[ok] = np.asarray(u, dtype=np.float64)[ok]
    spline = fit_bspline(points[ok], uu[ok], n_control=n_control)
    return spline, uu


def triangulated_shape(
    views: list[View], reference: int, cfg: ShapeConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, BSplineCurve, np.ndarray]:
    """Correspondence, triangulation and the Eq. 6 spline of oriented views.

    Returns
    -------
    observations, used, views_kept, points, spline, u
        As the fields of :class:`ShapeEstimate`.
    """
    cameras = [v.camera for v in views]
    if cfg.correspondence == "same_parameter":
        obs = same_parameter_correspondences(views, cfg.n_samples)
        origins, directions = view_rays(cameras, obs)
        points = nearest_points(origins, directions, min_angle_deg=cfg.min_ray_angle_deg)
        used = np.ones(obs.shape[:2], dtype=bool)
        views_kept = np.ones(len(views), dtype=bool)
        spline, u = fit_shape_spline(points, np.linspace(0.0, 1.0, cfg.n_samples), cfg.n_control)
    else:
        obs = epipolar_correspondences(views, cfg.n_samples, reference, cfg.epipolar)
        used = np.isfinite(obs).all(axis=2)
        points, used, views_kept = reject_outliers(views, obs, used, cfg)
        spline, u = fit_shape_spline(points, None, cfg.n_control)
    return obs, used, views_kept, points, spline, u


def curve_reprojection_errors(
    views: list[View], spline: BSplineCurve, observations: np.ndarray
) -> np.ndarray:
    """Distance (pixels) of every observation to the projected 3D curve, ``(n_p, n_s)``.

    The refined spline's parameters no longer match the triangulated samples',
    so each observation is compared with the nearest point of the projection.
    """
    dense = spline.sample(600)
    out = np.full(observations.shape[:2], np.nan)
    for i, v in enumerate(views):
        ok = np.isfinite(observations[i]).all(axis=1)
        if not ok.any():
            continue
        uv, _ = v.camera.project(dense)
        uv = uv[np.isfinite(uv).all(axis=1)]
        if len(uv) >= 2:
            out[i, ok] = polyline_distance(observations[i, ok], uv)
    return out


def polyline_distance(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance (pixels) of points to a 2D polyline: nearest vertex (k-d tree), then its segments."""
    from scipy.spatial import cKDTree

    from cablekit.detect.spline import resample_polyline
    from cablekit.multiview.distance import signed_segment_distance

    poly = resample_polyline(polyline, 1.0)
    if len(poly) < 2:
        return np.linalg.norm(points - poly[0], axis=1)
    vertex = cKDTree(poly).query(points)[1]
    return np.abs(signed_segment_distance(points, poly, vertex, reach=2))


def view_disagreement(views: list[View], spline: BSplineCurve, n: int = 200) -> np.ndarray:
    """Median distance (pixels) from each view's 2D curve to the projected 3D curve, ``(n_p,)``."""
    dense = spline.sample(600)
    out = np.full(len(views), np.inf)
    for i, v in enumerate(views):
        uv, _ = v.camera.project(dense)
        uv = uv[np.isfinite(uv).all(axis=1)]
        if len(uv) >= 2:
            out[i] = float(np.median(polyline_distance(v.curve.sample(n), uv)))
    return out


def refine_and_reject(
    views: list[View], start: BSplineCurve | None, reference: int, cfg: ShapeConfig
) -> tuple[BSplineCurve, str, np.ndarray]:
    """Joint refinement; views still off by more than ``reject_px`` are dropped and it is rerun.

    Returns
    -------
    spline : BSplineCurve
    start : str
        The start the refinement kept.
    kept : (n_p,) bool array
        Views the final spline was refined against.
    """
    joint = joint_spline(views, start, reference, cfg.joint)
    off = view_disagreement(views, joint.spline)
    kept = off <= cfg.reject_px
    if kept.all() or kept.sum() < 2 or not kept[reference]:
        return joint.spline, joint.start, np.ones(len(views), dtype=bool)
    sub = [v for v, k in zip(views, kept, strict=True) if k]
    again = joint_spline(sub, joint.spline, int(kept[:reference].sum()), cfg.joint)
    return again.spline, again.start, kept


def estimate_shape(views: list[View], config: ShapeConfig | None = None) -> ShapeEstimate:
    """3D spline of the cable from its 2D splines in ``n_p >= 2`` views (Sec. III).

    Steps: orient every view's 2D curve the same way along the cable (dropping
    views that cannot be), correspondence and triangulation (Eq. 2-6), then,
    with ``config.refine``, the joint refinement of the spline against every
    view (:func:`cablekit.multiview.joint.joint_spline`).

    Parameters
    ----------
    views : list of View
        Cameras with poses and 2D cable splines, in trajectory order.
    config : ShapeConfig, optional

    Returns
    -------
    ShapeEstimate
    """
    cfg = config or ShapeConfig()
    if len(views) < 2:
        raise InputError(f"views: expected at least 2 views, got {len(views)}")
    reference = len(views) // 2 if cfg.reference_view is None else int(cfg.reference_view)
    if not 0 <= reference < len(views):
        raise InputError(f"reference_view: expected an index in [0, {len(views)}), got {reference}")
    orientation = orient_curves_consistently(
        [v.curve for v in views], reference, cfg.min_orientation_agreement
    )
    keep = np.flatnonzero(orientation.oriented)
    if len(keep) < 2:
        raise InputError(
            f"views: only {len(keep)} of {len(views)} views could be oriented along the cable, "
            "need at least 2"
        )
    oriented = [
        View(views[i].camera, orientation.curves[i], views[i].unknown, views[i].unknown_radius_px)
        for i in keep
    ]
    ref = int(np.flatnonzero(keep == reference)[0])
    n_p = len(views)
    try:
        obs_k, used_k, kept_k, points, spline, u = triangulated_shape(oriented, ref, cfg)
    except InputError:
        if not cfg.refine:
            raise
        obs_k = np.full((len(keep), cfg.n_samples, 2), np.nan)
        used_k = np.zeros(obs_k.shape[:2], dtype=bool)
        kept_k = np.zeros(len(keep), dtype=bool)
        points = np.full((cfg.n_samples, 3), np.nan)
        spline, u = None, np.full(cfg.n_samples, np.nan)
    obs = np.full((n_p, *obs_k.shape[1:]), np.nan)
    obs[keep] = obs_k
    used = np.zeros(obs.shape[:2], dtype=bool)
    used[keep] = used_k
    views_kept = np.zeros(n_p, dtype=bool)
    views_kept[keep] = kept_k
    refined_from = None
    if cfg.refine:
        spline, refined_from, agree = refine_and_reject(oriented, spline, ref, cfg)
        views_kept[keep] = agree
        used[keep] &= agree[:, None]
        errors = np.full(obs.shape[:2], np.nan)
        errors[keep] = curve_reprojection_errors(oriented, spline, obs_k)
    else:
        cameras = [v.camera for v in oriented]
        errors = np.full(obs.shape[:2], np.nan)
        errors[keep] = reprojection_errors(cameras, spline(np.nan_to_num(u)), obs_k)
        errors[:, ~np.isfinite(u)] = np.nan
    summary = summarize_errors(np.where(used, errors, np.nan))
    return ShapeEstimate(
        spline=spline,
        points=points,
        u=u,
        observations=obs,
        used=used,
        views_kept=views_kept,
        errors=errors,
        summary=summary,
        grasp=grasp_from_spline(spline, cfg.grasp_u),
        correspondence=cfg.correspondence,
        views_oriented=orientation.oriented,
        refined_from=refined_from,
    )
