"""Pinhole camera with lens distortion, rigid transforms, projection and rays.

Conventions (DESIGN.md): the camera looks along +z, x right, y down; poses are
camera-to-world 4x4 matrices (``world_T_camera``); pixel coordinates are
``(u, v)`` = (column, row); 3D points are metres. Distortion follows OpenCV's
``(k1, k2, p1, p2, k3)`` model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cablekit.errors import InputError

#: Intrinsics of the real CMCor dataset's RealSense D456 colour stream (1280 x 720).
CMCOR_K = np.array([[644.86, 0.0, 645.55], [0.0, 643.82, 363.13], [0.0, 0.0, 1.0]])


def as_points(points: np.ndarray, dim: int, name: str) -> np.ndarray:
    """Return ``points`` as a float64 ``(N, dim)`` array or raise a clear error.

    A single point of shape ``(dim,)`` becomes ``(1, dim)``.
    """
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == dim:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InputError(f"{name}: expected an (N, {dim}) array, got shape {arr.shape}")
    return arr


def principal_axis(points: np.ndarray) -> np.ndarray:
    """Unit first principal axis of points, by SVD of the centred points, (D,).

    The one "principal axis of points" of the package (action directions, grasp
    segment axes, 2D cable fallbacks, trajectory baselines, simulated cable
    axes). Sign convention: the largest-magnitude component of the axis is
    positive (the first such component on a tie), so the result does not depend
    on the sign the SVD happens to return. A caller with another convention
    flips the result afterwards (:func:`~cablekit.sequence.action_direction`:
    first swing positive).

    Parameters
    ----------
    points : (N, D) float array
        N >= 2 points, any unit.

    Returns
    -------
    (D,) float64 array of unit norm. Points that all coincide have no axis:
    the SVD's first right singular vector is returned, signed as above.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2:
        raise InputError(f"points: expected an (N, D) array, got shape {pts.shape}")
    if pts.shape[0] < 2:
        raise InputError(f"points: need at least 2 points for an axis, got {pts.shape[0]}")
    _, _, vt = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)
    axis = vt[0]
    if axis[np.argmax(np.abs(axis))] < 0:
        axis = -axis
    return axis / np.linalg.norm(axis)


