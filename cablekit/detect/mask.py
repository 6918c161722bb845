"""Foreground mask of the cable: a colour threshold and clean-up (Sec. II, multi-view paper).

The paper segments the cable with a network (DeepLabV3+); here the mask comes
from simulation ground truth or from a simple colour threshold, and is cleaned
so the cable model sees one blob: small holes filled, the largest connected
component kept (small blobs that are not the cable are dropped).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from cablekit.errors import InputError


@dataclass(frozen=True)
class ColorThreshold:
    """A cable colour and how far from it a pixel may be.

    A coloured cable is thresholded on hue and saturation, which shading barely
    changes: pixels whose hue is within ``hue_tolerance_deg`` of the cable's,
    with saturation >= ``min_saturation`` and value >= ``min_value``. A grey,
    black or white cable (saturation below ``min_saturation``) is thresholded
    on the RGB distance instead.

    Attributes
    ----------
    color : (3,) tuple of int
        Cable colour, RGB 0-255.
    tolerance : float
        Largest Euclidean RGB distance (0-255 units), grey cables only.
    hue_tolerance_deg : float
        Largest hue difference, degrees.
    min_saturation, min_value : float
        In [0, 1].
    """

    color: tuple[int, int, int] = (200, 40, 40)
    tolerance: float = 80.0
    hue_tolerance_deg: float = 20.0
    min_saturation: float = 0.35
    min_value: float = 0.08


def _hsv(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hue in degrees, saturation and value in [0, 1] of a uint8 RGB image."""
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2HSV_FULL)
    hsv = hsv.astype(np.float32)
    return hsv[..., 0] * (360.0 / 256.0), hsv[..., 1] / 255.0, hsv[..., 2] / 255.0


def threshold_mask(rgb: np.ndarray, threshold: ColorThreshold | None = None) -> np.ndarray:
    """Pixels of the cable's colour, ``(H, W)`` bool (see :class:`ColorThreshold`).

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array, RGB.
    threshold : ColorThreshold, optional
    """
    cfg = threshold or ColorThreshold()
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"rgb: expected an (H, W, 3) image, got shape {img.shape}")
    ref = np.asarray(cfg.color, dtype=np.uint8).reshape(1, 1, 3)
    h0, s0, _ = (float(x[0, 0]) for x in _hsv(ref))
    if s0 < cfg.min_saturation:
        diff = img.astype(np.float32) - ref.astype(np.float32)
        return np.einsum("hwc,hwc->hw", diff, diff) <= float(cfg.tolerance) ** 2
    h, s, v = _hsv(img)
    dh = np.abs((h - h0 + 180.0) % 360.0 - 180.0)
    return (dh <= cfg.hue_tolerance_deg) & (s >= cfg.min_saturation) & (v >= cfg.min_value)


@dataclass(frozen=True)
class MaskCleanup:
    """Settings of :func:`clean_mask`.

    Attributes
    ----------
    min_hole_area : int
        Holes smaller than this (pixels) are filled.
    opening_radius : int
        Radius (pixels) of a morphological opening removing spurs; 0 = none.
    """

    min_hole_area: int = 64
    opening_radius: int = 0


def largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected component of a mask, ``(H, W)`` bool (empty stays empty)."""
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    if n <= 1:
        return labels > 0
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels == int(np.argmax(sizes))


def fill_small_holes(mask: np.ndarray, config: MaskCleanup | None = None) -> np.ndarray:
    """Optionally open, then fill holes smaller than ``min_hole_area``, ``(H, W)`` bool.

    Every component is kept (:func:`clean_mask` keeps the largest).

    Parameters
    ----------
    mask : (H, W) bool array
        Raw cable mask.
    config : MaskCleanup, optional
    """
    cfg = config or MaskCleanup()
    m = np.asarray(mask)
    if m.ndim != 2:
        raise InputError(f"mask: expected an (H, W) array, got shape {m.shape}")
    m = m.astype(bool)
    if cfg.opening_radius > 0:
        k = cv2.getStructuringElement(
            cv2.MORPH_ELLIPSE, (2 * cfg.opening_radius + 1, 2 * cfg.opening_radius + 1)
        )
        m = cv2.morphologyEx(m.astype(np.uint8), cv2.MORPH_OPEN, k).astype(bool)
    holes = ~m
    labels, n = ndimage.label(holes)
    if n:
        sizes = np.bincount(labels.ravel())
        small = sizes < cfg.min_hole_area
        small[0] = False
        m = m | small[labels]
    return m


def clean_mask(mask: np.ndarray, config: MaskCleanup | None = None) -> np.ndarray:
    """Fill small holes, optionally open, keep the largest component, ``(H, W)`` bool.

    Parameters
    ----------
    mask : (H, W) bool array
        Raw cable mask.
    config : MaskCleanup, optional
    """
    return largest_component(fill_small_holes(mask, config))
