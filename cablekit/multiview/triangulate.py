"""Ray casting and nearest-point triangulation (Sec. III-A of the multi-view paper).

A pixel ``p_i`` seen from view ``i`` defines a ray from the camera centre
``t_i`` along the unit direction ``v_i`` (Eq. 2-3, pixels undistorted first,
see :meth:`cablekit.camera.Camera.rays`). The point nearest to all rays of one
sample is ``x = (sum_i V_i)^-1 sum_i V_i t_i`` with ``V_i = I - v_i v_i^T``
(Eq. 4-5). All samples are solved at once, as one batched 3x3 system each.
"""

from __future__ import annotations

import numpy as np

from cablekit.camera import Camera
from cablekit.errors import InputError


def view_rays(cameras: list[Camera], pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rays through the pixels of every view (Eq. 2-3).

    Parameters
    ----------
    cameras : list of n_p Camera
        One calibrated camera (with its pose) per view.
    pixels : (n_p, n_s, 2) float array
        Pixel coordinates ``(u, v)`` of sample ``j`` in view ``i``, as observed
        (distorted); NaN where not observed.

    Returns
    -------
    origins : (n_s, n_p, 3) float array
        Camera centres ``t_i``, metres.
    directions : (n_s, n_p, 3) float array
        Unit directions ``v_i`` in the world frame; NaN where the pixel is NaN.
    """
    px = np.asarray(pixels, dtype=np.float64)
    if px.ndim != 3 or px.shape[2] != 2 or px.shape[0] != len(cameras):
        raise InputError(
            f"pixels: expected shape ({len(cameras)}, n_s, 2) for {len(cameras)} cameras, "
            f"got {px.shape}"
        )
    n_p, n_s = px.shape[:2]
    origins = np.empty((n_s, n_p, 3))
    directions = np.empty((n_s, n_p, 3))
    for i, cam in enumerate(cameras):
        o, d = cam.rays(px[i])
        origins[:, i] = o
        directions[:, i] = d
    return origins, directions


def ray_normal_equations(
    origins: np.ndarray, directions: np.ndarray, weights: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sums ``A = sum_i w_i V_i`` and ``b = sum_i w_i V_i t_i`` of Eq. 4-5, batched.

    ``sum_i w_i V_i = (sum_i w_i) I - sum_i w_i v_i v_i^T`` and
    ``V_i t_i = t_i - v_i (v_i . t_i)``, so no 3x3 matrix is formed per ray.

    Parameters
    ----------
    origins, directions : (n_s, n_p, 3) float arrays
        Ray origins ``t_i`` and unit directions ``v_i``.
    weights : (n_s, n_p) float array, optional
        Per-ray weight, 0 to leave a ray out (NaN rays get weight 0).

    Returns
    -------
    A : (n_s, 3, 3) float array
    b : (n_s, 3) float array
    total : (n_s,) float array
        ``sum_i w_i``.
    """
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    if o.ndim != 3 or o.shape[2] != 3 or d.shape != o.shape:
        raise InputError(
            f"origins, directions: expected two (n_s, n_p, 3) arrays, got {o.shape} and {d.shape}"
        )
    if weights is None:
        A, b, total = _unweighted_sums(o, d)
        if np.isfinite(b).all():
            return A, b, total
        w = np.ones(o.shape[:2])
    else:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != o.shape[:2]:
            raise InputError(f"weights: expected shape {o.shape[:2]}, got {w.shape}")
    finite = np.isfinite(d).all(axis=2) & np.isfinite(o).all(axis=2)
    if not finite.all():
        w = np.where(finite, w, 0.0)
        o = np.where(finite[..., None], o, 0.0)
        d = np.where(finite[..., None], d, 0.0)
    wd = w[..., None] * d
    total = w.sum(axis=1)
    A = -np.matmul(np.ascontiguousarray(wd.transpose(0, 2, 1)), d)
    A[:, [0, 1, 2], [0, 1, 2]] += total[:, None]
    proj = np.einsum("spi,spi->sp", d, o)
    b = np.matmul(w[:, None, :], o)[:, 0] - np.matmul(proj[:, None, :], wd)[:, 0]
    return A, b, total


def _unweighted_sums(o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 4-5 sums with every ray weighted 1 (the fast path of :func:`ray_normal_equations`)."""
    n_s, n_p = o.shape[:2]
    A = -np.matmul(np.ascontiguousarray(d.transpose(0, 2, 1)), d)
    A[:, [0, 1, 2], [0, 1, 2]] += n_p
    proj = np.einsum("spi,spi->sp", d, o)
    # sums over the middle axis as matrix products: numpy's strided reductions are slower
    b = np.matmul(np.ones((1, n_p)), o)[:, 0] - np.matmul(proj[:, None, :], d)[:, 0]
    return A, b, np.full(n_s, float(n_p))


def ray_spread(A: np.ndarray, total: np.ndarray) -> np.ndarray:
    """How far from parallel the rays of each sample are, ``lambda_min(A) / sum w``, (n_s,).

    For two rays at angle ``theta`` this is ``sin^2(theta / 2)``; 0 for parallel
    rays (or fewer than two rays), where Eq. 5 has no unique solution.
    """
    lam = np.linalg.eigvalsh(A)[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(total > 0, np.maximum(lam, 0.0) / total, 0.0)


def solve_symmetric_3x3(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solve ``A x = b`` for a batch of symmetric 3x3 systems by cofactors.

    Parameters
    ----------
    A : (N, 3, 3) float array, symmetric.
    b : (N, 3) float array.

    Returns
    -------
    x : (N, 3) float array
        Solutions (inf or NaN where ``det(A) = 0``).
    det : (N,) float array
        Determinants of ``A``.
    """
    a00, a01, a02 = A[:, 0, 0], A[:, 0, 1], A[:, 0, 2]
    a11, a12, a22 = A[:, 1, 1], A[:, 1, 2], A[:, 2, 2]
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    x = np.stack(
        [
            c00 * b0 + c01 * b1 + c02 * b2,
            c01 * b0 + c11 * b1 + c12 * b2,
            c02 * b0 + c12 * b1 + c22 * b2,
        ],
        axis=1,
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        return x / det[:, None], det


def parallel_samples(
    A: np.ndarray, total: np.ndarray, det: np.ndarray, min_angle_deg: float
) -> np.ndarray:
    """Indices of samples whose rays span less than ``min_angle_deg`` (see :func:`ray_spread`).

    ``lambda_min >= det / (tr / 2)^2`` (the two larger eigenvalues multiply to at
    most ``(tr / 2)^2``), so only samples failing that cheap bound get an
    eigenvalue decomposition.
    """
    limit = np.sin(np.deg2rad(min_angle_deg) / 2.0) ** 2
    trace = A[:, 0, 0] + A[:, 1, 1] + A[:, 2, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        surely_ok = det / (0.25 * trace * trace) >= limit * total
    candidates = np.flatnonzero(~surely_ok)
    if candidates.size == 0:
        return candidates
    spread = ray_spread(A[candidates], total[candidates])
    return candidates[spread < limit]


def nearest_points(
    origins: np.ndarray,
    directions: np.ndarray,
    weights: np.ndarray | None = None,
    min_angle_deg: float = 0.5,
) -> np.ndarray:
    """Point nearest to all rays of each sample, ``(sum V_i)^-1 sum V_i t_i`` (Eq. 5), batched.

    Parameters
    ----------
    origins, directions : (n_s, n_p, 3) float arrays
        Ray origins (camera centres, metres) and unit directions, world frame.
    weights : (n_s, n_p) float array, optional
        Per-ray weights; 0 leaves a ray out. NaN rays are left out.
    min_angle_deg : float
        Rays of a sample spanning less than this angle count as parallel.

    Returns
    -------
    (n_s, 3) float array of points, metres.

    Raises
    ------
    InputError
        When the rays of a sample are (near) parallel or fewer than two: the
        message names the first such sample.
    """
    A, b, total = ray_normal_equations(origins, directions, weights)
    x, det = solve_symmetric_3x3(A, b)
    bad = parallel_samples(A, total, det, min_angle_deg)
    if bad.size:
        j = int(bad[0])
        raise InputError(
            f"rays: the rays of sample {j} (total weight {total[j]:g}) are (near) parallel or "
            f"fewer than two (under {min_angle_deg} degrees apart); {bad.size} of {len(total)} "
            "samples affected: use views farther apart"
        )
    return x


def nearest_points_or_nan(
    origins: np.ndarray,
    directions: np.ndarray,
    weights: np.ndarray | None = None,
    min_angle_deg: float = 0.5,
) -> np.ndarray:
    """As :func:`nearest_points`, but NaN for the samples whose rays are (near) parallel."""
    A, b, total = ray_normal_equations(origins, directions, weights)
    x, det = solve_symmetric_3x3(A, b)
    x[parallel_samples(A, total, det, min_angle_deg)] = np.nan
    return x
