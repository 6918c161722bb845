"""Reprojection of the 3D spline into the views and its error (Eq. 7-9, multi-view paper).

A 3D spline sample ``q(u_j)`` projects into view ``i`` at
``p~_ij = A [R_i^T | -R_i^T t_i] q(u_j)``, divided by its third coordinate
(Eq. 7-8, with the camera matrix A of Eq. 9 and, beyond the paper, the lens
distortion of the camera). The error is ``e_ij = |p_ij - p~_ij|`` against the
2D observation ``p_ij`` of that sample in that view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.camera import Camera
from cablekit.errors import InputError


def project_points(cameras: list[Camera], points: np.ndarray) -> np.ndarray:
    """Pixels ``p~_ij`` of world points in every view (Eq. 7-9), ``(n_p, n_s, 2)``.

    Parameters
    ----------
    cameras : list of n_p Camera
    points : (n_s, 3) float array, metres; NaN rows project to NaN.

    Returns
    -------
    (n_p, n_s, 2) float array of ``(u, v)``; NaN behind a camera.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points: expected an (n_s, 3) array, got shape {pts.shape}")
    return np.stack([cam.project(pts)[0] for cam in cameras]) if cameras else np.empty((0, 0, 2))


def reprojection_errors(
    cameras: list[Camera], points: np.ndarray, observations: np.ndarray
) -> np.ndarray:
    """``e_ij = |p_ij - p~_ij|`` in pixels (Eq. 7-9), ``(n_p, n_s)``; NaN where unobserved.

    Parameters
    ----------
    cameras : list of n_p Camera
    points : (n_s, 3) float array
        3D spline samples ``q(u_j)``, metres.
    observations : (n_p, n_s, 2) float array
        2D samples ``p_ij`` (pixels), NaN where sample ``j`` is not seen in view ``i``.
    """
    obs = np.asarray(observations, dtype=np.float64)
    proj = project_points(cameras, points)
    if obs.shape != proj.shape:
        raise InputError(f"observations: expected shape {proj.shape}, got {obs.shape}")
    return np.linalg.norm(obs - proj, axis=2)


@dataclass(frozen=True)
class ReprojectionSummary:
    """Reprojection error statistics, pixels.

    Attributes
    ----------
    mean : float
        Mean of ``e_ij`` over every observed sample of every view.
    maximum : float
        Largest ``e_ij``.
    rms : float
        Root mean square of ``e_ij``.
    paper_norm : float
        The paper's "mean error norm" ``sqrt(e^T e) / (n_s n_p)`` (Sec. III-C).
    per_view : (n_p,) float array
        Mean ``e_ij`` of each view (NaN for a view with no observation).
    count : int
        Number of observed ``e_ij``.
    """

    mean: float
    maximum: float
    rms: float
    paper_norm: float
    per_view: np.ndarray
    count: int

    def to_dict(self) -> dict:
        """JSON-ready form (NaN becomes None)."""

        def clean(x: float) -> float | None:
            return None if not np.isfinite(x) else float(x)

        return {
            "mean_px": clean(self.mean),
            "max_px": clean(self.maximum),
            "rms_px": clean(self.rms),
            "paper_norm_px": clean(self.paper_norm),
            "per_view_mean_px": [clean(x) for x in self.per_view],
            "count": self.count,
        }


def summarize_errors(errors: np.ndarray) -> ReprojectionSummary:
    """Statistics of an ``(n_p, n_s)`` error array with NaN for unobserved samples."""
    e = np.asarray(errors, dtype=np.float64)
    valid = np.isfinite(e)
    n = int(valid.sum())
    if n == 0:
        nan = float("nan")
        return ReprojectionSummary(nan, nan, nan, nan, np.full(e.shape[0], np.nan), 0)
    ev = e[valid]
    counts = valid.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        per_view = np.where(counts > 0, np.where(valid, e, 0.0).sum(axis=1) / counts, np.nan)
    return ReprojectionSummary(
        mean=float(ev.mean()),
        maximum=float(ev.max()),
        rms=float(np.sqrt(np.mean(ev**2))),
        paper_norm=float(np.sqrt(ev @ ev) / n),
        per_view=per_view,
        count=n,
    )


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest point of a polyline, ``(N,)``.

    Parameters
    ----------
    points : (N, D) float array
    polyline : (M, D) float array, M >= 2, ordered vertices.
    """
    p = np.asarray(points, dtype=np.float64)
    a = np.asarray(polyline, dtype=np.float64)[:-1]
    ab = np.asarray(polyline, dtype=np.float64)[1:] - a
    denom = np.maximum((ab * ab).sum(axis=1), 1e-300)
    out = np.full(len(p), np.inf)
    chunk = max(1, 4_000_000 // max(1, len(a)))
    for s in range(0, len(p), chunk):
        q = p[s : s + chunk, None, :]
        t = np.clip(((q - a) * ab).sum(axis=2) / denom, 0.0, 1.0)
        d = np.linalg.norm(q - (a + t[..., None] * ab), axis=2)
        out[s : s + chunk] = d.min(axis=1)
    return out


def curve_distances(camera: Camera, points: np.ndarray, curve_points: np.ndarray) -> np.ndarray:
    """Distance (pixels) from each projected 3D point to a view's 2D curve, ``(n_s,)``.

    The correspondence-free check of a view that was not used for the estimate
    (Fig. 5 of the multi-view paper): NaN for points behind the camera.

    Parameters
    ----------
    camera : Camera
    points : (n_s, 3) float array, metres.
    curve_points : (M, 2) float array
        Dense samples of the view's 2D cable curve, pixels.
    """
    uv, _ = camera.project(points)
    out = np.full(len(uv), np.nan)
    ok = np.isfinite(uv).all(axis=1)
    if ok.any():
        out[ok] = distance_to_polyline(uv[ok], curve_points)
    return out
