"""Photometric consistency check of moving flow samples (occlusion; not in the paper).

Where the moved cable sweeps over the background, a background pixel ``p``
of the target image is covered by the cable in image k: its true
correspondence is hidden and the flow there copies the cable's motion, which
correlates with the gripper. MCor then segments a band of background beside
the cable (the main loss of precision of the union with DIS flow). Such a
sample is recognisable: the colour of image k at the matched point
``p + phi_ak(p)`` is the cable's, not the target's colour at ``p``.

:func:`photometric_mismatch` tests the brightness-constancy assumption of the
flow itself, sample by sample, at the moving pixels only: a sample whose
matched colour differs from the target's by more than ``photometric_max``
(in any RGB channel, 0-255) is excluded at that pixel exactly as an
arm-covered sample is (see :mod:`cablekit.interactive.moments`). Static
samples (``|r| <= min(tau_n, tau_m)``) and the action's reference sample are
not tested: they add nothing to the flow sums, and the reference defines
``r`` for the whole action.

Limits: the test is on raw colours, so anything that changes a surface's
colour between the target and image k also drops samples: auto-exposure, the
arm's shadow on the cable, specular highlights. Dropped samples cost recall
only (a pixel with too few valid samples is undefined, never segmented);
raise ``photometric_max`` or turn the check off for such recordings.
"""

from __future__ import annotations

import cv2
import numpy as np

from cablekit.errors import InputError


def _as_rgb(image: np.ndarray, shape: tuple[int, int], name: str) -> np.ndarray:
    """Validate an ``(H, W, 3)`` image of the flow's size (returned as an array, not copied)."""
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[:2] != shape:
        raise InputError(
            f"{name}: expected an RGB image of size {shape[1]}x{shape[0]}, got shape {arr.shape}"
        )
    return arr


#: Width of the rows the sample points are remapped in (OpenCV maps stay well below 32767).
_REMAP_WIDTH = 1024


def remap_points(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples of an image at scattered points (OpenCV ``remap``, 5-bit weights).

    Parameters
    ----------
    image : (H, W, C) uint8 array
    x, y : (n,) float arrays
        Column and row coordinates, pixels; points outside take the nearest
        border pixel.

    Returns
    -------
    (n, C) uint8 array.

    Examples
    --------
    >>> img = np.arange(12, dtype=np.uint8).reshape(3, 4, 1).repeat(3, axis=2)
    >>> remap_points(img, np.array([1.5]), np.array([0.5]))[:, 0]
    array([4], dtype=uint8)
    """
    n = len(x)
    pad = -n % _REMAP_WIDTH
    map_x = np.pad(x.astype(np.float32), (0, pad)).reshape(-1, _REMAP_WIDTH)
    map_y = np.pad(y.astype(np.float32), (0, pad)).reshape(-1, _REMAP_WIDTH)
    out = cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1, image.shape[2])[:n]


def photometric_mismatch(
    target: np.ndarray,
    image: np.ndarray,
    flow: np.ndarray,
    indices: np.ndarray,
    max_difference: float,
) -> np.ndarray:
    """Which flow samples break brightness constancy (occluded or mismatched).

    The sample at target pixel ``p`` fails when ``p + phi(p)`` lies outside
    image k or when ``max_c |I_k(p + phi(p))_c - I_target(p)_c| > max_difference``
    (bilinear interpolation in image k, OpenCV's 5-bit weights).

    Parameters
    ----------
    target : (H, W, 3) uint8 array
        Target image (RGB).
    image : (H, W, 3) uint8 array
        Image k (RGB).
    flow : (H, W, 2) float array
        ``phi_ak`` from the target to image k, pixels.
    indices : (n,) int array
        Flat (row-major) target pixels to test.
    max_difference : float
        Largest allowed per-channel colour difference (0-255).

    Returns
    -------
    (n,) bool array, True where the sample fails.

    Examples
    --------
    >>> t = np.zeros((2, 3, 3), np.uint8); t[:, 2] = 200
    >>> flow = np.zeros((2, 3, 2), np.float32); flow[..., 0] = 1.0  # everything one px right
    >>> photometric_mismatch(t, t, flow, np.array([0, 1, 2]), 30.0)
    array([False,  True,  True])
    """
    shape = flow.shape[:2]
    h, w = shape
    target = _as_rgb(target, shape, "target image")
    image = _as_rgb(image, shape, "image")
    indices = np.asarray(indices, dtype=np.int64)
    if len(indices) == 0:
        return np.zeros(0, bool)
    rows, cols = np.divmod(indices, w)
    f = np.ascontiguousarray(flow, dtype=np.float32).reshape(-1).view(np.complex64)[indices]
    x = cols + f.real
    y = rows + f.imag
    inside = (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)
    matched = remap_points(np.ascontiguousarray(image, dtype=np.uint8), x, y)
    diff = cv2.absdiff(matched, target.reshape(-1, 3)[indices].astype(np.uint8, copy=False))
    largest = np.maximum(np.maximum(diff[:, 0], diff[:, 1]), diff[:, 2])
    return ~inside | (largest > max_difference)
