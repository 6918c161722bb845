"""Per-cable instances from an all-cable mask: crossings resolved, one 2D spline per cable.

The role ARIADNE plays in the multi-view paper (Sec. III): where several
cables cross, loop and leave the image, tell one from another and give each
its own centre line, B-spline (:mod:`cablekit.detect.spline`), width and ends,
and a label per mask pixel.

Design, and why
---------------
1. **Clean the mask** (:func:`clean_mask`). Background holes of up to
   ``hole_area_px`` pixels are filled and 8-connected pieces below
   ``speck_area_px`` are dropped as specks (reported, reason ``"speck"``).
   A real mask has both; a hole in a crossing would otherwise become a tiny
   loop of the skeleton, and a speck a cable.
2. **Thin** (:func:`~cablekit.detect.instances_graph.thin`) to a one-pixel
   skeleton and cut it into branches between *nodes*: junction clusters and
   free ends. The thinning touches only pixels whose neighbourhood changed,
   so it costs in proportion to the mask's area; the image is cropped to the
   mask first. Widths come from the distance transform along the skeleton.
3. **Prune and merge.** Short dead ends at junctions (their length plus the
   mask's depth at their tip below ``spur_widths`` widths) are bumps on the
   mask's edge or the forks a thinned cut end grows; junctions left with two
   branches dissolve. Two cables crossing at an angle thin to two three-way
   junctions joined by a short link (longer the shallower the angle): links
   below ``link_widths`` widths are absorbed, and the node then has four
   branch ends, as a crossing should. Tiny loops (an unfilled hole) are
   absorbed the same way. Pieces whose skeleton is shorter than
   ``min_elongation`` widths are rejected (``"not elongated"``): a blob, a
   stain, a thick stub.
4. **Pair branch ends at each junction** (:mod:`.instances_crossings`). Each
   end is described where it leaves the junction's distorted middle (a radius
   of the junction's spread plus ``trim_widths`` widths): direction over the
   next ``reach_widths`` widths, curvature, width and, with an image, mean
   CIELAB colour. The cost of a cable passing from one end into another is
   its turn (and the chord's turn, so two offset parallel ends do not pair),
   the curvature mismatch, the relative width difference and the colour
   difference; leaving an end unpaired costs ``unpaired`` (the cable ends at
   the junction: a T, a cable ending on another, a crossing cut by the image
   border). The minimum-cost partial matching is solved exactly per node (a
   dynamic programme over subsets; a node has 2-8 ends). Geometry decides
   by itself wherever colour is absent or the cables share a colour.
5. **Join gaps.** Free ends whose tips (the skeleton end continued along its
   direction to the mask's edge) face each other across at most
   ``max(max_gap_px, max_gap_widths * width)`` are paired the same way: a
   cable cut by a gap, a clip, or 1-pixel erosion of a thin cable stays one.
   Ends at the image border are never joined; they *leave the image*.
6. **Chain** branches from pair to pair into cables; what is left after
   starting at every unpaired end are closed loops. A cable crossing itself
   passes its own crossing twice, which the pairing handles like any other.
   The centre line is the branches' pixels, trimmed at junctions and bridged
   through each by a cubic Hermite curve along the two ends' directions, and
   continued to the tips; then smoothed, resampled every ``spacing_px`` and
   fitted with :func:`~cablekit.detect.spline.fit_bspline` (one control
   point per ``control_spacing_px``).
7. **Label pixels** by the nearest centre line, distance measured inside the
   mask: the lines seed a breadth-first growth through the mask (so a line
   never labels a neighbouring piece across the background). At a crossing
   the pixels both cables cover show the upper one. From the mask alone
   there is no telling which that is, so they are split between the two
   along the bisectors (each cable loses about half the overlap rather than
   one all of it). With an image, the shared pixels' mean CIELAB colour is
   compared with each cable's colour along its line and, when one matches
   better by ``top_colour_difference``, that cable gets them all.

Side by side. Two cables touching along a stretch thin to one branch about
twice as wide as either, between the junctions where they meet and part.
Such a branch (``side_by_side_ratio`` times as wide as the two branches at
each of its junctions, which enter it from opposite sides) is split into two
copies a quarter width to either side, each paired with the branch on its
side, so each cable keeps its own centre line through the stretch.

Limits. Where two cables lie on top of each other for a long stretch, or
touch along their whole visible length, the mask shows one cable. A cable
leaving the image and coming back is two instances. A tight loop whose hole
has closed is a dead end the chain does not walk back along.

Modules: :mod:`.instances_graph` (thinning, branches, spurs, merging),
:mod:`.instances_crossings` (end descriptors, pairing, gaps, chains),
:mod:`.instances_shapes` (shallow crossings, loops crossing themselves,
side by side), :mod:`.instances_lines` (centre lines, splines, pixel labels,
colour at crossings) and :mod:`.instances_overlay` (a picture to check by eye).

Everything per pixel is vectorised (NumPy, SciPy, OpenCV); Python loops run
over branches and nodes, of which a scene has tens. Coordinates are ``(x, y)``
= (column, row) pixels of the input image.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from cablekit.detect.instances_crossings import PairingWeights
from cablekit.detect.instances_graph import (
    SkeletonGraph,
    merge_close_junctions,
    prune_spurs,
    skeleton_graph,
    thin,
)
from cablekit.detect.instances_lines import build_cables, label_pixels, overlaps_to_top
from cablekit.detect.instances_shapes import merge_shallow_crossings
from cablekit.detect.spline import BSplineCurve
from cablekit.errors import InputError


@dataclass(frozen=True)
class InstancesConfig:
    """Settings of :func:`instances` (lengths in pixels or cable widths).

    Attributes
    ----------
    hole_area_px : int
        Background holes up to this area are filled.
    speck_area_px : int
        Mask pieces smaller than this are specks.
    min_elongation : float
        A piece whose skeleton (plus one width for the caps) is shorter than
        this many widths is rejected as not elongated.
    spur_widths, min_spur_px : float
        Dead ends shorter than ``max(min_spur_px, spur_widths * width)`` are pruned.
    link_widths : float
        Junctions joined by a branch shorter than this many widths are merged.
    max_link_widths, max_x_cost : float
        Two three-way junctions joined by a link up to ``max_link_widths`` widths
        are merged when their four other ends pair across the link at a cost
        below ``max_x_cost`` each (a shallow crossing).
    trim_widths : float
        Margin of a junction's distorted middle, in widths.
    reach_widths, min_reach_px : float
        An end's direction is measured over ``max(min_reach_px, reach_widths * width)``.
    side_by_side_ratio, side_by_side_turn_deg : float
        A branch this many times as wide as the two others at its junctions,
        which turn into it by at most this angle from either side, is two
        cables side by side (split in two).
    max_gap_px, max_gap_widths : float
        Free ends at most ``max(max_gap_px, max_gap_widths * width)`` apart may be joined.
    border_px : float
        A tip this close to the image border leaves the image.
    top_colour_difference : float
        With an image: the pixels two crossing cables share go to the cable
        whose colour they match better by at least this much (CIELAB Delta E;
        0 = split them by the nearest centre line, as without an image).
    spacing_px : float
        Spacing of the centre-line points.
    control_spacing_px : float
        Arc length per spline control point (at least 4, at most ``max_control``).
    max_control : int
    weights : PairingWeights
    """

    hole_area_px: int = 24
    speck_area_px: int = 20
    min_elongation: float = 3.0
    spur_widths: float = 1.0
    min_spur_px: float = 3.0
    link_widths: float = 1.5
    max_link_widths: float = 10.0
    max_x_cost: float = 0.8
    trim_widths: float = 0.6
    reach_widths: float = 3.0
    min_reach_px: float = 8.0
    side_by_side_ratio: float = 1.45
    side_by_side_turn_deg: float = 40.0
    max_gap_px: float = 8.0
    max_gap_widths: float = 2.5
    border_px: float = 2.0
    top_colour_difference: float = 8.0
    spacing_px: float = 2.0
    control_spacing_px: float = 20.0
    max_control: int = 64
    weights: PairingWeights = field(default_factory=PairingWeights)


@dataclass
class Cable:
    """One cable instance.

    Attributes
    ----------
    label : int
        Its value in :attr:`CableInstances.labels` (1, 2, ...; longest first).
    centre_line : (N, 2) float array
        Ordered centre-line points ``(x, y)``, pixels, ``spacing_px`` apart.
    spline : BSplineCurve
        2D B-spline fitted to the centre line (pixels), ``u`` from ``ends[0]`` to ``ends[1]``.
    width : float
        Median width, pixels.
    ends : (2, 2) float array
        First and last centre-line point ``(x, y)``.
    leaves_image : tuple of bool
        Whether each end runs off the image (touches its border).
    closed : bool
        A closed loop (no free ends).
    """

    label: int
    centre_line: np.ndarray
    spline: BSplineCurve
    width: float
    ends: np.ndarray
    leaves_image: tuple[bool, bool]
    closed: bool = False

    @property
    def length(self) -> float:
        """Centre-line length, pixels."""
        return float(np.linalg.norm(np.diff(self.centre_line, axis=0), axis=1).sum())

    def to_dict(self) -> dict:
        """JSON-ready description (pixels, ``(x, y)``)."""
        return {
            "label": self.label,
            "centre_line": np.round(self.centre_line, 2).tolist(),
            "spline": self.spline.to_dict(),
            "width_px": round(self.width, 2),
            "length_px": round(self.length, 1),
            "ends": np.round(self.ends, 2).tolist(),
            "leaves_image": list(self.leaves_image),
            "closed": self.closed,
        }


@dataclass(frozen=True)
class RejectedPiece:
    """A mask piece given no cable: ``reason`` ("speck", "not elongated"), area, where."""

    reason: str
    area: int
    centroid: tuple[float, float]
    bbox: tuple[int, int, int, int]

    def to_dict(self) -> dict:
        """JSON-ready: reason, area, centroid ``(x, y)``, bbox ``(x0, y0, x1, y1)`` exclusive."""
        return {
            "reason": self.reason,
            "area_px": self.area,
            "centroid": [round(v, 1) for v in self.centroid],
            "bbox": list(self.bbox),
        }


@dataclass(frozen=True)
class Crossing:
    """A junction where cables meet: position ``(x, y)`` and the labels passing or ending there."""

    position: tuple[float, float]
    labels: tuple[int, ...]


@dataclass
class CableInstances:
    """Result of :func:`instances`.

    Attributes
    ----------
    labels : (H, W) uint16 array
        0 = background or rejected, ``k`` = cable ``k``.
    cables : list of Cable
    rejected : list of RejectedPiece
    crossings : list of Crossing
    """

    labels: np.ndarray
    cables: list[Cable]
    rejected: list[RejectedPiece]
    crossings: list[Crossing]

    def __len__(self) -> int:
        return len(self.cables)

    def mask(self, label: int) -> np.ndarray:
        """``(H, W)`` bool mask of cable ``label``."""
        return self.labels == label


def _as_mask(mask: np.ndarray) -> np.ndarray:
    m = np.asarray(mask)
    if m.ndim != 2 or m.size == 0:
        raise InputError(f"mask: expected an (H, W) array, got shape {m.shape}")
    return m > 0


def clean_mask(
    mask: np.ndarray, config: InstancesConfig, offset: tuple[int, int] = (0, 0)
) -> tuple[np.ndarray, np.ndarray, list[RejectedPiece], tuple[np.ndarray, np.ndarray]]:
    """Fill small holes and remove specks.

    Parameters
    ----------
    mask : (H, W) bool array
    config : InstancesConfig
    offset : (x, y)
        Added to reported positions (the crop's origin in the image).

    Returns
    -------
    clean : (H, W) bool array
    pieces : (H, W) int32 array
        8-connected piece of each clean pixel (0 = none).
    rejected : list of RejectedPiece
        The specks.
    stats : tuple
        ``(stats (n, 5), centroids (n, 2))`` of the pieces, as OpenCV gives them.
    """
    m8 = mask.astype(np.uint8)
    n, lab = cv2.connectedComponents(1 - m8, connectivity=4)
    area = np.bincount(lab.ravel(), minlength=n)
    fill = area <= config.hole_area_px
    fill[0] = False
    fill[np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]])] = False  # the outside
    if fill.any():
        m8 = m8 | fill[lab].astype(np.uint8)
    _, pieces, stats, cents = cv2.connectedComponentsWithStats(m8, connectivity=8)
    speck = stats[:, cv2.CC_STAT_AREA] < config.speck_area_px
    speck[0] = False
    rejected = [_piece("speck", stats[k], cents[k], offset) for k in np.flatnonzero(speck)]
    if speck.any():
        gone = speck[pieces]
        m8[gone] = 0
        pieces[gone] = 0
    return m8 > 0, pieces, rejected, (stats, cents)


def _piece(reason: str, stat: np.ndarray, centroid: np.ndarray, offset) -> RejectedPiece:
    x, y, w, h, area = (int(v) for v in stat[:5])
    ox, oy = offset
    return RejectedPiece(
        reason,
        area,
        (float(centroid[0]) + ox, float(centroid[1]) + oy),
        (x + ox, y + oy, x + w + ox, y + h + oy),
    )


def _crop(mask: np.ndarray, margin: int = 2) -> tuple[int, int, int, int]:
    """Bounding box ``(x0, y0, x1, y1)`` of the mask, widened by ``margin``, inside the image."""
    x, y, w, h = cv2.boundingRect(mask.astype(np.uint8))
    hh, ww = mask.shape
    return max(0, x - margin), max(0, y - margin), min(ww, x + w + margin), min(hh, y + h + margin)


def instances(
    mask: np.ndarray, image: np.ndarray | None = None, config: InstancesConfig | None = None
) -> CableInstances:
    """Per-cable instances of an all-cable mask (see the module docstring).

    Parameters
    ----------
    mask : (H, W) array
        Cable mask; non-zero = cable.
    image : (H, W, 3) uint8 array, optional
        The RGB image; its colour along the cables helps pair ends at crossings.
    config : InstancesConfig, optional

    Returns
    -------
    CableInstances
    """
    cfg = config or InstancesConfig()
    full = _as_mask(mask)
    shape = full.shape
    rgb = None
    if image is not None:
        rgb = np.asarray(image)
        if rgb.shape != (*shape, 3):
            raise InputError(
                f"image: expected shape {(*shape, 3)} to match the mask, got {rgb.shape}"
            )
    labels = np.zeros(shape, dtype=np.uint16)
    if not full.any():
        return CableInstances(labels, [], [], [])
    x0, y0, x1, y1 = _crop(full)
    sub = full[y0:y1, x0:x1]
    clean, pieces, rejected, stats = clean_mask(sub, cfg, (x0, y0))
    radius = _radius(clean)
    graph = skeleton_graph(thin(clean), radius)
    prune_spurs(graph, cfg.spur_widths, cfg.min_spur_px)
    merge_close_junctions(graph, cfg.link_widths)
    merge_shallow_crossings(
        graph,
        cfg.max_link_widths,
        cfg.trim_widths,
        cfg.reach_widths,
        cfg.min_reach_px,
        cfg.max_x_cost,
        cfg.weights,
    )
    rejected += _reject_blobs(graph, clean, pieces, stats, cfg, (x0, y0))
    crop_rgb = None if rgb is None else rgb[y0:y1, x0:x1]
    cables, crossings = build_cables(graph, clean, crop_rgb, cfg, (x0, y0), shape)
    crop_labels = label_pixels(clean, cables, (x0, y0))
    if crop_rgb is not None and cfg.top_colour_difference > 0:
        overlaps_to_top(
            crop_labels, clean, cables, crossings, crop_rgb, (x0, y0), cfg.top_colour_difference
        )
    labels[y0:y1, x0:x1] = crop_labels
    return CableInstances(labels, cables, rejected, crossings)


def _radius(clean: np.ndarray) -> np.ndarray:
    """Distance of each pixel to the background (outside the crop counts as background)."""
    pad = np.pad(clean.astype(np.uint8), 1)
    return cv2.distanceTransform(pad, cv2.DIST_L2, cv2.DIST_MASK_5)[1:-1, 1:-1]


def _reject_blobs(
    graph: SkeletonGraph,
    clean: np.ndarray,
    pieces: np.ndarray,
    stats: tuple[np.ndarray, np.ndarray],
    cfg: InstancesConfig,
    offset: tuple[int, int],
) -> list[RejectedPiece]:
    """Remove pieces whose skeleton is short for their width (in place); report them."""
    table, centroids = stats
    n = len(table)
    length = np.zeros(n)
    width_sum = np.zeros(n)
    piece_of = []
    for b in graph.branches + graph.internal:
        x, y = np.round(b.pixels[0]).astype(int)
        p = int(pieces[y, x])
        piece_of.append(p)
        length[p] += b.length
        width_sum[p] += b.width * max(b.length, 1.0)
    width = np.maximum(width_sum / np.maximum(length, 1.0), 1.0)
    present = table[:, cv2.CC_STAT_AREA] >= cfg.speck_area_px
    present[0] = False
    bad = present & ((length + width < cfg.min_elongation * width) | (length == 0))
    if not bad.any():
        return []
    out = [_piece("not elongated", table[p], centroids[p], offset) for p in np.flatnonzero(bad)]
    gone = bad[pieces]
    clean[gone] = False
    pieces[gone] = 0
    keep = [not bad[p] for p in piece_of[: len(graph.branches)]]
    graph.branches = [b for b, k in zip(graph.branches, keep, strict=True) if k]
    return out
