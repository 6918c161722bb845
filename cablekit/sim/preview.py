"""A look at a simulated scene: first and target images side by side, labelled, the grasp marked."""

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


def label_image(rgb: np.ndarray, text: str) -> np.ndarray:
    """A copy of ``rgb`` with ``text`` in white on a dark box in its top-left corner.

    The text is a thirtieth of the image width high (at least 8 px), so it reads at
    every image size without covering much of the scene.
    """
    out = np.ascontiguousarray(rgb.copy())
    scale = max(0.3, out.shape[1] / 900)
    thickness = max(1, round(scale * 1.5))
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
    pad = max(3, th // 3)
    x1, y1 = min(tw + 2 * pad, out.shape[1]), min(th + base + 2 * pad, out.shape[0])
    out[:y1, :x1] = (0.35 * out[:y1, :x1]).astype(np.uint8)
    cv2.putText(
        out, text, (pad, pad + th), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255),
        thickness, cv2.LINE_AA,
    )  # fmt: skip
    return out


def preview_image(
    first: np.ndarray, target: np.ndarray, camera: Camera, grasp_point: np.ndarray
) -> np.ndarray:
    """``(H, 2W, 3)`` uint8 RGB: the first and the target image, each labelled so in its
    top-left corner, the grasp point marked in both.

    Parameters
    ----------
    first, target : (H, W, 3) uint8 RGB images.
    camera : Camera
        Projects the grasp point.
    grasp_point : (3,) float array
        World (robot base frame) grasp position, metres.
    """
    uv, _ = camera.project(np.asarray(grasp_point, float))
    left = label_image(mark_point(first, uv[0]), "first image")
    right = label_image(mark_point(target, uv[0]), "target image (last)")
    return np.concatenate([left, right], axis=1)
