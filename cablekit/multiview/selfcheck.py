"""Does the 3D curve agree with what the views saw? A self-check without ground truth.

Reprojection error against matched samples stays small even when the shape is
wrong by centimetres (the matches move with the shape). The check here compares
the projected 3D curve with every view's evidence directly:

* **per-view coverage**: the share of the view's cable (its 2D centre line, and
  the medial axis of every mask component, so a part the 2D model missed still
  counts) within ``coverage_px`` of the projected curve;
* **per-view chamfer distance** (pixels): the mean of the distances from the
  projected curve (inside the image) to the 2D centre line and back; a point
  of the projection more than ``coverage_px`` from the 2D curve is measured to
  the mask's medial axis instead, when nearer (the 2D curve cuts across a loop
  that crosses itself in the image, the mask does not);
* **depth constraint**: at each point of the curve, how well the views fix it
  across the curve. View ``i`` constrains the direction ``g = n^T dpi_i/dX``
  (``n`` the 2D curve's normal); the smallest eigenvalue of ``sum g g^T`` in
  the plane normal to the 3D tangent gives a standard deviation for
  ``sigma_px`` of 2D noise. Where the cable's image runs along the epipolar
  lines in every view, or the views are close together, it is large;
* **kinks and loops no view supports**: 3D bends sharper than
  ``min_bend_radius`` whose projection is not matched by a comparably sharp
  bend of the 2D curve in any view, and 3D turning well above every view's.

The result states a confidence (``high``, ``medium``, ``low``) with the reasons.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree
from skimage.morphology import skeletonize

from cablekit.camera import Camera
from cablekit.detect.spline import BSplineCurve, resample_polyline

#: Gaps of one view's 2D curve: polylines (pixels) across them and the radius (pixels)
#: within which the curve there is interpolated, not seen.
Gaps = tuple[tuple[np.ndarray, ...], float]


@dataclass(frozen=True)
class SelfCheckConfig:
    """Thresholds of :func:`self_check`.

    The defaults were calibrated with ``benchmarks/multiview_selfcheck.py`` on
    the tuning captures (seeds 100 and 101 of every curve family, linear and
    circular, 2 to 30 views), and ``max_median_chamfer_px`` then lowered from
    0.24 to 0.22 after seeds 300 / 301 showed 3D loops along the linear baseline
    missed by 1.2-1.5 mm at 0.24 px. Recalibrated (issue 13) on seeds 400 / 401
    of every family and the crossing, 2 to 50 views, after the 2D curves got
    bridged across crossings and denser at tight bends: ``max_chamfer_px``
    0.6 -> 0.31 (3D loops along the linear baseline missed by 0.7 mm with one
    view at 0.35-0.40 px, clear passes at most 0.28 px), ``min_coverage``
    0.975 -> 0.96 (clear passes down to 0.973 at 50 views; the misses it would
    catch are caught by the chamfer too) and ``max_unconstrained_share``
    0.3 -> 0.25 (a crossing at 3 views missed with a 29 % stretch). On those
    seeds every miss is flagged (22), with 23 of 138 passes flagged too
    (cables along the linear baseline, 3D loops seen from the circular
    trajectory, 2-3 views).
    ``independent_views`` 7 (was unlimited) after the skeleton walk at image
    loops, on seeds 400-403 of ``loop3d`` and 400 / 401 of the rest: 3D loops
    along the linear baseline missed at 10-50 views (85-92 % within 2 mm)
    were flagged by the chamfer alone, 0.30-0.40 px against 0.31, their
    poorly constrained share shrinking with the view count (0.00-0.28) though
    the error does not; capped at 7 views it is 0.23-0.38 (0.28-0.38 at 15-50
    views) while s_bend, wave and crossing passes at 10-50 views stay at
    0.09-0.23. Every miss there stays flagged (33), 45 of 159 passes flagged
    (44 without the cap).
    Gap-aware prediction: a view no longer constrains the points it sees only through a
    bridged gap (:func:`predicted_sigma`). On the fresh seed 900 six crossings
    seen from the linear trajectory missed (90-95 % within 2 mm, the hidden
    stretch interpolated) with confidence medium; four are flagged by it.
    Without a threshold change, on seeds 400 / 401 it flags 3 more passes
    (25 -> 28 of 138) and no miss more.
    Hidden stretch: ``max_hidden_share`` 0.05. The two crossings left silent on seed
    900 (linear, 30 and 50 views) hide 12 % of the curve in every view, at the top
    of the cable's lift, and the views fix the stretch's ends to 1.5-3 mm across
    the cable; the fill is 2.7 mm off there. The circular crossings hide as much
    but their ends are fixed to 0.1-0.3 mm, and they pass. The 5 % is the share
    of the cable the target allows beyond 2 mm. Re-scored on the cached seeds
    (400-403, 700, 701, 800-802, 900-903) it flags every miss, and 12 more of
    the 801 passes.

    Attributes
    ----------
    coverage_px : float
        A point of a view's cable within this distance of the projected curve is covered.
    min_coverage : float
        A view covered less than this disagrees.
    max_chamfer_px : float
        A view whose chamfer distance exceeds this disagrees.
    sigma_px : float
        Assumed 2D centre-line noise, pixels.
    max_sigma_mm : float
        Points whose predicted error across the curve exceeds this are poorly constrained.
    independent_views : float
        Views beyond this many add no constraint to the predicted error
        (:func:`predicted_sigma`; ``inf``: every view counts).
    max_predicted_mm : float
        A median predicted error above this (millimetres) makes confidence low.
    max_median_chamfer_px : float
        The median chamfer distance over the views above this (pixels) makes
        confidence low: the curve cannot match every view at once, by more than
        the 2D centre lines' noise (about 0.15 px with clean masks).
    max_unconstrained_share : float
        Longest poorly constrained stretch (share of the curve) above which
        confidence is low: shorter ones are bridged by the rest of the curve.
    max_hidden_share : float
        A stretch seen by no view (hidden by a crossing cable in every view) longer
        than this share of the curve makes confidence low when the points on either
        side are poorly constrained (predicted error above ``max_sigma_mm``): the
        shape across it is then an interpolation the views cannot confirm, and the
        target allows only 5 % of the cable beyond 2 mm.
    min_bend_radius : float
        3D bends tighter than this (metres) are kinks unless a view shows them.
    loop_turn_deg : float
        3D turning this much above every view's 2D turning is an unsupported loop.
    n_points : int
        Points of the 3D curve examined.
    """

    coverage_px: float = 3.0
    min_coverage: float = 0.96
    max_chamfer_px: float = 0.31
    sigma_px: float = 0.3
    max_sigma_mm: float = 1.0
    independent_views: float = 7.0
    max_predicted_mm: float = 1.4
    max_median_chamfer_px: float = 0.22
    max_unconstrained_share: float = 0.25
    max_hidden_share: float = 0.05
    min_bend_radius: float = 0.008
    loop_turn_deg: float = 120.0
    n_points: int = 300


@dataclass(frozen=True)
class ViewCheck:
    """Agreement of the 3D curve with one view.

    Attributes
    ----------
    view : int
        Input index of the view.
    coverage : float
        Share of the view's cable within ``coverage_px`` of the projected curve.
    chamfer_px : float
        Mean of the distances curve-to-view and view-to-curve, pixels.
    agrees : bool
        ``coverage >= min_coverage`` and ``chamfer_px <= max_chamfer_px``.
    """

    view: int
    coverage: float
    chamfer_px: float
    agrees: bool

    def to_dict(self) -> dict:
        return {
            "view": self.view,
            "coverage": self.coverage,
            "chamfer_px": self.chamfer_px,
            "agrees": self.agrees,
        }


@dataclass(frozen=True)
class SelfCheck:
    """Result of :func:`self_check`.

    Attributes
    ----------
    views : list of ViewCheck
    unconstrained_share : float
        Longest stretch of the curve whose predicted error exceeds
        ``max_sigma_mm``, as a share of the curve.
    predicted_error_mm : float
        Median predicted error across the curve, millimetres.
    kinks : int
        Sharp 3D bends no view shows.
    unsupported_turn_deg : float
        3D turning in excess of the largest 2D turning of any view, degrees.
    confidence : str
        ``"high"``, ``"medium"`` or ``"low"``.
    warnings : list of str
        One line per problem found.
    hidden_share : float
        Longest stretch of the curve that no view sees, as a share of the curve.
    """

    views: list[ViewCheck]
    unconstrained_share: float
    predicted_error_mm: float
    kinks: int
    unsupported_turn_deg: float
    confidence: str
    warnings: list[str] = field(default_factory=list)
    hidden_share: float = 0.0

    def to_dict(self) -> dict:
        return {
            "confidence": self.confidence,
            "warnings": list(self.warnings),
            "predicted_error_mm": self.predicted_error_mm,
            "unconstrained_share": self.unconstrained_share,
            "unsupported_kinks": self.kinks,
            "unsupported_turn_deg": self.unsupported_turn_deg,
            "hidden_share": self.hidden_share,
            "min_view_coverage": min((v.coverage for v in self.views), default=None),
            "max_view_chamfer_px": max((v.chamfer_px for v in self.views), default=None),
            "views": [v.to_dict() for v in self.views],
        }


def mask_medial_axis(mask: np.ndarray, min_pixels: int = 20, factor: int = 2) -> np.ndarray:
    """Pixels ``(u, v)`` of the skeleton of every mask component of ``min_pixels`` or more, (K, 2).

    The skeleton is taken on the mask binned ``factor`` x ``factor`` (a bin is
    cable when any of its pixels is), which places it within about ``factor / 2``
    pixels of the full-resolution one at a fraction of the cost.
    """
    from scipy import ndimage

    m = np.asarray(mask, dtype=bool)
    rows = np.flatnonzero(m.any(axis=1))
    if rows.size == 0:
        return np.zeros((0, 2))
    cols = np.flatnonzero(m.any(axis=0))
    r0, c0 = rows[0] - rows[0] % factor, cols[0] - cols[0] % factor
    window = m[r0 : rows[-1] + 1, c0 : cols[-1] + 1]
    h, w = -(-window.shape[0] // factor) * factor, -(-window.shape[1] // factor) * factor
    padded = np.zeros((h + 2 * factor, w + 2 * factor), dtype=bool)
    padded[factor : factor + window.shape[0], factor : factor + window.shape[1]] = window
    small = padded.reshape(padded.shape[0] // factor, factor, -1, factor).any(axis=(1, 3))
    labels, n = ndimage.label(small, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return np.zeros((0, 2))
    sizes = np.bincount(labels.ravel()) * factor * factor
    keep = sizes >= min_pixels
    keep[0] = False
    rr, cc = np.nonzero(skeletonize(keep[labels]))
    u = (cc - 1) * factor + (factor - 1) / 2 + c0
    v = (rr - 1) * factor + (factor - 1) / 2 + r0
    return np.column_stack([u, v]).astype(np.float64)


def turning_deg(points: np.ndarray) -> float:
    """Total absolute turning of a polyline, degrees."""
    d = np.diff(points, axis=0)
    d = d[np.linalg.norm(d, axis=1) > 1e-12]
    if len(d) < 2:
        return 0.0
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return float(np.rad2deg(np.arccos(np.clip((d[1:] * d[:-1]).sum(1), -1, 1)).sum()))


def curvature(points: np.ndarray) -> np.ndarray:
    """Discrete curvature at the inner vertices of a polyline, ``(N - 2,)`` (1 / unit)."""
    a, b, c = points[:-2], points[1:-1], points[2:]
    ab, bc, ac = (np.linalg.norm(x, axis=1) for x in (b - a, c - b, c - a))
    if points.shape[1] == 2:
        cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    else:
        cross = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    return 2.0 * cross / np.maximum(ab * bc * ac, 1e-300)


def outside_gaps(points: np.ndarray, gaps: Gaps | None) -> np.ndarray:
    """Points (pixels) farther than the radius from every gap polyline, ``(N,)`` bool."""
    if gaps is None or not gaps[0] or gaps[1] <= 0 or len(points) == 0:
        return np.ones(len(points), dtype=bool)
    tree = cKDTree(np.vstack([resample_polyline(g, 1.0) for g in gaps[0]]))
    return ~np.isfinite(tree.query(points, distance_upper_bound=gaps[1])[0])


def view_agreement(
    camera: Camera,
    points: np.ndarray,
    curve_px: np.ndarray,
    axis_px: np.ndarray | None,
    config: SelfCheckConfig,
    gaps: Gaps | None = None,
) -> tuple[float, float]:
    """Coverage and chamfer distance (pixels) of the projected curve in one view.

    Where the view's curve was interpolated across a gap (``gaps``: its
    polylines and radius, pixels), neither the curve nor the projection is compared.
    """
    uv, _ = camera.project(points)
    ok = np.isfinite(uv).all(axis=1)
    inside = ok & camera.in_image(np.where(ok[:, None], uv, -1e6))
    if inside.sum() < 2:
        return 0.0, float("inf")
    proj = resample_polyline(uv[ok], 0.5)
    dense = resample_polyline(curve_px, 0.5)
    seen = uv[inside][outside_gaps(uv[inside], gaps)]
    to_curve = cKDTree(dense).query(seen)[0] if len(seen) else np.zeros(1)
    dense = dense[outside_gaps(dense, gaps)]
    if len(dense) == 0:
        return 0.0, float("inf")
    proj_tree = cKDTree(proj)
    from_curve = proj_tree.query(dense[:: max(1, len(dense) // 400)])[0]
    evidence = from_curve
    if axis_px is not None and len(axis_px):
        axis_px = axis_px[outside_gaps(axis_px, gaps)]
        evidence = np.concatenate([from_curve, proj_tree.query(axis_px)[0]])
        far = to_curve > config.coverage_px
        if far.any() and len(axis_px):
            # where the 2D curve took a shortcut the mask does not (a loop crossing
            # itself in the image), the projection may still run along the mask's axis
            to_curve[far] = np.minimum(to_curve[far], cKDTree(axis_px).query(seen[far])[0])
    coverage = float(np.mean(evidence <= config.coverage_px))
    return coverage, float(0.5 * (to_curve.mean() + from_curve.mean()))


def seen_in_view(
    camera: Camera, points: np.ndarray, gaps: Gaps | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Projections ``(N, 2)`` of 3D points and whether the view sees each, ``(N,)`` bool.

    A point is seen when it projects inside the image and not into a bridged gap
    of the view's 2D curve (``gaps``).
    """
    uv, _ = camera.project(points)
    ok = np.isfinite(uv).all(axis=1) & camera.in_image(np.nan_to_num(uv, nan=-1e6))
    if gaps is not None:
        ok &= outside_gaps(np.nan_to_num(uv, nan=-1e6), gaps)
    return uv, ok


