"""Parametric B-spline curves in 2D (pixels) and 3D (metres).

Eq. 1 of the multi-view paper (Caporali et al.): a cable is ``q(u) = sum_i b_i(u) q_i``
with a cubic B-spline basis ``b_i`` and control points ``q_i``; the same model in
the image plane is ``p(u)``. Here ``u`` runs over ``[0, 1]`` from one end of the
cable to the other, spaced by chord length of the points the curve was fitted to.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline, make_splprep

from cablekit.errors import InputError


@dataclass(frozen=True)
class BSplineCurve:
    """A clamped B-spline curve ``c(u)``, ``u`` in ``[0, 1]`` (Eq. 1).

    Parameters
    ----------
    knots : (n_u + degree + 1,) float array
        Non-decreasing knot vector, clamped: ``degree + 1`` zeros and ones at the ends.
    control_points : (n_u, D) float array
        Control points ``q_i`` (pixels for D = 2, metres for D = 3).
    degree : int
        Polynomial degree; 3 (cubic) in the paper.
    """

    knots: np.ndarray
    control_points: np.ndarray
    degree: int = 3

    def __post_init__(self) -> None:
        knots = np.asarray(self.knots, dtype=np.float64).ravel()
        ctrl = np.asarray(self.control_points, dtype=np.float64)
        if ctrl.ndim != 2 or ctrl.shape[0] < self.degree + 1:
            raise InputError(
                f"control_points: expected at least {self.degree + 1} points of shape (n, D), "
                f"got {ctrl.shape}"
            )
        if knots.size != ctrl.shape[0] + self.degree + 1 or np.any(np.diff(knots) < 0):
            raise InputError(
                f"knots: expected {ctrl.shape[0] + self.degree + 1} non-decreasing values, "
                f"got {knots.size}"
            )
        object.__setattr__(self, "knots", knots)
        object.__setattr__(self, "control_points", ctrl)

    @property
    def dim(self) -> int:
        """Dimension D of the space the curve lives in."""
        return int(self.control_points.shape[1])

    def _spline(self) -> BSpline:
        return BSpline(self.knots, self.control_points, self.degree, extrapolate=False)

    def __call__(self, u: np.ndarray | float) -> np.ndarray:
        """Points ``c(u)``, ``(N, D)`` for ``u`` of shape ``(N,)`` (clipped to ``[0, 1]``)."""
        uu = np.clip(np.atleast_1d(np.asarray(u, dtype=np.float64)), 0.0, 1.0)
        return self._spline()(uu)

    def derivative(self, u: np.ndarray | float, order: int = 1) -> np.ndarray:
        """Derivative ``d^k c / du^k`` at ``u``, ``(N, D)``."""
        uu = np.clip(np.atleast_1d(np.asarray(u, dtype=np.float64)), 0.0, 1.0)
        return self._spline().derivative(order)(uu)

    def tangent(self, u: np.ndarray | float) -> np.ndarray:
        """Unit tangent ``c'(u) / |c'(u)|``, ``(N, D)``."""
        d = self.derivative(u)
        return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)

    def sample(self, n: int) -> np.ndarray:
        """``n`` points at evenly spaced parameters ``u_j = j / (n - 1)``, ``(n, D)``."""
        return self(np.linspace(0.0, 1.0, int(n)))

    def length(self, n: int = 1000) -> float:
        """Arc length, by a polyline of ``n`` points (pixels or metres)."""
        pts = self.sample(n)
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())

    def arclength_parameters(self, fractions: np.ndarray, n: int = 1000) -> np.ndarray:
        """Parameters ``u`` at the given fractions of the arc length, ``(N,)``."""
        u = np.linspace(0.0, 1.0, n)
        pts = self(u)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        if s[-1] <= 0:
            return np.asarray(fractions, dtype=np.float64) * 0.0
        return np.interp(np.asarray(fractions, dtype=np.float64) * s[-1], s, u)

    def reversed(self) -> BSplineCurve:
        """The same curve traversed from the other end, ``c(1 - u)``."""
        return BSplineCurve(1.0 - self.knots[::-1], self.control_points[::-1], self.degree)

    def to_dict(self) -> dict:
        """JSON-ready description: ``degree``, ``knots``, ``control_points``."""
        return {
            "degree": self.degree,
            "knots": self.knots.tolist(),
            "control_points": self.control_points.tolist(),
        }

    @classmethod
    def from_dict(cls, data: dict) -> BSplineCurve:
        """Inverse of :meth:`to_dict`."""
        try:
            return cls(
                np.asarray(data["knots"], dtype=np.float64),
                np.asarray(data["control_points"], dtype=np.float64),
                int(data.get("degree", 3)),
            )
        except KeyError as exc:
            raise InputError(f"spline: missing key {exc.args[0]!r}") from None


def clamped_uniform_knots(n_control: int, degree: int = 3) -> np.ndarray:
    """Clamped knot vector on ``[0, 1]`` with uniform interior knots, ``(n_control + degree + 1,)``."""
    if n_control < degree + 1:
        raise InputError(f"n_control: expected at least {degree + 1}, got {n_control}")
    interior = np.linspace(0.0, 1.0, n_control - degree + 1)[1:-1]
    return np.concatenate([np.zeros(degree + 1), interior, np.ones(degree + 1)])


def chord_length_parameters(points: np.ndarray) -> np.ndarray:
    """Parameters ``u_j`` in ``[0, 1]`` proportional to the cumulative chord length, ``(N,)``.

    Parameters
    ----------
    points : (N, D) float array
        Ordered points along the curve.
    """
    pts = np.asarray(points, dtype=np.float64)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    if s[-1] <= 0:
        raise InputError("points: expected distinct points along a curve, all coincide")
    return s / s[-1]


def basis_matrix(u: np.ndarray, knots: np.ndarray, degree: int = 3) -> np.ndarray:
    """The basis matrix ``B[j, i] = b_i(u_j)`` of Eq. 6, ``(n_s, n_u)``."""
    uu = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    return BSpline.design_matrix(uu, knots, degree).toarray()


def fit_bspline(
    points: np.ndarray, u: np.ndarray | None = None, n_control: int = 8, degree: int = 3
) -> BSplineCurve:
    """Least-squares B-spline through ordered points, ``q_v = B^# x_v`` (Eq. 6).

    Parameters
    ----------
    points : (n_s, D) float array
        Ordered samples along the curve (D = 2 pixels or D = 3 metres).
    u : (n_s,) float array, optional
        Their parameters in ``[0, 1]``; chord length by default.
    n_control : int
        Number ``n_u`` of control points; reduced to ``n_s`` when fewer samples exist.
    degree : int
        Spline degree (3 = cubic).

    Returns
    -------
    BSplineCurve
        With clamped uniform knots.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[0] < degree + 1 or not np.all(np.isfinite(pts)):
        raise InputError(
            f"points: expected at least {degree + 1} finite points of shape (n, D), got {pts.shape}"
        )
    uu = chord_length_parameters(pts) if u is None else np.asarray(u, dtype=np.float64)
    if uu.shape != (pts.shape[0],):
        raise InputError(f"u: expected shape ({pts.shape[0]},), got {uu.shape}")
    n_u = int(min(n_control, pts.shape[0]))
    knots = clamped_uniform_knots(n_u, degree)
    B = basis_matrix(uu, knots, degree)
    control = np.linalg.pinv(B) @ pts
    return BSplineCurve(knots, control, degree)


