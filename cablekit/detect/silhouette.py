"""The 2D centre line fitted to the mask's outline: a cable's silhouette is a union of discs.

The cross-section midpoints of :func:`cablekit.detect.model.refine_centre_line`
find the centre where the cable runs straight. Where its image bends tighter
than its half width (a loop seen side-on, a corner of an S-bend), the cross-
sections overlap, the midpoints are dropped, and the spline between them cuts
the corner by pixels; the mask's medial axis cuts it too. The outline still
fixes the centre line there: every point ``b`` of the outline of a union of
discs of radius ``r`` about the curve ``C`` lies at distance ``r`` from it,

    e(b) = min_t |b - C(t)| - r(t) = 0,                      (outline residual)

on the outer side of a corner as much as on a straight stretch. This module
moves the spline's control points (one per cable width) and a smooth radius
``r(s)`` (the width changes with depth; a linear B-spline of the arc-length
fraction ``s``) to minimise the robust sum of ``e(b)^2`` over the outline, by
:func:`scipy.optimize.least_squares` with the analytic, sparse Jacobian. Each
outline point's closest parameter is held for a round and refound between
rounds (at the closest point ``d|b - C(s)|/ds = 0``, so the held-parameter
Jacobian is exact there). The outline does not fix where along the curve a
control point sits, so its motion along the curve is damped; smoothness and
the tips (held where they are) regularise the rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.interpolate import BSpline
from scipy.optimize import least_squares
from scipy.spatial import cKDTree

from cablekit.detect.spline import (
    BSplineCurve,
    clamped_uniform_knots,
    fit_bspline,
    resample_polyline,
)


@dataclass(frozen=True)
class OutlineFitConfig:
    """Settings of :func:`fit_to_outline`.

    Attributes
    ----------
    enabled : bool
        Fit the centre line to the outline (``False``: keep the midpoint spline).
    explained_px : float
        An outline point within this of a radius (their median distance) from the
        input curve is explained by it.
    min_unexplained : int
        With fewer unexplained outline points, the input curve is kept as it is (the
        midpoint spline already follows the outline: most cables in most views).
    rounds : int
        Rounds of refinding each outline point's closest point on the curve.
    control_spacing_widths : float
        Control-point spacing of the fitted spline, in cable widths (at least
        ``min_spacing_px``): fine enough for a bend as tight as the half width.
    min_spacing_px : float
        Smallest control-point spacing, pixels.
    radius_spacing_widths : float
        Spacing of the radius function's coefficients, in cable widths.
    inlier_band : tuple of float
        Outline points whose distance to the curve, as a fraction of the radius,
        falls outside this band are not the cable's own outline (an occluder's
        cut, a blob merged on); they are left out of the round.
    loss_scale_px : float
        Scale of the robust (soft L1) loss on the outline residual, pixels.
    smoothness : float
        Weight of the second differences of the control points' displacement,
        relative to one outline point.
    slide_weight : float
        Weight of the control points' displacement along the curve (the outline
        does not fix it; left free, the curve slides along itself between rounds).
    end_weight : float
        Weight of keeping the curve's ends (the mask's tips) where they were.
    max_shift_widths : float
        A fit that moves any point of the curve farther than this, in cable
        widths, is refused and the input curve kept.
    """

    enabled: bool = True
    explained_px: float = 1.5
    min_unexplained: int = 3
    rounds: int = 3
    control_spacing_widths: float = 1.0
    min_spacing_px: float = 6.0
    radius_spacing_widths: float = 3.0
    inlier_band: tuple[float, float] = (0.4, 1.7)
    loss_scale_px: float = 0.5
    smoothness: float = 1.0
    slide_weight: float = 1.0
    end_weight: float = 10.0
    max_shift_widths: float = 0.75


def outline_points(mask: np.ndarray) -> np.ndarray:
    """The mask's outline as the midpoints of its pixel cracks, ``(N, 2)`` pixels ``(u, v)``.

    A crack lies between a mask pixel and a background pixel beside it (4-
    neighbours inside the image); pixel centres are at integer coordinates, so a
    crack midpoint is half a pixel from both. The image border is no crack.
    """
    m = np.asarray(mask, dtype=bool)
    rows, cols = np.nonzero(m[:, 1:] != m[:, :-1])
    horizontal = np.column_stack([cols + 0.5, rows])
    rows, cols = np.nonzero(m[1:, :] != m[:-1, :])
    vertical = np.column_stack([cols, rows + 0.5])
    return np.vstack([horizontal, vertical]).astype(np.float64)


def _resampled_spline(curve: BSplineCurve, spacing_px: float) -> BSplineCurve:
    """The curve refitted with one control point per ``spacing_px`` of its length
    (parameter = arc-length fraction)."""
    n_control = max(4, round(curve.length() / spacing_px) + 3)
    s = np.linspace(0.0, 1.0, max(4 * n_control, 50))
    return fit_bspline(curve(curve.arclength_parameters(s)), s, n_control=n_control)


def _basis(s: np.ndarray, knots: np.ndarray, degree: int) -> sparse.csr_array:
    """The B-spline basis matrix at ``s`` (clipped to ``[0, 1]``), sparse ``(len(s), n)``."""
    return sparse.csr_array(BSpline.design_matrix(np.clip(s, 0.0, 1.0), knots, degree))


def _second_differences(n: int) -> sparse.csr_array:
    """The ``(n - 2, n)`` matrix of second differences."""
    return sparse.diags_array([1.0, -2.0, 1.0], offsets=[0, 1, 2], shape=(max(n - 2, 0), n)).tocsr()


def _control_tangents(curve: BSplineCurve) -> np.ndarray:
    """Unit tangents of the curve at its control points' Greville abscissae, ``(n, 2)``."""
    k, t = curve.degree, curve.knots
    greville = np.array([t[i + 1 : i + k + 1].mean() for i in range(len(curve.control_points))])
    return curve.tangent(greville)