def hidden_stretch(
    cameras: list[Camera], points: np.ndarray, gaps: list[Gaps | None] | None
) -> slice:
    """The longest run of curve points that no view sees (:func:`seen_in_view`), as a slice."""
    seen = np.zeros(len(points), dtype=bool)
    for k, cam in enumerate(cameras):
        seen |= seen_in_view(cam, points, gaps[k] if gaps is not None else None)[1]
    return longest_run_slice(~seen)


def anchor_sigma(sigma: np.ndarray, stretch: slice) -> float:
    """Predicted error (metres) of the worse-fixed end of a hidden stretch.

    On each side of ``stretch``, the median predicted error of as many points as
    the stretch is long; the larger of the two (an end of the curve counts as
    unconstrained). The interpolation across the stretch is no better fixed
    than its worse end.
    """
    n = stretch.stop - stretch.start
    sides = (
        sigma[max(0, stretch.start - n) : stretch.start],
        sigma[stretch.stop : stretch.stop + n],
    )
    return max(float(np.median(side)) if side.size else float("inf") for side in sides)


def predicted_sigma(
    cameras: list[Camera],
    points: np.ndarray,
    curves: list[np.ndarray],
    sigma_px: float,
    independent_views: float = np.inf,
    gaps: list[Gaps | None] | None = None,
) -> np.ndarray:
    """Predicted error across the curve at each point (metres) from the views' constraints, ``(N,)``.

    With ``n`` views the constraints are summed, then scaled by
    ``min(n, independent_views) / n``: the 2D curves' errors are not
    independent from view to view (a bend rasterised alike in neighbouring
    views), so views beyond that many do not shrink the error further. A view
    does not constrain the points it sees only through a bridged gap of its 2D
    curve (``gaps``, per view: hidden by a crossing cable); a stretch hidden in
    every view is constrained by none.
    """
    tang = np.gradient(points, axis=0)
    tang /= np.maximum(np.linalg.norm(tang, axis=1, keepdims=True), 1e-300)
    H = np.zeros((len(points), 3, 3))
    for k, (cam, curve) in enumerate(zip(cameras, curves, strict=True)):
        uv, ok = seen_in_view(cam, points, gaps[k] if gaps is not None else None)
        if not ok.any():
            continue
        k = np.clip(cKDTree(curve).query(uv[ok])[1], 1, len(curve) - 2)
        t2 = curve[k + 1] - curve[k - 1]
        n2 = np.column_stack([-t2[:, 1], t2[:, 0]]) / np.maximum(
            np.linalg.norm(t2, axis=1, keepdims=True), 1e-300
        )
        Y = (points[ok] - cam.center) @ cam.world_T_camera[:3, :3]
        z = Y[:, 2:3]
        J = np.zeros((ok.sum(), 2, 3))
        J[:, 0, 0] = cam.fx / z[:, 0]
        J[:, 0, 2] = -cam.fx * Y[:, 0] / z[:, 0] ** 2
        J[:, 1, 1] = cam.fy / z[:, 0]
        J[:, 1, 2] = -cam.fy * Y[:, 1] / z[:, 0] ** 2
        J = J @ cam.world_T_camera[:3, :3].T
        g = np.einsum("sa,sad->sd", n2, J)
        H[ok] += g[:, :, None] * g[:, None, :]
    helper = np.where(np.abs(tang[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(tang, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    E = np.stack([e1, np.cross(tang, e1)], axis=2)  # (N, 3, 2): the plane normal to the tangent
    H2 = np.einsum("nai,nab,nbj->nij", E, H, E)
    n = max(len(cameras), 1)
    lam = np.linalg.eigvalsh(H2)[:, 0] * min(n, independent_views) / n
    return sigma_px / np.sqrt(np.maximum(lam, 1e-30))


def longest_run_slice(flags: np.ndarray) -> slice:
    """The longest run of True values, as a slice (empty when there is none)."""
    edges = np.diff(np.concatenate([[0], flags.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if not starts.size:
        return slice(0, 0)
    i = int(np.argmax(ends - starts))
    return slice(int(starts[i]), int(ends[i]))


def longest_run(flags: np.ndarray) -> int:
    """Length of the longest run of True values."""
    run = longest_run_slice(flags)
    return run.stop - run.start


def unsupported_kinks(
    cameras: list[Camera], points: np.ndarray, curves: list[np.ndarray], config: SelfCheckConfig
) -> int:
    """Number of 3D bends tighter than ``min_bend_radius`` that no view's 2D curve shows."""
    kappa = curvature(points)
    sharp = np.flatnonzero(kappa > 1.0 / config.min_bend_radius) + 1
    if sharp.size == 0:
        return 0
    supported = np.zeros(sharp.size, dtype=bool)
    for cam, curve in zip(cameras, curves, strict=True):
        uv, _ = cam.project(points)
        if not np.isfinite(uv[sharp]).all():
            continue
        k3 = curvature(np.nan_to_num(uv))  # projected curvature, 1 / px
        k2 = np.concatenate([[0.0], curvature(curve), [0.0]])
        near = cKDTree(curve).query(uv[sharp])[1]
        window = np.array([k2[max(0, i - 3) : i + 4].max() for i in near])
        supported |= window >= 0.5 * k3[sharp - 1]
    runs = np.diff(np.concatenate([[False], ~supported, [False]]).astype(int))
    return int((runs == 1).sum())


def self_check(
    cameras: list[Camera],
    views: list[int],
    spline: BSplineCurve,
    curves: list[np.ndarray],
    masks: list[np.ndarray | None] | None = None,
    config: SelfCheckConfig | None = None,
    axes: list[np.ndarray | None] | None = None,
    gaps: list[Gaps | None] | None = None,
) -> SelfCheck:
    """Check a 3D curve against the views it was built from (module docstring).

    Parameters
    ----------
    cameras : list of Camera
        The views used, with poses.
    views : list of int
        Their input indices (for the report).
    spline : BSplineCurve
        The 3D curve, metres.
    curves : list of (M, 2) float arrays
        Dense 2D centre line of each view, observed pixels.
    masks : list of (H, W) bool arrays or None, optional
        Each view's cable mask as given (all components).
    config : SelfCheckConfig, optional
    axes : list of (K, 2) float arrays or None, optional
        The masks' medial axes (:func:`mask_medial_axis`), when already known;
        replaces ``masks``.
    gaps : list of Gaps or None, optional
        Per view, the stretches of its 2D curve bridged across a gap (not seen),
        left out of its coverage and chamfer distance.
    """
    cfg = config or SelfCheckConfig()
    pts = spline.sample(cfg.n_points)
    checks, warnings = [], []
    for k, (cam, curve) in enumerate(zip(cameras, curves, strict=True)):
        if axes is not None:
            axis = axes[k]
        else:
            axis = (
                mask_medial_axis(masks[k]) if masks is not None and masks[k] is not None else None
            )
        cov, cham = view_agreement(cam, pts, curve, axis, cfg, gaps[k] if gaps else None)
        agrees = cov >= cfg.min_coverage and cham <= cfg.max_chamfer_px
        checks.append(ViewCheck(int(views[k]), cov, cham, bool(agrees)))
    bad = [c for c in checks if not c.agrees]
    if bad:
        worst = min(bad, key=lambda c: c.coverage - c.chamfer_px)
        warnings.append(
            f"{len(bad)} of {len(checks)} views disagree with the 3D curve (worst: view "
            f"{worst.view}, coverage {worst.coverage:.2f}, chamfer {worst.chamfer_px:.2f} px)"
        )
    median_chamfer = float(np.median([c.chamfer_px for c in checks])) if checks else 0.0
    if median_chamfer > cfg.max_median_chamfer_px:
        warnings.append(
            f"the 3D curve runs {median_chamfer:.2f} px from the views' 2D curves (median over "
            f"views; above {cfg.max_median_chamfer_px:g} px the views do not agree on one shape)"
        )
    sigma = predicted_sigma(cameras, pts, curves, cfg.sigma_px, cfg.independent_views, gaps)
    loose = longest_run(sigma > 1e-3 * cfg.max_sigma_mm) / len(sigma)
    if loose > cfg.max_unconstrained_share:
        warnings.append(
            f"a stretch of {100 * loose:.0f} % of the curve is poorly constrained across the cable "
            f"(image tangent along the epipolar lines, or views too close together)"
        )
    hidden = hidden_stretch(cameras, pts, gaps)
    hidden_share = (hidden.stop - hidden.start) / len(pts)
    anchor = anchor_sigma(sigma, hidden)
    if hidden_share > cfg.max_hidden_share and anchor > 1e-3 * cfg.max_sigma_mm:
        warnings.append(
            f"a stretch of {100 * hidden_share:.0f} % of the curve is hidden in every view and "
            f"the views fix its ends poorly (predicted error {1e3 * anchor:.1f} mm across the "
            "cable): its shape there is interpolated, not seen"
        )
    predicted = float(1e3 * np.median(sigma))
    if predicted > cfg.max_predicted_mm:
        warnings.append(
            f"the views fix the curve poorly: predicted error across the cable {predicted:.1f} mm "
            "(median)"
        )
    kinks = unsupported_kinks(cameras, pts, curves, cfg)
    if kinks:
        warnings.append(f"{kinks} sharp bend(s) in the 3D curve that no view shows")
    excess = turning_deg(pts) - max(turning_deg(c) for c in curves)
    if excess > cfg.loop_turn_deg:
        warnings.append(
            f"the 3D curve turns {excess:.0f} degrees more than any view's 2D curve (a loop?)"
        )
    if warnings:
        confidence = "low"
    elif loose > 0.1 or any(c.coverage < 0.99 or c.chamfer_px > 1.0 for c in checks):
        confidence = "medium"
    else:
        confidence = "high"
    return SelfCheck(
        checks,
        loose,
        predicted,
        kinks,
        float(max(excess, 0.0)),
        confidence,
        warnings,
        hidden_share,
    )
