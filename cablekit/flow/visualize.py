"""Colour coding of flow fields (the Middlebury colour wheel of Baker et al., IJCV 2011).

Hue gives the direction of a flow vector and saturation its magnitude relative
to ``max_magnitude``: zero flow is white, a vector of ``max_magnitude`` pixels
is the fully saturated wheel colour; longer vectors are drawn darker.
"""

from __future__ import annotations

import numpy as np

from cablekit.errors import InputError
from cablekit.flow.base import check_flow

#: Hue segments of the Middlebury wheel: red-yellow, yellow-green, green-cyan,
#: cyan-blue, blue-magenta, magenta-red (number of steps in each).
WHEEL_SEGMENTS = (15, 6, 4, 11, 13, 6)


def color_wheel() -> np.ndarray:
    """The Middlebury colour wheel, ``(55, 3)`` float RGB in [0, 1], red first."""
    ry, yg, gc, cb, bm, mr = WHEEL_SEGMENTS
    ramps = []
    for n, start, ramp_channel, rising in (
        (ry, (1, 0, 0), 1, True),
        (yg, (1, 1, 0), 0, False),
        (gc, (0, 1, 0), 2, True),
        (cb, (0, 1, 1), 1, False),
        (bm, (0, 0, 1), 0, True),
        (mr, (1, 0, 1), 2, False),
    ):
        seg = np.tile(np.asarray(start, dtype=np.float64), (n, 1))
        t = np.arange(n) / n
        seg[:, ramp_channel] = t if rising else 1.0 - t
        ramps.append(seg)
    return np.concatenate(ramps)


def flow_to_rgb(flow: np.ndarray, max_magnitude: float | None = None) -> np.ndarray:
    """Colour-code a flow field with the Middlebury wheel.

    Parameters
    ----------
    flow : (H, W, 2) float array
        ``(du, dv)`` in pixels; non-finite vectors are drawn black.
    max_magnitude : float or None
        Magnitude (pixels) drawn fully saturated; None = the largest finite
        magnitude of this field (so colours of different fields differ in
        scale; pass a value to compare them).

    Returns
    -------
    (H, W, 3) uint8 RGB image.

    Examples
    --------
    >>> import numpy as np
    >>> flow_to_rgb(np.zeros((2, 2, 2), np.float32))[0, 0].tolist()
    [255, 255, 255]
    >>> flow_to_rgb(np.array([[[1.0, 0.0]]]), 1.0)[0, 0].tolist()  # +u (right) is red
    [255, 0, 0]
    """
    flow = check_flow(flow).astype(np.float64)
    finite = np.all(np.isfinite(flow), axis=2)
    u = np.where(finite, flow[..., 0], 0.0)
    v = np.where(finite, flow[..., 1], 0.0)
    magnitude = np.hypot(u, v)
    if max_magnitude is None:
        max_magnitude = float(magnitude.max()) if magnitude.size else 0.0
    elif not np.isfinite(max_magnitude) or max_magnitude <= 0:
        raise InputError(
            f"max_magnitude: expected a positive number of pixels, got {max_magnitude}"
        )
    radius = magnitude / max_magnitude if max_magnitude > 0 else np.zeros_like(magnitude)
    wheel = color_wheel()
    n = len(wheel)
    # Angle of the flow, measured so that +u is the wheel's first colour (red).
    position = (np.arctan2(v, u) % (2 * np.pi)) / (2 * np.pi) * n
    k0 = np.floor(position).astype(np.int64) % n
    k1 = (k0 + 1) % n
    frac = (position - np.floor(position))[..., None]
    colour = (1 - frac) * wheel[k0] + frac * wheel[k1]
    r = radius[..., None]
    inside = 1.0 - np.minimum(r, 1.0) * (1.0 - colour)
    outside = colour * 0.75
    rgb = np.where(r <= 1.0, inside, outside)
    rgb[~finite] = 0.0
    return np.round(rgb * 255.0).astype(np.uint8)


#: Grey levels of the checkerboard drawn where the flow is not estimated (outside the crop).
UNESTIMATED_GREYS = (96, 144)


def wheel_legend(size: int) -> np.ndarray:
    """A ``(size, size, 3)`` uint8 RGB key of :func:`flow_to_rgb`: the full colour disc.

    The centre is zero flow (white), the rim a vector of ``max_magnitude`` in each
    direction (+u right is red, +v down); outside the disc is dark grey.
    """
    c = (size - 1) / 2.0
    v, u = np.mgrid[0:size, 0:size].astype(np.float64)
    flow = np.stack([u - c, v - c], axis=2) / max(c, 1.0)
    rgb = flow_to_rgb(flow, 1.0)
    rgb[np.hypot(flow[..., 0], flow[..., 1]) > 1.0] = 48
    return rgb


def mark_unestimated(rgb: np.ndarray, valid: np.ndarray, cell: int = 8) -> np.ndarray:
    """``rgb`` with a grey checkerboard where ``valid`` is False (no flow estimated there).

    Parameters
    ----------
    rgb : (H, W, 3) uint8
    valid : (H, W) bool
    cell : int
        Checker size, pixels.
    """
    out = np.array(rgb, copy=True)
    h, w = out.shape[:2]
    rows, cols = np.mgrid[0:h, 0:w]
    checker = np.where(((rows // cell) + (cols // cell)) % 2 == 0, *UNESTIMATED_GREYS)
    outside = ~np.asarray(valid, dtype=bool)
    out[outside] = checker[outside, None].astype(np.uint8)
    return out


def add_legend(rgb: np.ndarray) -> np.ndarray:
    """``rgb`` with :func:`wheel_legend` in its bottom-right corner (1/5 of the short side)."""
    out = np.array(rgb, copy=True)
    h, w = out.shape[:2]
    size = max(min(h, w) // 5, 9)
    if size + 2 > min(h, w):
        return out
    out[h - size - 2 : h, w - size - 2 : w] = 0
    out[h - size - 1 : h - 1, w - size - 1 : w - 1] = wheel_legend(size)
    return out


def flow_picture(
    flow: np.ndarray, valid: np.ndarray | None = None, max_magnitude: float | None = None
) -> np.ndarray:
    """The colour coding of a flow for viewing: unestimated pixels checkered, wheel legend.

    Parameters
    ----------
    flow : (H, W, 2) float
    valid : (H, W) bool or None
        Where the flow was estimated (e.g. inside the crop); None = everywhere.
    max_magnitude : float or None
        As in :func:`flow_to_rgb`; computed over the valid pixels only.

    Returns
    -------
    (H, W, 3) uint8 RGB.
    """
    flow = check_flow(flow)
    if valid is not None and max_magnitude is None:
        valid = np.asarray(valid, dtype=bool)
        inside = np.where(valid[..., None], flow, 0.0)
        magnitude = np.hypot(inside[..., 0], inside[..., 1])
        finite = magnitude[np.isfinite(magnitude)]
        largest = float(finite.max()) if finite.size else 0.0
        max_magnitude = largest if largest > 0 else None
    rgb = flow_to_rgb(flow, max_magnitude)
    if valid is not None:
        rgb = mark_unestimated(rgb, valid)
    return add_legend(rgb)
