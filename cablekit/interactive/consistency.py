"""Forward-backward flow consistency of moving samples (not in paper 000).

A flow sample at target pixel ``p`` is trusted when the flow back from image
k lands where it started: with ``f`` the target->k flow (target frame) and
``b`` the k->target flow (frame of image k),

    e(p) = | f(p) + b(p + f(p)) |        (pixels, ``b`` bilinear at the matched point)

is small for a correct, unoccluded match. DIS bleeding the moved cable's
motion into the background beside it gives a forward flow that the backward
flow (computed from image k, where that background is visible or covered)
does not undo. A moving sample with ``e(p) > fb_max``, or whose matched point
lies outside image k, is excluded at that pixel through the exact correction
images, like an arm-covered sample (:mod:`cablekit.interactive.moments`).
It costs a second flow per sample.
"""

from __future__ import annotations

import cv2
import numpy as np

from cablekit.errors import InputError

#: Width of the rows the sample points are remapped in (OpenCV maps stay well below 32767).
_REMAP_WIDTH = 1024


def sample_flow(flow: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples of a flow field at scattered points, ``(n, 2)`` float32.

    Parameters
    ----------
    flow : (H, W, 2) float32
    x, y : (n,) float column and row coordinates (outside: the nearest border value)
    """
    n = len(x)
    pad = -n % _REMAP_WIDTH
    map_x = np.pad(np.asarray(x, np.float32), (0, pad)).reshape(-1, _REMAP_WIDTH)
    map_y = np.pad(np.asarray(y, np.float32), (0, pad)).reshape(-1, _REMAP_WIDTH)
    f = np.ascontiguousarray(flow, dtype=np.float32)
    out = cv2.remap(f, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1, 2)[:n]


def forward_backward_error(
    forward: np.ndarray, backward: np.ndarray, indices: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``e(p) = |f(p) + b(p + f(p))|`` (pixels) at flat target pixels, and whether
    ``p + f(p)`` lies inside image k.

    Parameters
    ----------
    forward : (H, W, 2) float32, target -> image k (target frame)
    backward : (H, W, 2) float32, image k -> target (frame of image k)
    indices : (n,) int flat (row-major) target pixels

    Returns
    -------
    error : (n,) float32, inside : (n,) bool
    """
    h, w = forward.shape[:2]
    if backward.shape != forward.shape:
        raise InputError(f"backward flow: expected shape {forward.shape}, got {np.shape(backward)}")
    idx = np.asarray(indices, np.int64)
    rows, cols = np.divmod(idx, w)
    f = np.ascontiguousarray(forward, np.float32).reshape(-1, 2)[idx]
    x = cols + f[:, 0]
    y = rows + f[:, 1]
    inside = (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)
    back = sample_flow(backward, x, y)
    error = np.hypot(f[:, 0] + back[:, 0], f[:, 1] + back[:, 1]).astype(np.float32)
    return error, inside


def forward_backward_mismatch(
    forward: np.ndarray, backward: np.ndarray, indices: np.ndarray, max_error: float
) -> np.ndarray:
    """Which samples fail the forward-backward check: ``e(p) > max_error`` or outside.

    Examples
    --------
    >>> f = np.zeros((2, 3, 2), np.float32); f[..., 0] = 1.0
    >>> b = -f.copy(); b[0, 2] = 0.0   # the backward flow does not undo (0, 1) -> (0, 2)
    >>> forward_backward_mismatch(f, b, np.array([0, 1, 2]), 0.5)
    array([False,  True,  True])
    """
    if len(indices) == 0:
        return np.zeros(0, bool)
    error, inside = forward_backward_error(forward, backward, indices)
    return ~inside | (error > np.float32(max_error))
