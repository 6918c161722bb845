"""2D cable model of one image (Sec. II of the multi-view paper).

mask -> MaskSLIC superpixels -> region adjacency graph with centroids ->
terminals and ordered walk -> 2D B-spline through the walk. Beyond the paper,
the spline is then pulled onto the middle of the mask (each sample moved to
the midpoint of the mask's cross-section along the normal) and extended from
the end superpixels' centroids to the cable tips or to the image border,
which brings the centre line to a fraction of a pixel.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from scipy import ndimage

from cablekit.camera import principal_axis
from cablekit.detect.bridge import (
    Bridge,
    BridgeConfig,
    chain_components,
    curve_ends,
    paint_bridges,
)
from cablekit.detect.mask import MaskCleanup, fill_small_holes, largest_component
from cablekit.detect.silhouette import OutlineFitConfig, fit_to_outline
from cablekit.detect.skeleton import skeleton_walk, uncovered_area
from cablekit.detect.spline import (
    BSplineCurve,
    chord_length_parameters,
    distinct_points,
    fit_bspline,
    smoothing_spline,
)
from cablekit.detect.superpixels import (
    RegionAdjacencyGraph,
    SuperpixelConfig,
    cable_width,
    mask_superpixels,
    region_adjacency_graph,
)
from cablekit.detect.walk import ordered_walk
from cablekit.errors import InputError

#: Background margin (pixels) kept around the mask's bounding box.
CROP_MARGIN = 16


@dataclass(frozen=True)
class CableModelConfig:
    """Settings of :func:`cable_model_2d`.

    Attributes
    ----------
    cleanup : MaskCleanup
    superpixels : SuperpixelConfig
    smoothing_px : float
        Expected scatter (pixels) of the walk's centroids around the centre line;
        sets the smoothing of the first spline.
    refine_iterations : int
        Rounds of moving samples to the mask's cross-section midpoints (0 = the
        paper's spline through the centroids only).
    sample_spacing_px : float
        Spacing of the refinement samples along the cable.
    px_per_control : float
        Cable length (pixels) per control point of the refined spline.
    fit_tolerance_px : float
        A refined sample farther than this from the spline makes it denser
        (:func:`fit_centre_line`).
    extend_ends : bool
        Track the centre line from the end centroids to the cable tips.
    bridge : BridgeConfig
        Joining mask components split by a crossing cable (:mod:`cablekit.detect.bridge`).
    lobe_area_widths2 : float
        Mask left farther than the cable's half width from the superpixel walk
        (a loop or fold the walk cut across), in squared cable widths, above
        which the walk follows the mask's skeleton (:mod:`cablekit.detect.skeleton`);
        ``inf`` = never.
    fold_smoothing_px : float
        ``smoothing_px`` of the first spline through the skeleton walk (its
        pixels lie on the centre line; a fold's apex is a sharp turn).
    outline : OutlineFitConfig
        The last step: the centre line fitted to the mask's outline where the
        midpoint spline leaves it unexplained (bends tighter than the half width,
        :mod:`cablekit.detect.silhouette`).
    max_width_px, working_width_px : float
        A cable wider than ``max_width_px`` pixels (a close-up, a 12-megapixel
        view) is modelled on the mask resized so that it is ``working_width_px``
        wide, and the model scaled back: the steps' pixel settings are made for
        cables of a few to a few tens of pixels, and their work grows with the
        width (``inf``: never resized).
    """

    cleanup: MaskCleanup = field(default_factory=MaskCleanup)
    superpixels: SuperpixelConfig = field(default_factory=SuperpixelConfig)
    smoothing_px: float = 1.0
    refine_iterations: int = 2
    sample_spacing_px: float = 2.0
    px_per_control: float = 25.0
    fit_tolerance_px: float = 1.0
    extend_ends: bool = True
    bridge: BridgeConfig = field(default_factory=BridgeConfig)
    lobe_area_widths2: float = 1.0
    fold_smoothing_px: float = 0.3
    outline: OutlineFitConfig = field(default_factory=OutlineFitConfig)
    max_width_px: float = 40.0
    working_width_px: float = 24.0


@dataclass(frozen=True)
class CableModel2D:
    """The 2D model of a cable in one image.

    Attributes
    ----------
    curve : BSplineCurve
        Centre line ``p(u)`` in pixels ``(u, v)``, ``u`` from one terminal (0) to the other (1).
    graph : RegionAdjacencyGraph
        Superpixels of the mask and their adjacency (its terminals:
        :func:`cablekit.detect.walk.terminals`).
    walk : (L,) int array
        Graph nodes from one terminal to the other.
    width : float
        Cable width in pixels.
    mask : (H, W) bool array
        The cleaned mask the model was built from (bridged gaps included).
    gaps : tuple of (K, 2) float arrays
        Centre lines (pixels) across the gaps bridged between mask components:
        the curve there is interpolated, not seen.
    """

    curve: BSplineCurve
    graph: RegionAdjacencyGraph
    walk: np.ndarray
    width: float
    mask: np.ndarray
    gaps: tuple[np.ndarray, ...] = ()


def cross_section_midpoints(
    mask_float: np.ndarray, points: np.ndarray, normals: np.ndarray, half_length: float
) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint of the mask's cross-section through each point along its normal.

    The mask is sampled bilinearly along ``p + t n``, ``|t| <= half_length``; the
    cross-section is the run of samples >= 0.5 containing ``t = 0``, its ends
    found by linear interpolation of the 0.5 crossings.

    Parameters
    ----------
    mask_float : (H, W) float array
        Mask as 0.0 / 1.0.
    points : (N, 2) float array
        Points ``(u, v)`` near the centre line.
    normals : (N, 2) float array
        Unit normals of the centre line there.
    half_length : float
        Half the search length, pixels.

    Returns
    -------
    midpoints : (N, 2) float array
        NaN where the cross-section is not closed within the search (it touches
        the image border or is too wide) or the point is outside the mask.
    widths : (N,) float array
        Cross-section length, pixels (NaN likewise).
    """
    step = 0.25
    t = np.arange(-half_length, half_length + step / 2, step)
    xy = points[:, None, :] + t[None, :, None] * normals[:, None, :]
    vals = ndimage.map_coordinates(
        mask_float, [xy[..., 1].ravel(), xy[..., 0].ravel()], order=1, cval=np.nan
    ).reshape(xy.shape[:2])
    inside = vals >= 0.5
    centre = len(t) // 2
    n = len(points)
    mid = np.full((n, 2), np.nan)
    widths = np.full(n, np.nan)
    for k in range(n):
        row = inside[k]
        c = centre
        if not row[c]:
            near = np.flatnonzero(row)
            if near.size == 0:
                continue
            c = int(near[np.argmin(np.abs(near - centre))])
            if abs(c - centre) * step > 0.5 * half_length:
                continue
        left = c
        while left > 0 and row[left - 1]:
            left -= 1
        right = c
        while right < len(t) - 1 and row[right + 1]:
            right += 1
        if left == 0 or right == len(t) - 1:
            continue
        v = vals[k]
        if not (np.isfinite(v[left - 1]) and np.isfinite(v[right + 1])):
            continue
        tl = t[left - 1] + step * (0.5 - v[left - 1]) / (v[left] - v[left - 1])
        tr = t[right] + step * (v[right] - 0.5) / (v[right] - v[right + 1])
        mid[k] = points[k] + 0.5 * (tl + tr) * normals[k]
        widths[k] = tr - tl
    return mid, widths


def _normals(tangents: np.ndarray) -> np.ndarray:
    return np.column_stack([-tangents[:, 1], tangents[:, 0]])


def refine_centre_line(
    curve: BSplineCurve,
    mask_float: np.ndarray,
    width: float,
    config: CableModelConfig,
    keep_wide: bool = False,
) -> np.ndarray:
    """Samples of the curve moved to the mask's cross-section midpoints, ``(M, 2)``.

    Samples whose cross-section is not closed (at the image border) keep their
    position on the curve; samples whose cross-section is much narrower or
    wider than the cable (cut by an occluder or the cable's end, or merged with
    another blob) are dropped, or with ``keep_wide`` the wide ones keep their
    position on the curve (where the cable crosses itself or folds back).

    Parameters
    ----------
    curve : BSplineCurve
        Current centre line, pixels ``(u, v)``.
    mask_float : (H, W) float array
        Mask as 0.0 / 1.0.
    width : float
        Cable width, pixels.
    config : CableModelConfig
    keep_wide : bool
        Keep the samples whose cross-section is too wide on the curve.
    """
    n = max(8, int(curve.length() / config.sample_spacing_px))
    u = np.linspace(0.0, 1.0, n)
    pts = curve(u)
    mid, widths = cross_section_midpoints(
        mask_float, pts, _normals(curve.tangent(u)), max(2.0 * width, 6.0)
    )
    closed = np.isfinite(widths)
    typical = float(np.median(widths[closed])) if closed.any() else width
    wide = closed & (widths > 1.5 * typical)
    good = closed & (widths >= 0.75 * typical) & ~wide
    out = np.where((closed & ~wide)[:, None], mid, pts)
    return out[good | ~closed | (wide & keep_wide)]


def track_to_tip(
    mask_float: np.ndarray, start: np.ndarray, direction: np.ndarray, width: float
) -> np.ndarray:
    """Follow the centre line from ``start`` along ``direction`` to where the mask ends.

    Steps of half a cable width, each re-centred on the cross-section midpoint
    while the cross-section is a full cable width; from the last such point a
    straight march along the direction finds where the mask (or the image) ends.

    Returns
    -------
    (K, 2) float array of centre-line points after ``start``, the tip last (K may be 0).
    """
    h, w = mask_float.shape
    step = max(0.5 * width, 1.0)
    p = np.asarray(start, dtype=np.float64).copy()
    d = np.asarray(direction, dtype=np.float64) / np.linalg.norm(direction)
    out = []
    for _ in range(int(4 * (h + w) / step)):
        q = p + step * d
        mid, wq = cross_section_midpoints(mask_float, q[None], _normals(d[None]), max(2 * width, 6))
        if not (np.isfinite(mid[0]).all() and 0.75 * width <= wq[0] <= 1.5 * width):
            break
        q = mid[0]
        d_new = q - p
        if np.linalg.norm(d_new) > 1e-9:
            d = 0.5 * d + 0.5 * d_new / np.linalg.norm(d_new)
            d /= np.linalg.norm(d)
        out.append(q)
        p = q
    # the tip: march on in fine steps until the mask or the image ends
    s = np.arange(0.0, 4.0 * step + 0.25, 0.25)
    ray = p[None, :] + s[:, None] * d[None, :]
    vals = ndimage.map_coordinates(mask_float, [ray[:, 1], ray[:, 0]], order=1, cval=0.0)
    in_img = (
        (ray[:, 0] >= -0.5) & (ray[:, 0] <= w - 0.5) & (ray[:, 1] >= -0.5) & (ray[:, 1] <= h - 0.5)
    )
    ok = (vals >= 0.5) & in_img
    last = int(np.argmin(ok)) - 1 if not ok.all() else len(s) - 1
    if last > 0:
        out.append(ray[last])
    return np.asarray(out).reshape(-1, 2)


def cable_model_2d(mask: np.ndarray, config: CableModelConfig | None = None) -> CableModel2D:
    """The 2D cable model of Sec. II: superpixels, RAG, terminals, walk, 2D B-spline.

    Parameters
    ----------
    mask : (H, W) bool array
        Cable mask (ground truth, a colour threshold or a network).
    config : CableModelConfig, optional

    Returns
    -------
    CableModel2D

    Raises
    ------
    InputError
        When the mask has no cable pixel.

    Examples
    --------
    >>> import numpy as np
    >>> mask = np.zeros((60, 200), dtype=bool)
    >>> mask[27:34, 20:180] = True
    >>> model = cable_model_2d(mask)
    >>> ends = np.sort([model.curve(0.0)[0, 0], model.curve(1.0)[0, 0]])
    >>> bool(np.abs(ends - [19.5, 179.5]).max() < 1.0)  # the mask's edges
    True
    >>> round(model.width)
    7
    """
    cfg = config or CableModelConfig()
    filled = fill_small_holes(mask, cfg.cleanup)
    m = largest_component(filled)
    if not m.any():
        raise InputError("mask: no cable pixel in the mask")
    if np.isfinite(cfg.max_width_px):
        width = cable_width(m)
        if width > cfg.max_width_px:
            return _resized_model(filled, cfg.working_width_px / width, cfg)
    gaps: tuple[np.ndarray, ...] = ()
    if cfg.bridge.enabled:
        m, gaps = bridged_mask(filled, m, cfg)
    curve, graph, walk, width, offset = _cropped_model(m, cfg)
    labels = np.zeros(m.shape, dtype=graph.labels.dtype)
    r0, c0 = int(offset[1]), int(offset[0])
    labels[r0 : r0 + graph.labels.shape[0], c0 : c0 + graph.labels.shape[1]] = graph.labels
    graph = RegionAdjacencyGraph(labels, graph.centroids + offset, graph.areas, graph.edges)
    curve = BSplineCurve(curve.knots, curve.control_points + offset, curve.degree)
    curve = fit_to_outline(curve, m, width, gaps, cfg.outline)
    return CableModel2D(curve, graph, walk, width, m, gaps)


def _resized_model(filled: np.ndarray, scale: float, cfg: CableModelConfig) -> CableModel2D:
    """:func:`cable_model_2d` of ``filled`` resized by about ``scale`` (< 1), in full-size pixels.

    The curve, superpixel centroids and bridged gaps are mapped back with the
    pixel centres kept (``u = (u_small + 0.5) / s - 0.5``); the labels and the
    model's mask are the small ones enlarged (nearest) and, for the mask, cut
    to the full-size mask (bridged gaps kept).
    """
    import cv2

    h, w = filled.shape
    ws, hs = max(1, round(w * scale)), max(1, round(h * scale))
    small = cv2.resize(filled.astype(np.float32), (ws, hs), interpolation=cv2.INTER_AREA) >= 0.5
    model = cable_model_2d(small, replace(cfg, max_width_px=np.inf))
    factor = np.array([ws / w, hs / h])

    def up(points: np.ndarray) -> np.ndarray:
        return (np.asarray(points, dtype=np.float64) + 0.5) / factor - 0.5

    rows = np.minimum(((np.arange(h) + 0.5) * factor[1]).astype(np.intp), hs - 1)
    cols = np.minimum(((np.arange(w) + 0.5) * factor[0]).astype(np.intp), ws - 1)
    labels = model.graph.labels[np.ix_(rows, cols)]
    areas = np.bincount(labels.ravel(), minlength=model.graph.n_nodes + 1)[1:]
    graph = RegionAdjacencyGraph(labels, up(model.graph.centroids), areas, model.graph.edges)
    width = model.width / float(factor.mean())
    gaps = tuple(up(g) for g in model.gaps)
    seen = filled | paint_bridges(filled.shape, [Bridge((0, 0), g) for g in gaps], width)
    curve = BSplineCurve(model.curve.knots, up(model.curve.control_points), model.curve.degree)
    mask = model.mask[np.ix_(rows, cols)] & seen
    return CableModel2D(curve, graph, model.walk, width, mask, gaps)


def _cropped_model(
    m: np.ndarray, cfg: CableModelConfig
) -> tuple[BSplineCurve, RegionAdjacencyGraph, np.ndarray, float, np.ndarray]:
    """:func:`_model_in_window` on the mask's bounding box (with a background margin).

    SLIC and the distance transform cost grows with the window, not with the
    cable. Returns the window's curve, graph, walk and width, and the window's
    ``(u, v)`` offset in the image.
    """
    rows, cols = np.nonzero(m)
    r0, r1 = max(rows.min() - CROP_MARGIN, 0), min(rows.max() + CROP_MARGIN + 1, m.shape[0])
    c0, c1 = max(cols.min() - CROP_MARGIN, 0), min(cols.max() + CROP_MARGIN + 1, m.shape[1])
    curve, graph, walk, width = _model_in_window(m[r0:r1, c0:c1], cfg)
    return curve, graph, walk, width, np.array([c0, r0], dtype=np.float64)


def bridged_mask(
    filled: np.ndarray, largest: np.ndarray, cfg: CableModelConfig
) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """The largest chain of mask components joined across gaps (:mod:`cablekit.detect.bridge`).

    Parameters
    ----------
    filled : (H, W) bool array
        The mask with small holes filled, every component.
    largest : (H, W) bool array
        Its largest component (returned when nothing is bridged).
    cfg : CableModelConfig

    Returns
    -------
    mask : (H, W) bool array
        The chain's components and the painted bridges.
    gaps : tuple of (K, 2) float arrays
        The bridges' centre lines, pixels.
    """
    labels, n = ndimage.label(filled, structure=np.ones((3, 3), dtype=bool))
    if n <= 1:
        return largest, ()
    width = cable_width(largest)
    sizes = np.bincount(labels.ravel())
    big = np.flatnonzero(sizes >= cfg.bridge.min_length_widths * width**2)
    big = big[big > 0]
    if len(big) <= 1:
        return largest, ()
    # the largest pieces only, in label order: the work stays bounded for any mask
    big = np.sort(big[np.argsort(-sizes[big], kind="stable")[: cfg.bridge.max_components]])
    ends = []
    for k in big:
        curve, _, _, _, offset = _cropped_model(labels == k, cfg)
        ends.append(curve_ends(BSplineCurve(curve.knots, curve.control_points + offset), width))
    members, bridges = chain_components(ends, sizes[big], width, cfg.bridge)
    if not bridges:
        return largest, ()
    joined = np.isin(labels, big[members]) | paint_bridges(filled.shape, bridges, width)
    return fill_small_holes(joined, cfg.cleanup), tuple(b.polyline for b in bridges)


def _model_in_window(
    m: np.ndarray, cfg: CableModelConfig
) -> tuple[BSplineCurve, RegionAdjacencyGraph, np.ndarray, float]:
    """Superpixels, graph, walk and refined spline of a cleaned mask window."""
    width = cable_width(m)
    graph = region_adjacency_graph(mask_superpixels(m, cfg.superpixels, width))
    walk = ordered_walk(graph)
    centroids = graph.centroids[walk]
    pts = walk_points(m, centroids, width, cfg)
    folded = pts is not centroids
    if len(pts) < 2:
        # one superpixel: its principal axis
        rows, cols = np.nonzero(m)
        xy = np.column_stack([cols, rows]).astype(np.float64)
        c = xy.mean(axis=0)
        axis = principal_axis(xy)
        extent = np.abs((xy - c) @ axis).max() * 0.5
        pts = np.stack([c - extent * axis, c + extent * axis])
    curve = smoothing_spline(pts, cfg.fold_smoothing_px if folded else cfg.smoothing_px, 3)
    mf = m.astype(np.float64)
    for _ in range(cfg.refine_iterations):
        refined = refine_centre_line(curve, mf, width, cfg, keep_wide=folded)
        if cfg.extend_ends:
            head = track_to_tip(
                mf, refined[0], refined[0] - refined[min(3, len(refined) - 1)], width
            )
            tail = track_to_tip(
                mf, refined[-1], refined[-1] - refined[max(-4, -len(refined))], width
            )
            refined = np.concatenate([head[::-1], refined, tail])
        curve = fit_centre_line(distinct_points(refined, min_step=0.5), cfg, dense=folded)
    return curve, graph, walk, width


def walk_points(
    m: np.ndarray, centroids: np.ndarray, width: float, cfg: CableModelConfig
) -> np.ndarray:
    """The walk's centroids, or the skeleton walk where they cut across a loop or fold.

    Parameters
    ----------
    m : (H, W) bool array
        Cleaned mask window.
    centroids : (L, 2) float array
        The superpixel walk's centroids ``(u, v)``.
    width : float
        Cable width, pixels.
    cfg : CableModelConfig

    Returns
    -------
    (K, 2) float array of ordered centre-line points: the skeleton walk when the
    centroids leave more than ``lobe_area_widths2`` squared widths of mask
    uncovered and the skeleton walk leaves less than half as much, else ``centroids``.
    """
    if len(centroids) < 2 or not np.isfinite(cfg.lobe_area_widths2):
        return centroids
    left = uncovered_area(m, centroids, width)
    if left <= cfg.lobe_area_widths2 * width**2:
        return centroids
    path = skeleton_walk(m, width, centroids[[0, -1]])
    if path is None or uncovered_area(m, path, width) >= 0.5 * left:
        return centroids
    return path


def fit_centre_line(
    refined: np.ndarray, cfg: CableModelConfig, dense: bool = False
) -> BSplineCurve:
    """B-spline through the refined centre-line samples, denser where it would cut a bend.

    Fitted with one control point per ``px_per_control`` pixels of cable, then
    with 0.6x and 0.4x that spacing while a sample stays farther than
    ``fit_tolerance_px`` from its fit (a bend tighter than the spacing, where
    the coarse spline cuts the corner by pixels), as long as the denser fit
    fits better and is not longer than the samples' polyline (no swings
    between sparse samples); with ``dense`` (a fold's apex) down to 0.25x.

    Parameters
    ----------
    refined : (M, 2) float array
        Ordered centre-line samples, pixels, at least 0.5 px apart.
    cfg : CableModelConfig
    dense : bool
        Also try 0.25x the spacing.
    """
    u = chord_length_parameters(refined)
    length = float(np.linalg.norm(np.diff(refined, axis=0), axis=1).sum())
    best, best_err = None, np.inf
    for factor in (1.0, 0.6, 0.4, 0.25) if dense else (1.0, 0.6, 0.4):
        spacing = factor * cfg.px_per_control
        n_control = int(np.clip(round(length / spacing) + 3, 4, max(4, len(refined) // 2)))
        curve = fit_bspline(refined, u, n_control=n_control)
        err = float(np.linalg.norm(curve(u) - refined, axis=1).max())
        # a denser fit must fit better and not swing out between sparse samples
        if best is not None and (err >= best_err or curve.length() > 1.05 * length + 5.0):
            break
        best, best_err = curve, err
        if err <= cfg.fit_tolerance_px:
            break
    return best
