"""A picture a person can check a cable mask on."""

from __future__ import annotations

import numpy as np

from cablekit.detect.learned.scores import mask_boundary


def mask_overlay(rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The image dimmed, the mask tinted red, its outline bright: ``(H, W, 3)`` uint8.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array
    mask : (H, W) bool array
    """
    out = (rgb.astype(np.float32) * 0.6).astype(np.uint8)
    out[mask] = (0.35 * rgb[mask] + 0.65 * np.array([255, 30, 30])).astype(np.uint8)
    out[mask_boundary(mask)] = (255, 255, 0)
    return out