def _outline_problem(
    points: np.ndarray,
    b_curve: sparse.csr_array,
    b_radius: sparse.csr_array,
    start: BSplineCurve,
    b_ends: sparse.csr_array,
    config: OutlineFitConfig,
):
    """Residuals and sparse Jacobian of one round over ``x = [P_x (n), P_y (n), radii]``.

    Rows: the outline residuals ``|b - B P| - B_r rho`` (Eq. outline residual, held
    closest parameters); the smoothness rows ``sqrt(w) D2 (P - P0)`` per coordinate;
    the sliding rows ``sqrt(w_t) t_k . (P_k - P0_k)`` (no motion along the curve);
    the end rows ``sqrt(w_e) B_e (P - P0)``.
    """
    p0 = start.control_points
    n = len(p0)
    d2 = np.sqrt(config.smoothness) * _second_differences(n)
    tangent = _control_tangents(start)
    slide = sparse.hstack(
        [sparse.diags_array(tangent[:, 0]), sparse.diags_array(tangent[:, 1])]
    ) * np.sqrt(config.slide_weight)
    ends = np.sqrt(config.end_weight) * b_ends
    # coordinates ordered (x of all control points, y of all, radii) in these fixed rows
    fixed = sparse.block_diag([d2, d2]).tocsr()
    fixed = sparse.vstack([fixed, slide, sparse.block_diag([ends, ends])])
    fixed = sparse.hstack([fixed, sparse.csr_array((fixed.shape[0], b_radius.shape[1]))]).tocsr()
    x0 = np.concatenate([p0[:, 0], p0[:, 1], np.zeros(b_radius.shape[1])])

    def fun(x: np.ndarray) -> np.ndarray:
        c = np.column_stack([b_curve @ x[:n], b_curve @ x[n : 2 * n]])
        dist = np.linalg.norm(points - c, axis=1)
        return np.concatenate([dist - b_radius @ x[2 * n :], fixed @ (x - x0)])

    def jac(x: np.ndarray) -> sparse.csr_array:
        diff = np.column_stack([b_curve @ x[:n], b_curve @ x[n : 2 * n]]) - points
        normal = diff / np.maximum(np.linalg.norm(diff, axis=1, keepdims=True), 1e-9)
        outline = sparse.hstack(
            [b_curve.multiply(normal[:, :1]), b_curve.multiply(normal[:, 1:]), -b_radius]
        )
        return sparse.vstack([outline, fixed]).tocsr()

    return fun, jac


