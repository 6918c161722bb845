"""3D pose of a 2D cable segment from a depth image (Sec. III of the MCor paper).

The segment's pixels are back-projected with the depth image (at most ~500 of
them, sub-sampled with the given generator); the centre is the geometric median
of the 3D points (Weiszfeld's algorithm with the Vardi-Zhang modification, so a
point lying exactly on the current estimate does not break it) and the axis is
the principal axis (PCA) of the points within an inlier radius of the centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.camera import Camera, as_points
from cablekit.camera import principal_axis as camera_principal_axis
from cablekit.errors import InputError


@dataclass(frozen=True)
class SegmentPoseConfig:
    """Settings of :func:`segment_pose` (Sec. III and III-C of the MCor paper).

    Parameters
    ----------
    max_points : int
        At most this many segment pixels are back-projected (randomly sub-sampled).
    min_points : int
        A segment with fewer valid depth points has no pose (requirement 2 of
        ``graspFromPixel``).
    inlier_radius : float
        Points within this distance (metres) of the centre define the axis.
    min_inliers : int
        Fewer inliers than this give no axis, hence no pose.
    median_tolerance : float
        Weiszfeld stops when the estimate moves less than this (metres).
    median_max_iterations : int
        Upper bound on Weiszfeld iterations.
    """

    max_points: int = 500
    min_points: int = 30
    inlier_radius: float = 0.04
    min_inliers: int = 3
    median_tolerance: float = 1e-7
    median_max_iterations: int = 200


@dataclass(frozen=True)
class SegmentPose:
    """3D centre and axis of a cable segment.

    Attributes
    ----------
    center : (3,) float array
        Geometric median of the segment's 3D points, metres, in the camera's
        world frame (``Camera.world_T_camera``).
    axis : (3,) float array
        Unit principal axis; its sign is chosen so that its largest-magnitude
        component is positive (an axis has no direction).
    n_points : int
        Number of valid depth points the pose was estimated from.
    """

    center: np.ndarray
    axis: np.ndarray
    n_points: int


def geometric_median(
    points: np.ndarray,
    start: np.ndarray | None = None,
    tolerance: float = 1e-7,
    max_iterations: int = 200,
) -> np.ndarray:
    """Geometric median of points (Weiszfeld's algorithm, Vardi-Zhang modification).

    Minimises ``sum_i ||x_i - y||``. Weiszfeld's update
    ``T(y) = sum_i w_i x_i / sum_i w_i`` with ``w_i = 1 / ||x_i - y||`` is
    undefined when ``y`` coincides with data points; Vardi and Zhang (2000) skip
    those ``eta`` points in ``T`` and step ``y <- (1 - g) T(y) + g y`` with
    ``g = min(1, eta / ||R(y)||)``, ``R(y) = sum_{x_i != y} (x_i - y) / ||x_i - y||``;
    ``y`` is the median when ``||R(y)|| <= eta``.

    Parameters
    ----------
    points : (N, D) float array
        Data points, N >= 1.
    start : (D,) float array, optional
        Initial estimate; the coordinate-wise median by default.
    tolerance : float
        Stop when the estimate moves less than this (units of ``points``).
    max_iterations : int

    Returns
    -------
    (D,) float array, the geometric median.
    """
    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] == 0 or not np.all(np.isfinite(x)):
        raise InputError(f"points: expected a finite, non-empty (N, D) array, got shape {x.shape}")
    y = np.median(x, axis=0) if start is None else np.asarray(start, dtype=np.float64).copy()
    if y.shape != (x.shape[1],):
        raise InputError(f"start: expected shape ({x.shape[1]},), got {y.shape}")
    scale = max(float(np.ptp(x, axis=0).max()), 1.0e-300)
    coincident = 1.0e-12 * scale
    for _ in range(max_iterations):
        y_new = _vardi_zhang_step(x, y, coincident)
        step = float(np.linalg.norm(y_new - y))
        y = y_new
        if step <= tolerance:
            break
    return y


def _vardi_zhang_step(x: np.ndarray, y: np.ndarray, coincident: float) -> np.ndarray:
    """One Vardi-Zhang modified Weiszfeld update of the estimate ``y``, (D,)."""
    d = np.linalg.norm(x - y, axis=1)
    away = d > coincident
    eta = int(x.shape[0] - np.count_nonzero(away))
    if not np.any(away):
        return y
    w = 1.0 / d[away]
    T = (w[:, None] * x[away]).sum(axis=0) / w.sum()
    if eta == 0:
        return T
    r = float(np.linalg.norm(((x[away] - y) * w[:, None]).sum(axis=0)))
    if r <= eta:
        return y
    g = eta / r
    return (1.0 - g) * T + g * y


def principal_axis(points: np.ndarray) -> np.ndarray:
    """Unit principal axis (first PCA direction) of 3D points, (3,).

    :func:`cablekit.camera.principal_axis` on validated 3D points: the sign
    makes the largest-magnitude component positive.

    Parameters
    ----------
    points : (N, 3) float array, N >= 2.
    """
    return camera_principal_axis(as_points(points, 3, "points"))


def segment_points(
    pixels: np.ndarray,
    depth: np.ndarray,
    camera: Camera,
    rng: np.random.Generator,
    max_points: int = 500,
) -> np.ndarray:
    """Back-project segment pixels that have a valid depth (Sec. III, MCor paper).

    Parameters
    ----------
    pixels : (N, 2) int array
        Segment pixels as ``(u, v)`` = (column, row).
    depth : (H, W) float array
        Z-depth in metres; 0 or NaN = missing.
    camera : Camera
        Intrinsics and pose of the depth image.
    rng : numpy.random.Generator
        Chooses the sub-sample when more than ``max_points`` pixels are valid.
    max_points : int

    Returns
    -------
    (M, 3) float array of world points, M <= max_points.
    """
    uv = np.asarray(pixels).reshape(-1, 2).astype(np.int64)
    z = np.asarray(depth)[uv[:, 1], uv[:, 0]].astype(np.float64)
    valid = np.isfinite(z) & (z > 0)
    uv, z = uv[valid], z[valid]
    if len(z) > max_points:
        keep = np.sort(rng.choice(len(z), size=max_points, replace=False))
        uv, z = uv[keep], z[keep]
    return camera.backproject(uv.astype(np.float64), z)


def pose_from_points(points: np.ndarray, config: SegmentPoseConfig) -> SegmentPose | None:
    """Centre (geometric median) and axis (PCA of inliers) of segment points.

    Parameters
    ----------
    points : (N, 3) float array, metres.
    config : SegmentPoseConfig

    Returns
    -------
    SegmentPose, or None when there are fewer than ``config.min_points``
    points or fewer than ``config.min_inliers`` within ``config.inlier_radius``
    of the centre.
    """
    pts = as_points(points, 3, "points") if len(points) else np.zeros((0, 3))
    if pts.shape[0] < max(config.min_points, 1):
        return None
    center = geometric_median(
        pts, tolerance=config.median_tolerance, max_iterations=config.median_max_iterations
    )
    inliers = pts[np.linalg.norm(pts - center, axis=1) <= config.inlier_radius]
    if inliers.shape[0] < max(config.min_inliers, 2):
        return None
    return SegmentPose(center=center, axis=principal_axis(inliers), n_points=int(pts.shape[0]))


def segment_pose(
    mask: np.ndarray,
    depth: np.ndarray,
    camera: Camera,
    rng: np.random.Generator,
    config: SegmentPoseConfig | None = None,
) -> SegmentPose | None:
    """3D pose of a 2D cable segment (Sec. III of the MCor paper).

    Parameters
    ----------
    mask : (H, W) bool array
        The segment, e.g. the drawn initial grasp (``grasped_cable_00000000.png``).
    depth : (H, W) float array
        Z-depth in metres, 0 or NaN = missing.
    camera : Camera
        The depth image's camera; the pose is in its world frame.
    rng : numpy.random.Generator
        Chooses the sub-sample of at most ``config.max_points`` pixels.
    config : SegmentPoseConfig, optional

    Returns
    -------
    SegmentPose, or None when the segment has too few valid depth points.

    Examples
    --------
    >>> import numpy as np
    >>> from cablekit.camera import Camera
    >>> cam = Camera.from_intrinsics(500.0, 500.0, 49.5, 49.5, 100, 100)
    >>> mask = np.zeros((100, 100), bool); mask[48:52, 20:80] = True
    >>> pose = segment_pose(mask, np.full((100, 100), 0.5), cam, np.random.default_rng(0))
    >>> np.round(pose.axis, 3).tolist()
    [1.0, 0.0, 0.0]
    """
    config = config or SegmentPoseConfig()
    mask = np.asarray(mask, dtype=bool)
    depth = np.asarray(depth)
    if mask.ndim != 2 or depth.shape != mask.shape:
        raise InputError(
            f"mask, depth: expected two (H, W) arrays of the same shape, got {mask.shape} and {depth.shape}"
        )
    rows, cols = np.nonzero(mask)
    pts = segment_points(np.column_stack([cols, rows]), depth, camera, rng, config.max_points)
    return pose_from_points(pts, config)


def axis_angle_to_image_plane(axis: np.ndarray, camera: Camera) -> float:
    """Angle between a 3D axis (world frame) and the camera's image plane, degrees.

    0 = parallel to the image plane, 90 = along the optical axis
    (requirement 3 of ``graspFromPixel``, Sec. III-C of the MCor paper).
    """
    a = np.asarray(axis, dtype=np.float64).reshape(3)
    n = camera.world_T_camera[:3, 2]
    s = abs(float(a @ n)) / max(float(np.linalg.norm(a)), 1e-300)
    return float(np.degrees(np.arcsin(min(s, 1.0))))
