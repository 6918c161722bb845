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
#: Colours (RGB) of the marks of :func:`draw_multigrasp`.
PROPOSAL_COLOUR = (255, 220, 0)
SPLINE_COLOUR = (255, 0, 0)
GRASP_MARK_COLOUR = (255, 255, 255)
#: Colour of the true cable endpoints drawn over a Fig. 6 picture (magenta circles).
ENDPOINT_COLOUR = (255, 0, 255)
#: The symbols :func:`legend_strip` draws.
LEGEND_SYMBOLS = ("swatch", "circle", "cross", "outline", "line")
_FONT = cv2.FONT_HERSHEY_SIMPLEX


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
        cv2.drawContours(out, contours, -1, PROPOSAL_COLOUR, 1, offset=(x, y))
        cv2.putText(out, str(i + 1), (x, max(y - 2, 8)), _FONT, 0.4, PROPOSAL_COLOUR)
    if spline is not None:
        pts = np.round(spline.samples).astype(np.int32)
        cv2.polylines(out, [pts], False, SPLINE_COLOUR, 2)
    if grasp_pixels is not None:
        for u, v in np.asarray(grasp_pixels, dtype=np.float64).reshape(-1, 2):
            cv2.drawMarker(out, (round(u), round(v)), GRASP_MARK_COLOUR, cv2.MARKER_CROSS, 14, 2)
    return out


def vote_colour(rgb: np.ndarray, votes: np.ndarray) -> tuple[int, int, int]:
    """The colour :func:`draw_multigrasp` tints the votes of ``rgb`` with."""
    return contrasting_colour(np.asarray(rgb), np.asarray(votes) > 0, VOTE_PALETTE)


def _symbol(img: np.ndarray, kind: str, colour: tuple[int, int, int], x: int, y: int) -> None:
    """One legend symbol in the 22 x 16 px box whose top-left corner is (x, y)."""
    cx, cy = x + 11, y + 8
    if kind == "swatch":
        cv2.rectangle(img, (x + 2, y + 2), (x + 20, y + 14), colour, -1)
    elif kind == "circle":
        cv2.circle(img, (cx, cy), 7, colour, 2, cv2.LINE_AA)
    elif kind == "cross":
        cv2.drawMarker(img, (cx, cy), colour, cv2.MARKER_CROSS, 14, 2)
    elif kind == "outline":
        cv2.rectangle(img, (x + 1, y + 4), (x + 12, y + 14), colour, 1)
        cv2.putText(img, "1", (x + 14, y + 13), _FONT, 0.4, colour, 1, cv2.LINE_AA)
    elif kind == "line":
        cv2.line(img, (x + 1, cy), (x + 21, cy), colour, 2, cv2.LINE_AA)
    else:
        raise InputError(
            f"legend symbol: expected one of {', '.join(LEGEND_SYMBOLS)}, got {kind!r}"
        )


def legend_strip(
    width: int,
    entries: Sequence[tuple[str, tuple[int, int, int], str]],
    background: tuple[int, int, int] = (40, 40, 40),
) -> np.ndarray:
    """A legend to put under a picture: symbols and their meanings, in rows as wide as it.

    Parameters
    ----------
    width : int
        The picture's width, pixels.
    entries : sequence of (symbol, colour, text)
        ``symbol`` one of :data:`LEGEND_SYMBOLS`; ``colour`` (r, g, b).
    background : (r, g, b)
        Dark, so that white and yellow marks show.

    Returns
    -------
    ``(24 * rows + 8, width, 3)`` uint8 RGB; an entry that does not fit beside the
    previous ones starts the next row.
    """
    placed, x, row = [], 8, 0
    for kind, colour, text in entries:
        (tw, _), _ = cv2.getTextSize(text, _FONT, 0.45, 1)
        need = 22 + 6 + tw
        if x > 8 and x + need > width - 8:
            x, row = 8, row + 1
        placed.append((kind, colour, text, x, 4 + 24 * row))
        x += need + 18
    out = np.empty((24 * (row + 1) + 8, int(width), 3), np.uint8)
    out[...] = background
    for kind, colour, text, x0, y0 in placed:
        _symbol(out, kind, colour, x0, y0 + 2)
        cv2.putText(out, text, (x0 + 28, y0 + 15), _FONT, 0.45, (235, 235, 235), 1, cv2.LINE_AA)
    return out