def fit_to_outline(
    curve: BSplineCurve,
    mask: np.ndarray,
    width: float,
    gaps: tuple[np.ndarray, ...] = (),
    config: OutlineFitConfig | None = None,
) -> BSplineCurve:
    """The centre line moved so that the mask's outline lies a radius from it.

    Parameters
    ----------
    curve : BSplineCurve
        Centre line ``(u, v)`` in pixels, its ends at the mask's tips.
    mask : (H, W) bool array
        The cable's mask (one component; bridged gaps painted in).
    width : float
        Cable width, pixels.
    gaps : tuple of (K, 2) float arrays
        Centre lines of bridged gaps: the outline within a width of them is painted,
        not seen, and is left out.
    config : OutlineFitConfig, optional

    Returns
    -------
    BSplineCurve
        The fitted centre line (control points every ``control_spacing_widths``),
        or ``curve`` itself when the fit is disabled, the curve already explains
        the outline, there is too little outline, or the fit would move the
        curve farther than ``max_shift_widths``.
    """
    cfg = config or OutlineFitConfig()
    if not cfg.enabled or width <= 0:
        return curve
    outline = _seen_outline(outline_points(mask), gaps, width)
    radius = _radius_if_unexplained(curve, outline, width, cfg)
    if radius is None:
        return curve
    start = _resampled_spline(curve, max(cfg.control_spacing_widths * width, cfg.min_spacing_px))
    n = len(start.control_points)
    length = start.length()
    n_radius = max(2, round(length / (cfg.radius_spacing_widths * width)) + 1)
    if len(outline) < 4 * n:
        return curve
    radius_knots = clamped_uniform_knots(n_radius, 1)
    b_ends = _basis(np.array([0.0, 1.0]), start.knots, start.degree)
    x = np.concatenate(
        [start.control_points[:, 0], start.control_points[:, 1], np.full(n_radius, radius)]
    )
    fitted = start
    for _ in range(cfg.rounds):
        s_b, fraction, dist = closest_parameters(fitted, outline)
        b_radius = _basis(fraction, radius_knots, 1)
        keep = _in_band(dist, b_radius @ x[2 * n :], cfg) & _away_from_ends(fraction, length, width)
        if keep.sum() < 4 * n:
            return curve
        fun, jac = _outline_problem(
            outline[keep],
            _basis(s_b[keep], start.knots, start.degree),
            b_radius[keep],
            start,
            b_ends,
            cfg,
        )
        x = least_squares(
            fun, x, jac, loss="soft_l1", f_scale=cfg.loss_scale_px, max_nfev=20, tr_solver="lsmr"
        ).x
        fitted = BSplineCurve(start.knots, np.column_stack([x[:n], x[n : 2 * n]]), start.degree)
    if closest_parameters(curve, fitted.sample(max(50, int(length))))[2].max() > (
        cfg.max_shift_widths * width
    ):
        return curve
    return fitted


#: Most curve samples :func:`closest_parameters` takes (a 50000 px curve at 0.25 px).
MAX_CLOSEST_SAMPLES = 200_000


def closest_parameters(
    curve: BSplineCurve, points: np.ndarray, spacing_px: float = 0.25
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each point's closest curve parameter, its arc-length fraction and its distance (pixels).

    The curve is sampled every ``spacing_px`` of arc length; the closest sample
    stands for the closest point (to within ``spacing_px / 2`` along the curve).
    Returns three ``(N,)`` arrays.
    """
    samples = int(min(curve.length() / spacing_px, MAX_CLOSEST_SAMPLES))  # bounded for any curve
    fractions = np.linspace(0.0, 1.0, max(16, samples))
    u = curve.arclength_parameters(fractions)
    dist, idx = cKDTree(curve(u)).query(points)
    return u[idx], fractions[idx], dist


def _in_band(dist: np.ndarray, radius: np.ndarray, config: OutlineFitConfig) -> np.ndarray:
    """Outline points at a distance within :attr:`OutlineFitConfig.inlier_band` radii."""
    ratio = dist / np.maximum(radius, 1e-6)
    return (ratio >= config.inlier_band[0]) & (ratio <= config.inlier_band[1])


def _radius_if_unexplained(
    curve: BSplineCurve, outline: np.ndarray, width: float, config: OutlineFitConfig
) -> float | None:
    """The outline's median distance from the curve, or ``None`` where the curve explains it.

    Outline points within a width of the curve's ends (the tips' caps) are not counted.
    """
    if len(outline) == 0:
        return None
    _, fraction, dist = closest_parameters(curve, outline)
    away = _away_from_ends(fraction, curve.length(), width)
    if not away.any():
        return None
    radius = float(np.median(dist[away]))
    unexplained = away & _in_band(dist, np.full(len(dist), radius), config)
    unexplained &= np.abs(dist - radius) > config.explained_px
    return radius if int(unexplained.sum()) >= config.min_unexplained else None


def _seen_outline(outline: np.ndarray, gaps: tuple[np.ndarray, ...], width: float) -> np.ndarray:
    """Outline points farther than ``width`` from every bridged gap's centre line."""
    if not gaps or len(outline) == 0:
        return outline
    tree = cKDTree(np.vstack([resample_polyline(g, 1.0) for g in gaps]))
    return outline[~np.isfinite(tree.query(outline, distance_upper_bound=width)[0])]


def _away_from_ends(s: np.ndarray, length: float, width: float) -> np.ndarray:
    """Arc-length fractions more than a width from both ends: not the tips' caps."""
    if length <= 0:
        return np.zeros(len(s), dtype=bool)
    margin = min(width / length, 0.25)
    return (s > margin) & (s < 1.0 - margin)
