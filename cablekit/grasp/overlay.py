"""Picture of a multi-grasp result like Fig. 6 of the MCor paper (pure array drawing)."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from cablekit.errors import InputError
from cablekit.grasp.analysis import CableSpline
from cablekit.grasp.sampler import GraspProposal
from cablekit.interactive.display import OVERLAY_PALETTE, contrasting_colour

#: Vote colours of :func:`draw_multigrasp`: the overlay palette without yellow and orange
#: (the proposals' outlines) and red (the spline).
VOTE_PALETTE = tuple(c for c in OVERLAY_PALETTE if c not in ((250, 230, 30), (255, 140, 20)))


def draw_multigrasp(
    rgb: np.ndarray,
    votes: np.ndarray,
    grasp_pixels: np.ndarray | None = None,
    proposals: Sequence[GraspProposal] = (),
    spline: CableSpline | None = None,
) -> np.ndarray:
    """Overlay votes, grasps, proposals and the cable spline on an image.

    Votes are shades of green as in Fig. 4 and 6 (stronger = more votes), or of
    magenta, cyan or blue when the voted pixels are themselves green-ish (see
    :func:`~cablekit.interactive.display.contrasting_colour`), executed grasps white ``+`` markers, proposals yellow segment outlines
    with their index, the spline a red curve.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array, RGB
    votes : (H, W) int array
    grasp_pixels : (G, 2) float array, optional
        ``(u, v)`` of executed grasps.
    proposals : sequence of GraspProposal
    spline : CableSpline, optional

    Returns
    -------
    (H, W, 3) uint8 RGB image.
    """
    img = np.asarray(rgb)
    votes = np.asarray(votes)
    if img.ndim != 3 or img.shape[2] != 3 or votes.shape != img.shape[:2]:
        raise InputError(
            f"rgb, votes: expected (H, W, 3) and (H, W) arrays, got {img.shape} and {votes.shape}"
        )
    out = img.astype(np.float32)
    top = max(int(votes.max()), 1)
    alpha = (np.clip(votes, 0, top) / top * 0.75)[..., None]
    colour = contrasting_colour(img, votes > 0, VOTE_PALETTE)
    shade = np.empty_like(out)
    shade[...] = colour
    out = np.where(votes[..., None] > 0, (1 - alpha) * out + alpha * shade, out)
    out = np.ascontiguousarray(out.clip(0, 255).astype(np.uint8))
    for i, p in enumerate(proposals):
        contours, _ = cv2.findContours(
            p.mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
        )
        x, y = p.bbox[:2]
        cv2.drawContours(out, contours, -1, (255, 220, 0), 1, offset=(x, y))
        cv2.putText(
            out, str(i + 1), (x, max(y - 2, 8)), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 220, 0)
        )
    if spline is not None:
        pts = np.round(spline.samples).astype(np.int32)
        cv2.polylines(out, [pts], False, (255, 0, 0), 2)
    if grasp_pixels is not None:
        for u, v in np.asarray(grasp_pixels, dtype=np.float64).reshape(-1, 2):
            cv2.drawMarker(out, (round(u), round(v)), (255, 255, 255), cv2.MARKER_CROSS, 14, 2)
    return out
