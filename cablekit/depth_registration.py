"""Register a depth image into another camera (depth not aligned to colour).

Every valid depth pixel is back-projected with the depth camera's intrinsics
(undistorted with OpenCV's model), moved into the colour camera by the rigid
transform between them and projected into the colour image; where several
land on one colour pixel the nearest wins (a z-buffer). Colour pixels no depth
pixel lands on stay 0 (missing), as in the aligned streams of RGB-D drivers.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cablekit.errors import InputError


@dataclass(frozen=True)
class DepthRegistration:
    """The two cameras of :func:`register_depth`.

    Parameters
    ----------
    depth_K : (3, 3) float array
        Depth camera intrinsics, pixels.
    depth_D : (k,) float array
        Depth camera distortion (OpenCV order; empty or zeros for none).
    colour_K : (3, 3) float array
        Colour camera intrinsics of the output image, pixels.
    colour_D : (k,) float array
        Distortion the output image keeps (zeros when it is undistorted).
    colour_T_depth : (4, 4) float array
        Maps depth-camera coordinates to colour-camera coordinates, metres.
    colour_size : (width, height)
    """

    depth_K: np.ndarray
    depth_D: np.ndarray
    colour_K: np.ndarray
    colour_D: np.ndarray
    colour_T_depth: np.ndarray
    colour_size: tuple[int, int]

    def __post_init__(self) -> None:
        T = np.asarray(self.colour_T_depth, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError(f"colour_T_depth: expected a finite 4x4 transform, got {T.shape}")


def depth_points(
    depth: np.ndarray, K: np.ndarray, D: np.ndarray, offset: tuple[float, float] = (0.0, 0.0)
) -> np.ndarray:
    """3D points ``(N, 3)`` of the valid pixels of a depth image (metres, depth camera frame).

    ``offset`` ``(du, dv)`` shifts the pixel coordinates (by 0.5: a corner of the pixel, at its depth).
    """
    v, u = np.nonzero(np.isfinite(depth) & (depth > 0))
    if u.size == 0:
        return np.zeros((0, 3))
    pixels = (np.column_stack([u, v]).astype(np.float64) + np.asarray(offset)).reshape(-1, 1, 2)
    xy = cv2.undistortPoints(pixels, K, np.asarray(D, np.float64)).reshape(-1, 2)
    z = depth[v, u].astype(np.float64)
    return np.column_stack([xy * z[:, None], z])


def _project(points: np.ndarray, reg: DepthRegistration) -> np.ndarray:
    """Colour-image pixels ``(N, 2)`` of points in the depth frame."""
    T = np.asarray(reg.colour_T_depth, dtype=np.float64)
    pc = points @ T[:3, :3].T + T[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        if np.any(np.asarray(reg.colour_D) != 0):
            D = np.asarray(reg.colour_D, np.float64)
            uv = cv2.projectPoints(pc, np.zeros(3), np.zeros(3), reg.colour_K, D)[0].reshape(-1, 2)
        else:
            uv = pc[:, :2] / pc[:, 2:3] @ reg.colour_K[:2, :2].T + reg.colour_K[:2, 2]
    uv[pc[:, 2] <= 0] = np.nan
    return uv


def register_depth(depth: np.ndarray, reg: DepthRegistration, max_footprint: int = 4) -> np.ndarray:
    """The depth image as the colour camera would see it, ``(H_c, W_c)`` float32 metres, 0 missing.

    Each depth pixel covers the colour pixels whose centres fall inside the
    bounding box of the projection of its four corners (at most ``max_footprint`` on a side; at least
    the one its centre lands on), as RGB-D drivers align depth; the nearest
    depth wins where footprints overlap.
    """
    w, h = reg.colour_size
    depth = np.asarray(depth)
    centre = depth_points(depth, reg.depth_K, reg.depth_D)
    if len(centre) == 0:
        return np.zeros((h, w), np.float32)
    T = np.asarray(reg.colour_T_depth, dtype=np.float64)
    z = (centre @ T[:3, :3].T + T[:3, 3])[:, 2]
    uv = _project(centre, reg)
    corners = np.stack(
        [
            _project(depth_points(depth, reg.depth_K, reg.depth_D, (du, dv)), reg)
            for du in (-0.5, 0.5)
            for dv in (-0.5, 0.5)
        ]
    )
    ok = np.isfinite(uv).all(axis=1) & np.isfinite(corners).all(axis=(0, 2))
    uv, corners, z = uv[ok], corners[:, ok], z[ok]
    lo = np.ceil(corners.min(axis=0))
    hi = np.ceil(corners.max(axis=0)) - 1
    centre_px = np.round(uv)
    empty = (hi < lo).any(axis=1)
    lo[empty], hi[empty] = centre_px[empty], centre_px[empty]
    hi = np.minimum(hi, lo + max_footprint - 1)
    rows, cols, zs = [], [], []
    for dy in range(max_footprint):
        for dx in range(max_footprint):
            c, r = lo[:, 0] + dx, lo[:, 1] + dy
            sel = (c <= hi[:, 0]) & (r <= hi[:, 1]) & (c >= 0) & (c < w) & (r >= 0) & (r < h)
            cols.append(c[sel].astype(np.int64))
            rows.append(r[sel].astype(np.int64))
            zs.append(z[sel])
    zbuf = np.full((h, w), np.inf)
    np.minimum.at(zbuf, (np.concatenate(rows), np.concatenate(cols)), np.concatenate(zs))
    zbuf[~np.isfinite(zbuf)] = 0.0
    return zbuf.astype(np.float32)
