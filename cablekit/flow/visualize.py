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
