"""Batched pinhole projection of world points into many views, with its Jacobian.

Works in undistorted pixels: the 2D curves are undistorted first
(:meth:`cablekit.camera.Camera.undistort_pixels`), so every view is an ideal
pinhole ``p = K [R^T (X - t)]`` divided by depth (Eq. 7-9 of the multi-view paper).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.camera import Camera


@dataclass(frozen=True)
class PinholeViews:
    """The ideal-pinhole part of ``n`` cameras, stacked.

    Attributes
    ----------
    K : (n, 3, 3) float array
    R : (n, 3, 3) float array
        Camera-to-world rotations.
    t : (n, 3) float array
        Camera centres, metres.
    sizes : (n, 2) int array
        ``(width, height)``.
    """

    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    sizes: np.ndarray

    @classmethod
    def from_cameras(cls, cameras: list[Camera]) -> PinholeViews:
        return cls(
            np.stack([c.K for c in cameras]),
            np.stack([c.world_T_camera[:3, :3] for c in cameras]),
            np.stack([c.world_T_camera[:3, 3] for c in cameras]),
            np.array([[c.width, c.height] for c in cameras]),
        )

    def __len__(self) -> int:
        return len(self.t)

    def project(
        self, points: np.ndarray, with_jacobian: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
        """Pixels, their Jacobian and depth of world points in every view.

        Parameters
        ----------
        points : (N, 3) float array, metres.
        with_jacobian : bool
            False skips the Jacobian (returned as None).

        Returns
        -------
        uv : (n, N, 2) float array
            Undistorted pixels ``(u, v)``; NaN at or behind a camera.
        jac : (n, N, 2, 3) float array or None
            ``d(u, v) / dX`` in pixels per metre.
        z : (n, N) float array
            Depth along each optical axis, metres.
        """
        X = np.asarray(points, dtype=np.float64)
        Y = np.matmul(X[None] - self.t[:, None, :], self.R)  # R^T (X - t), per view
        z = Y[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(z > 1e-9, 1.0 / z, np.nan)
        x, y = Y[..., 0] * inv, Y[..., 1] * inv
        fx, s, cx = self.K[:, 0, 0, None], self.K[:, 0, 1, None], self.K[:, 0, 2, None]
        fy, cy = self.K[:, 1, 1, None], self.K[:, 1, 2, None]
        uv = np.stack([fx * x + s * y + cx, fy * y + cy], axis=-1)
        if not with_jacobian:
            return uv, None, z
        # d(x, y)/dY = [[1/z, 0, -x/z], [0, 1/z, -y/z]]; pixels = K2 (x, y); dY/dX = R^T,
        # whose rows are the columns of R
        r0, r1, r2 = (self.R[:, None, :, k] for k in range(3))  # (n, 1, 3)
        du = (fx * inv)[..., None] * r0 + (s * inv)[..., None] * r1
        du -= ((fx * x + s * y) * inv)[..., None] * r2
        dv = (fy * inv)[..., None] * r1 - (fy * y * inv)[..., None] * r2
        return uv, np.stack([du, dv], axis=-2), z
