"""A look at a simulated scene: first and target images side by side, the grasp marked."""

from __future__ import annotations

import cv2
import numpy as np

from cablekit.camera import Camera


def mark_point(rgb: np.ndarray, uv: np.ndarray, color=(255, 0, 255)) -> np.ndarray:
    """A copy of ``rgb`` with a ``+`` and a circle at pixel ``(u, v)``."""
    out = np.ascontiguousarray(rgb.copy())
    if uv is None or not np.all(np.isfinite(uv)):
        return out
    size = max(6, rgb.shape[1] // 80)
    centre = (round(float(uv[0])), round(float(uv[1])))
    thickness = max(1, rgb.shape[1] // 640)
    cv2.drawMarker(out, centre, color, cv2.MARKER_CROSS, 2 * size, thickness + 1, cv2.LINE_AA)
    cv2.circle(out, centre, 2 * size, color, thickness, cv2.LINE_AA)
    return out


def preview_image(
    first: np.ndarray, target: np.ndarray, camera: Camera, grasp_point: np.ndarray
) -> np.ndarray:
    """``(H, 2W, 3)`` uint8 RGB: the first and the target image, grasp point marked in both.

    Parameters
    ----------
    first, target : (H, W, 3) uint8 RGB images.
    camera : Camera
        Projects the grasp point.
    grasp_point : (3,) float array
        World (robot base frame) grasp position, metres.
    """
    uv, _ = camera.project(np.asarray(grasp_point, float))
    return np.concatenate([mark_point(first, uv[0]), mark_point(target, uv[0])], axis=1)
