"""Pictures of a segmentation for people: colours that stand out, vote counts made visible.

The stored results keep the exact numbers (vote counts, float images); these
functions only decide how they are drawn. :func:`votes_picture` and
:func:`vote_overlay_picture` are the titled pictures a result folder holds
(``votes.png``, ``overlay.png``): the image at an integer zoom (nearest
neighbour, so every pixel stays a square of one colour), a title above it and a
colour bar or legend beside or below it.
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
    level = vote_level(votes[voted], top)[:, None]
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


def vote_level(votes: np.ndarray, top: int) -> np.ndarray:
    """Strength of the overlay colour for ``votes`` of ``top``: 0.4 at one vote ... 1 at ``top``."""
    return 0.4 + 0.6 * np.asarray(votes, np.float32) / max(int(top), 1)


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


#: Pictures are drawn at least this wide (pixels), the image zoomed by an integer factor.
PICTURE_MIN_WIDTH = 640
#: Where the zoomed image starts in :func:`votes_picture` and :func:`vote_overlay_picture`:
#: (column, row) of its top-left pixel (the title is above it).
PICTURE_IMAGE_ORIGIN = (8, 48)
#: Colour of pixels without votes in :func:`votes_picture` (RGB).
NO_VOTE_COLOUR = (0, 0, 0)
_DPI = 100


def picture_zoom(width: int, min_width: int = PICTURE_MIN_WIDTH) -> int:
    """The integer zoom that draws an image ``width`` pixels wide at least ``min_width`` wide
    (1 for images as wide already: they are never shrunk, so thin cables stay visible)."""
    return max(1, -(-int(min_width) // max(int(width), 1)))


def vote_colours(n_votes: int) -> np.ndarray:
    """``(n_votes + 1, 3)`` uint8 RGB: the colour of 0, 1, ..., ``n_votes`` votes in
    :func:`votes_picture`: black, then matplotlib's ``plasma`` from purple-pink (one vote)
    to yellow (every action), so even a single vote stands out on black."""
    import matplotlib

    n = max(int(n_votes), 1)
    ramp = matplotlib.colormaps["plasma"](np.linspace(0.4, 1.0, n) if n > 1 else [1.0])
    colours = np.vstack([np.asarray(NO_VOTE_COLOUR, float) / 255, ramp[:, :3]])
    return np.round(255 * colours).astype(np.uint8)


class _Layout:
    """A figure of exact pixel size: the zoomed image at (left, top), margins around it."""

    def __init__(self, shape: tuple[int, int], left: int, right: int, top: int, bottom: int):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        h, w = shape
        self.zoom = picture_zoom(w)
        self.image_size = (w * self.zoom, h * self.zoom)
        self.size = (self.image_size[0] + left + right, self.image_size[1] + top + bottom)
        self.fig = Figure(figsize=(self.size[0] / _DPI, self.size[1] / _DPI), dpi=_DPI)
        FigureCanvasAgg(self.fig)
        self.ax = self.axes_px(left, top, *self.image_size)
        self.ax.set_axis_off()

    def axes_px(self, left: float, top: float, width: float, height: float):
        """New axes at a pixel box (from the figure's top-left corner)."""
        fw, fh = self.size
        return self.fig.add_axes((left / fw, 1 - (top + height) / fh, width / fw, height / fh))

    def show(self, image: np.ndarray, **kwargs) -> object:
        """Draw ``image`` into the image axes, pixel-exact (nearest neighbour)."""
        h, w = image.shape[:2]
        return self.ax.imshow(
            image, interpolation="nearest", extent=(0, w, h, 0), resample=False, **kwargs
        )

    def rgb(self) -> np.ndarray:
        """The rendered figure, ``(H, W, 3)`` uint8 RGB."""
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()


def _count_text(votes: np.ndarray, n_actions: int) -> str:
    union = int(np.count_nonzero(votes > 0))
    every = int(np.count_nonzero(votes >= max(int(n_actions), 1)))
    plural = "s" if n_actions != 1 else ""
    return f"{n_actions} action{plural}: union {union} px, voted by all {every} px"


def votes_picture(votes: np.ndarray, n_actions: int, method: str = "") -> np.ndarray:
    """``votes.png``: V(p) in distinct colours per count, with a colour bar of the counts.

    Parameters
    ----------
    votes : (H, W) int
        V(p), the number of actions whose mask holds p.
    n_actions : int
        The largest possible count (drawn yellow, see :func:`vote_colours`).
    method : str
        Named in the title (the method whose masks voted).

    Returns
    -------
    ``(top + zoom H + bottom, left + zoom W + right, 3)`` uint8 RGB, the image zoomed by
    :func:`picture_zoom`; each zoomed pixel is exactly its count's colour.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap

    votes = np.asarray(votes)
    if votes.ndim != 2:
        raise InputError(f"votes: expected an (H, W) image, got shape {votes.shape}")
    top = max(int(n_actions), int(np.max(votes, initial=0)), 1)
    colours = vote_colours(top)
    left, top_px = PICTURE_IMAGE_ORIGIN
    layout = _Layout(votes.shape, left=left, right=120, top=top_px, bottom=8)
    cmap = ListedColormap(colours / 255.0)
    norm = BoundaryNorm(np.arange(top + 2) - 0.5, cmap.N)
    shown = layout.show(np.clip(votes, 0, top), cmap=cmap, norm=norm)
    _, image_h = layout.image_size
    bar = layout.axes_px(layout.size[0] - 104, top_px, 14, image_h)
    ticks = np.arange(top + 1) if top <= 12 else np.linspace(0, top, 7).round().astype(int)
    colourbar = layout.fig.colorbar(shown, cax=bar, ticks=ticks)
    colourbar.set_label("votes V(p): actions whose mask holds p", fontsize=8)
    colourbar.ax.tick_params(labelsize=8)
    what = f"{method} votes" if method else "Votes"
    _title(layout, f"{what} V(p) per pixel (0 = black)\n{_count_text(votes, int(n_actions))}")
    return layout.rgb()


def _overlay_legend_handles(colour: tuple[int, int, int], top: int, grasp: bool) -> list:
    """Legend entries of :func:`vote_overlay_picture`: the vote shades, the grasp, the rest."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    counts = list(range(1, top + 1)) if top <= 4 else [1, (top + 1) // 2, top]
    base = np.asarray(colour, np.float32) / 255.0
    handles = [
        Patch(
            facecolor=tuple(np.clip(vote_level(k, top) * base, 0, 1)),
            edgecolor="0.3",
            label=f"{k} vote{'s' if k != 1 else ''}" + (" (all actions)" if k == top else ""),
        )
        for k in counts
    ]
    if grasp:
        red = tuple(np.asarray(GRASP_COLOUR) / 255.0)
        handles.append(
            Line2D([], [], color=red, marker="+", markersize=9, markeredgewidth=2, lw=1,
                   label="grasped segment (outline, + centre)")
        )  # fmt: skip
    handles.append(Patch(facecolor="0.35", edgecolor="0.3", label="no votes: target image, dimmed"))
    return handles


def vote_overlay_picture(
    target_rgb: np.ndarray,
    votes: np.ndarray,
    grasp_mask: np.ndarray | None = None,
    max_votes: int | None = None,
    method: str = "",
    sequence: str = "",
) -> np.ndarray:
    """``overlay.png``: :func:`contrasting_vote_overlay` with a title and a legend.

    Parameters
    ----------
    target_rgb, votes, grasp_mask, max_votes
        As :func:`contrasting_vote_overlay` (``max_votes``: the number of actions).
    method : str
        The method whose masks voted (in the title).
    sequence : str
        The sequence name (in the title).

    Returns
    -------
    ``(H', W', 3)`` uint8 RGB: the title, the overlay zoomed by :func:`picture_zoom`
    (each zoomed pixel one colour) and the legend of its colours below it.
    """
    overlay, colour = contrasting_vote_overlay(target_rgb, votes, grasp_mask, max_votes)
    votes = np.asarray(votes)
    n_actions = int(max_votes or 0)
    top = max(n_actions, int(np.max(votes, initial=0)), 1)
    grasp = grasp_mask is not None and bool(np.any(grasp_mask))
    handles = _overlay_legend_handles(colour, top, grasp)
    width = votes.shape[1] * picture_zoom(votes.shape[1])
    columns = max(1, min(len(handles), width // 230))
    rows = -(-len(handles) // columns)
    left, top_px = PICTURE_IMAGE_ORIGIN
    layout = _Layout(votes.shape, left=left, right=left, top=top_px, bottom=12 + 22 * rows)
    layout.show(overlay)
    layout.fig.legend(
        handles=handles,
        loc="lower center",
        ncol=columns,
        fontsize=8,
        frameon=False,
        bbox_to_anchor=(0.5, 2 / layout.size[1]),
    )
    name = f"{sequence}: " if sequence else ""
    what = f"{method} votes" if method else "votes"
    _title(layout, f"{name}{what} over the target image\n{_count_text(votes, n_actions or top)}")
    return layout.rgb()


def _title(layout, text: str) -> None:
    """Two title lines in the picture's top-left corner, 8 px in."""
    layout.fig.text(8 / layout.size[0], 1 - 8 / layout.size[1], text, fontsize=9, va="top")


def picture_image(picture: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """The ``(H, W, 3)`` image drawn inside :func:`vote_overlay_picture`'s picture, unzoomed.

    Parameters
    ----------
    picture : (H', W', 3) uint8
        A picture of an ``shape`` image, or the bare image itself (result folders
        written before the pictures had titles hold the bare overlay).
    shape : (H, W)

    Raises
    ------
    InputError
        When ``picture`` is too small to hold a zoomed ``shape`` image.
    """
    picture = np.asarray(picture)
    h, w = (int(s) for s in shape)
    if picture.shape[:2] == (h, w):
        return picture
    zoom = picture_zoom(w)
    left, top = PICTURE_IMAGE_ORIGIN
    image = picture[top : top + h * zoom : zoom, left : left + w * zoom : zoom]
    if image.shape[:2] != (h, w):
        raise InputError(f"picture of shape {picture.shape} holds no {h}x{w} image")
    return np.ascontiguousarray(image)