def distinct_points(points: np.ndarray, min_step: float = 1e-9) -> np.ndarray:
    """Ordered points without consecutive repeats, ``(M, D)``.

    Parameters
    ----------
    points : (N, D) float array
        Ordered points along a curve.
    min_step : float
        A point is dropped when it lies at most this far from the point just
        before it in ``points`` (not the last kept one), in the points' unit.
    """
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) < 2:
        return pts
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > min_step])
    return pts[keep]


#: Most points :func:`resample_polyline` returns: the spacing grows past it, so a
#: polyline projected millions of pixels long (a point near a camera's plane) stays cheap.
MAX_RESAMPLED_POINTS = 1_000_000


def resample_polyline(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points ``spacing`` apart (same unit) along an ordered polyline, ``(M, D)``.

    At most :data:`MAX_RESAMPLED_POINTS` points (farther apart on a longer polyline).
    """
    p = np.asarray(points, dtype=np.float64)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    if not s[-1] > 0:  # a point, or a length that overflowed
        return p[:1]
    count = min(float(np.ceil(s[-1] / spacing)) + 1, MAX_RESAMPLED_POINTS)
    t = np.linspace(0.0, s[-1], max(2, int(count)))
    return np.column_stack([np.interp(t, s, p[:, k]) for k in range(p.shape[1])])


def smoothing_spline(points: np.ndarray, smoothing_px: float, degree: int = 3) -> BSplineCurve:
    """Smoothing B-spline through ordered points, chord-length parametrised (FITPACK).

    The residual allowed is ``M * smoothing_px^2`` for M points (an RMS scatter
    of ``smoothing_px`` around the curve). Consecutive repeated points are
    dropped; with fewer than ``degree + 1`` left, the polyline through them is
    resampled to ``degree + 1`` points (so two points give a straight segment).

    Parameters
    ----------
    points : (M, D) float array
        Ordered points along the curve (pixels or metres); at least 2 distinct.
    smoothing_px : float
        Expected scatter around the curve, in the points' unit.
    degree : int
        Spline degree (3 = cubic).

    Returns
    -------
    BSplineCurve

    Examples
    --------
    >>> line = smoothing_spline(np.array([[0.0, 0.0], [10.0, 0.0]]), 0.0)
    >>> line(np.array([0.5])).round(6).tolist()
    [[5.0, 0.0]]
    """
    pts = distinct_points(points)
    if pts.ndim != 2 or len(pts) < 2 or not np.all(np.isfinite(pts)):
        raise InputError(
            f"points: expected at least 2 distinct finite points of shape (M, D), got {pts.shape}"
        )
    if len(pts) < degree + 1:
        t = np.linspace(0.0, 1.0, degree + 1)
        u = chord_length_parameters(pts)
        pts = np.column_stack([np.interp(t, u, pts[:, d]) for d in range(pts.shape[1])])
    u = chord_length_parameters(pts)
    with warnings.catch_warnings():
        # FITPACK may not meet the residual exactly ("s too small"); its approximation is
        # the smoothest spline it found, which is what is wanted here
        warnings.simplefilter("ignore", RuntimeWarning)
        spl, _ = make_splprep(list(pts.T), u=u, k=degree, s=len(pts) * smoothing_px**2)
    control = np.asarray(spl.c).reshape(len(spl.t) - degree - 1, pts.shape[1])
    return BSplineCurve(spl.t, control, degree)