def check_transform(T: np.ndarray, name: str = "transform") -> np.ndarray:
    """Validate a 4x4 rigid transform and return it as float64."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{name}: expected a finite 4x4 matrix, got shape {T.shape}")
    return T


def invert_transform(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform, ``[R t]^-1 = [R^T, -R^T t]``."""
    T = check_transform(T)
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to ``(N, 3)`` points; returns ``(N, 3)``."""
    pts = as_points(points, 3, "points")
    return pts @ T[:3, :3].T + T[:3, 3]


def distort_normalized(xy: np.ndarray, distortion: np.ndarray) -> np.ndarray:
    """Apply the OpenCV ``(k1, k2, p1, p2, k3)`` lens model to normalised coordinates.

    Parameters
    ----------
    xy : (N, 2) float array
        Ideal normalised image coordinates ``(x/z, y/z)``.
    distortion : (5,) float array

    Returns
    -------
    (N, 2) float array of distorted normalised coordinates.
    """
    k1, k2, p1, p2, k3 = distortion
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return np.stack([xd, yd], axis=1)


def undistort_normalized(
    xy_distorted: np.ndarray, distortion: np.ndarray, iterations: int = 20
) -> np.ndarray:
    """Invert :func:`distort_normalized` by fixed-point iteration (as OpenCV does).

    Parameters
    ----------
    xy_distorted : (N, 2) float array
        Distorted normalised coordinates.
    distortion : (5,) float array
    iterations : int
        Fixed-point iterations; 20 reach ~1e-10 for ordinary lenses.

    Returns
    -------
    (N, 2) float array of ideal normalised coordinates.
    """
    k1, k2, p1, p2, k3 = distortion
    xy = xy_distorted.copy()
    for _ in range(iterations):
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        xy = np.stack(
            [(xy_distorted[:, 0] - dx) / radial, (xy_distorted[:, 1] - dy) / radial], axis=1
        )
    return xy


@dataclass(frozen=True)
class Camera:
    """A calibrated pinhole camera and its pose.

    Parameters
    ----------
    K : (3, 3) float array
        Intrinsic matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in pixels.
    width, height : int
        Image size in pixels.
    distortion : (5,) float array
        OpenCV ``(k1, k2, p1, p2, k3)``; zeros for an ideal lens.
    world_T_camera : (4, 4) float array
        Camera-to-world pose; identity puts the camera at the world origin.
    """

    K: np.ndarray
    width: int
    height: int
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(5))
    world_T_camera: np.ndarray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InputError(
                f"camera K: expected a 3x3 matrix with positive focal lengths, got {K.tolist()}"
            )
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise InputError(
                f"camera size: expected positive width and height, got {self.width}x{self.height}"
            )
        dist = np.zeros(5)
        d = np.asarray(self.distortion, dtype=np.float64).ravel()
        if d.size > 5 or not np.all(np.isfinite(d)):
            raise InputError(
                f"camera distortion: expected up to 5 finite coefficients, got {d.tolist()}"
            )
        dist[: d.size] = d
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "distortion", dist)
        object.__setattr__(
            self, "world_T_camera", check_transform(self.world_T_camera, "camera world_T_camera")
        )

    # --- construction -------------------------------------------------------------------
    @classmethod
    def from_intrinsics(
        cls, fx: float, fy: float, cx: float, cy: float, width: int, height: int
    ) -> Camera:
        """Camera at the world origin from focal lengths and principal point (pixels)."""
        return cls(np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]), width, height)

    @classmethod
    def cmcor_default(cls, width: int = 1280, height: int = 720) -> Camera:
        """The real dataset's intrinsics, rescaled to ``width x height`` (pixel centres kept)."""
        return cls(CMCOR_K, 1280, 720).resized(width, height)

    def with_pose(self, world_T_camera: np.ndarray) -> Camera:
        """The same intrinsics at another pose."""
        return Camera(self.K, self.width, self.height, self.distortion, world_T_camera)

    def resized(self, width: int, height: int) -> Camera:
        """Intrinsics for the image resized to ``width x height``."""
        sx, sy = width / self.width, height / self.height
        K = self.K.copy()
        K[0, 0] *= sx
        K[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
        K[1, 1] *= sy
        K[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
        return Camera(K, width, height, self.distortion, self.world_T_camera)

    def intrinsics_dict(self) -> dict:
        """JSON-ready intrinsics: ``camera_matrix``, ``width``, ``height``, ``distortion``."""
        return {
            "camera_matrix": self.K.tolist(),
            "width": self.width,
            "height": self.height,
            "distortion": self.distortion.tolist(),
        }

    def to_dict(self) -> dict:
        """JSON-ready description: the intrinsics and ``world_T_camera`` (see :meth:`from_dict`)."""
        return {**self.intrinsics_dict(), "world_T_camera": self.world_T_camera.tolist()}

    @classmethod
    def from_dict(cls, data: dict) -> Camera:
        """Inverse of :meth:`to_dict`; ``distortion`` and ``world_T_camera`` are optional.

        Raises
        ------
        InputError
            For a missing key or a value that is not numeric or out of range.
        """
        try:
            return cls(
                np.asarray(data["camera_matrix"], dtype=np.float64),
                int(data["width"]),
                int(data["height"]),
                np.asarray(data.get("distortion", np.zeros(5)), dtype=np.float64),
                np.asarray(data.get("world_T_camera", np.eye(4)), dtype=np.float64),
            )
        except KeyError as exc:
            raise InputError(f"camera: missing key {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise InputError(f"camera: not a valid camera description ({exc})") from None

    # --- properties ---------------------------------------------------------------------
    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def focal_length(self) -> float:
        """Mean focal length ``(fx + fy) / 2`` in pixels (the ``f`` of Eq. 3, MCor paper)."""
        return 0.5 * (self.fx + self.fy)

    @property
    def camera_T_world(self) -> np.ndarray:
        return invert_transform(self.world_T_camera)

    @property
    def center(self) -> np.ndarray:
        """Camera centre in world coordinates, (3,)."""
        return self.world_T_camera[:3, 3].copy()

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.distortion != 0.0))

    # --- geometry -----------------------------------------------------------------------
    def project_camera(self, points_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project points given in the camera frame.

        Parameters
        ----------
        points_camera : (N, 3) float array, metres.

        Returns
        -------
        uv : (N, 2) float array
            Pixel coordinates ``(u, v)`` with distortion applied; NaN for points
            at or behind the camera (``z <= 0``).
        z : (N,) float array
            Depth along the optical axis, metres.
        """
        pts = as_points(points_camera, 3, "points_camera")
        z = pts[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = pts[:, :2] / z[:, None]
        xy[z <= 0] = np.nan
        if self.has_distortion:
            xy = distort_normalized(xy, self.distortion)
        uv = xy @ self.K[:2, :2].T + self.K[:2, 2]
        return uv, z

    def project(self, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points; see :meth:`project_camera` for the outputs."""
        return self.project_camera(transform_points(self.camera_T_world, points_world))

    def normalized_coordinates(self, uv: np.ndarray) -> np.ndarray:
        """Undistorted normalised coordinates ``(x/z, y/z)`` of pixels ``(u, v)``, (N, 2)."""
        uv = as_points(uv, 2, "uv")
        xy = (uv - self.K[:2, 2]) / np.array([self.fx, self.fy])
        xy[:, 0] -= self.K[0, 1] / self.fx * xy[:, 1]
        if self.has_distortion:
            xy = undistort_normalized(xy, self.distortion)
        return xy

    def undistort_pixels(self, uv: np.ndarray) -> np.ndarray:
        """Pixel coordinates an ideal (distortion-free) camera with the same K would see, (N, 2)."""
        xy = self.normalized_coordinates(uv)
        return xy @ self.K[:2, :2].T + self.K[:2, 2]

    def backproject_camera(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Points in the camera frame from pixels and their z-depth (metres), (N, 3)."""
        xy = self.normalized_coordinates(uv)
        z = np.asarray(depth, dtype=np.float64).reshape(-1)
        if z.shape[0] != xy.shape[0]:
            raise InputError(f"depth: expected {xy.shape[0]} values, got {z.shape[0]}")
        return np.column_stack([xy * z[:, None], z])

    def backproject(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """World points from pixels ``(u, v)`` and their z-depth in metres, (N, 3)."""
        return transform_points(self.world_T_camera, self.backproject_camera(uv, depth))

    def rays(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rays through pixels (Eq. 2-3 of the multi-view paper).

        Parameters
        ----------
        uv : (N, 2) float array
            Pixel coordinates ``(u, v)``, distorted as observed.

        Returns
        -------
        origins : (N, 3) float array
            The camera centre, repeated.
        directions : (N, 3) float array
            Unit ray directions in the world frame.
        """
        xy = self.normalized_coordinates(uv)
        d = np.column_stack([xy, np.ones(len(xy))])
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        directions = d @ self.world_T_camera[:3, :3].T
        origins = np.broadcast_to(self.center, directions.shape).copy()
        return origins, directions

    def pixel_grid(self) -> np.ndarray:
        """All pixel centres as ``(H, W, 2)`` float ``(u, v)``."""
        u, v = np.meshgrid(
            np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64)
        )
        return np.stack([u, v], axis=-1)

    def in_image(self, uv: np.ndarray) -> np.ndarray:
        """Whether pixel coordinates fall inside the image, (N,) bool."""
        uv = as_points(uv, 2, "uv")
        with np.errstate(invalid="ignore"):
            return (
                (uv[:, 0] >= -0.5)
                & (uv[:, 0] < self.width - 0.5)
                & (uv[:, 1] >= -0.5)
                & (uv[:, 1] < self.height - 0.5)
            )
