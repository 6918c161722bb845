"""Pictures of a segmentation for people: colours that stand out, vote counts made visible.

The stored results keep the exact numbers (vote counts, float images); these
functions only decide how they are drawn.
"""

from __future__ import annotations

import numpy as np

from cablekit.errors import InputError

#: Candidate overlay colours (RGB): green (as in Fig. 4), magenta, cyan, yellow, blue, orange.
OVERLAY_PALETTE = (
    (30, 230, 30),
    (240, 40, 220),
    (30, 220, 240),
    (250, 230, 30),
    (40, 80, 255),
    (255, 140, 20),
)
#: Colour of the grasped segment's outline and centre mark (RGB).
GRASP_COLOUR = (255, 40, 40)


def contrasting_colour(
    rgb: np.ndarray,
    region: np.ndarray | None = None,
    palette: tuple[tuple[int, int, int], ...] = OVERLAY_PALETTE,
) -> tuple[int, int, int]:
    """The palette colour farthest (RGB distance) from the typical colours under ``region``.

    Parameters
    ----------
    rgb : (H, W, 3) uint8
    region : (H, W) bool or None
        The pixels the colour is drawn on (e.g. the voted pixels); None or empty = all.
    palette : tuple of (r, g, b)
        The candidates (default :data:`OVERLAY_PALETTE`), best first on ties.

    Returns
    -------
    (r, g, b) from :data:`OVERLAY_PALETTE` whose smallest distance to the 10th, 50th and
    90th percentile colours of the region is largest (the first on ties), so a green
    cable is not drawn in green.
    """
    pixels = np.asarray(rgb, dtype=np.float64).reshape(-1, 3)
    if region is not None and np.any(region):
        pixels = pixels[np.asarray(region, dtype=bool).reshape(-1)]
    typical = np.percentile(pixels, [10, 50, 90], axis=0)  # (3 percentiles, 3 channels)
    candidates = np.asarray(palette, dtype=np.float64)
    distance = np.linalg.norm(candidates[:, None, :] - typical[None, :, :], axis=2).min(axis=1)
    return tuple(int(c) for c in palette[int(np.argmax(distance))])


def contrasting_vote_overlay(
    target_rgb: np.ndarray,
    votes: np.ndarray,
    grasp_mask: np.ndarray | None = None,
    max_votes: int | None = None,
) -> tuple[np.ndarray, tuple[int, int, int]]:
    """The dimmed target image with the votes drawn in a colour that contrasts with it.

    Parameters
    ----------
    target_rgb : (H, W, 3) uint8
    votes : (H, W) int
        ``V(p)``; stronger colour for more votes.
    grasp_mask : (H, W) bool, optional
        The grasped segment: outline and centroid "+" in :data:`GRASP_COLOUR`.
    max_votes : int, optional
        Votes drawn at full strength (default: the maximum of ``votes``).

    Returns
    -------
    (H, W, 3) uint8 RGB image, and the colour chosen (see :func:`contrasting_colour`).
    """
    import cv2

    rgb = np.asarray(target_rgb, dtype=np.uint8)
    votes = np.asarray(votes)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[:2] != votes.shape:
        raise InputError(
            f"target image: expected (H, W, 3) matching votes {votes.shape}, got {rgb.shape}"
        )
    voted = votes > 0
    colour = contrasting_colour(rgb, voted)
    out = (0.6 * rgb).astype(np.uint8)
    top = max(int(max_votes or 0), int(np.max(votes, initial=0)), 1)
    level = (0.4 + 0.6 * votes[voted].astype(np.float32) / top)[:, None]
    drawn = level * np.asarray(colour, np.float32) + (1 - level) * 0.25 * rgb[voted]
    out[voted] = np.clip(drawn, 0, 255).astype(np.uint8)
    if grasp_mask is not None and np.any(grasp_mask):
        g = np.asarray(grasp_mask, dtype=np.uint8)
        contours, _ = cv2.findContours(g, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(out, contours, -1, GRASP_COLOUR, 1)
        rows, cols = np.nonzero(g)
        centre = (round(float(cols.mean())), round(float(rows.mean())))
        cv2.drawMarker(out, centre, GRASP_COLOUR, cv2.MARKER_CROSS, 15, 2)
    return out, colour


def votes_for_viewing(votes: np.ndarray, max_votes: int | None = None) -> np.ndarray:
    """Vote counts as an 8-bit grey image a viewer shows: ``max_votes`` votes are white.

    Parameters
    ----------
    votes : (H, W) int
    max_votes : int, optional
        Count drawn white (default: the largest count, at least 1).

    Returns
    -------
    (H, W) uint8: ``round(255 * votes / max_votes)``, clipped; 0 stays black.
    """
    v = np.asarray(votes, dtype=np.float64)
    top = max(int(max_votes or 0), int(np.max(v, initial=0)), 1)
    return np.clip(np.round(255.0 * v / top), 0, 255).astype(np.uint8)
