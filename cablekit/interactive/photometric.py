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
"""

from __future__ import annotations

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


def sample_bilinear(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples of an image at points inside it.

    Parameters
    ----------
    image : (H, W, C) array
    x, y : (n,) float arrays
        Column and row coordinates, pixels, with ``0 <= x <= W - 1`` and
        ``0 <= y <= H - 1``.

    Returns
    -------
    (n, C) float32 array.

    Examples
    --------
    >>> img = np.arange(12, dtype=np.float32).reshape(3, 4, 1)
    >>> sample_bilinear(img, np.array([1.5]), np.array([0.5]))
    array([[3.5]], dtype=float32)
    """
    h, w = image.shape[:2]
    x0 = np.minimum(x.astype(np.int64), w - 2) if w > 1 else np.zeros(len(x), np.int64)
    y0 = np.minimum(y.astype(np.int64), h - 2) if h > 1 else np.zeros(len(y), np.int64)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx = (x - x0).astype(np.float32)[:, None]
    fy = (y - y0).astype(np.float32)[:, None]
    flat = image.reshape(h * w, -1)

    def at(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        return flat[rows * w + cols].astype(np.float32)

    top = at(y0, x0) * (1 - fx) + at(y0, x1) * fx
    bottom = at(y1, x0) * (1 - fx) + at(y1, x1) * fx
    return top * (1 - fy) + bottom * fy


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
    (bilinear interpolation in image k).

    Parameters
    ----------
    target : (H, W, 3) uint8 or float array
        Target image (RGB, 0-255).
    image : (H, W, 3) array
        Image k (RGB, 0-255).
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
    rows, cols = np.divmod(indices, w)
    f = flow.reshape(-1, 2)[indices]
    x = cols + f[:, 0].astype(np.float64)
    y = rows + f[:, 1].astype(np.float64)
    inside = (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)
    fails = ~inside
    if inside.any():
        matched = sample_bilinear(image, x[inside], y[inside])
        reference = target.reshape(-1, 3)[indices[inside]].astype(np.float32)
        diff = np.abs(matched - reference).max(axis=1)
        fails[inside] = diff > np.float32(max_difference)
    return fails
