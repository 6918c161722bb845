"""Cables from a paired skeleton graph: centre lines, splines, ends, pixel labels.

Part of :mod:`cablekit.detect.cable_instances` (see its docstring for the design).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

from cablekit.detect.instances_crossings import (
    EndDescriptor,
    Port,
    chain_cables,
    describe_end,
    join_gaps,
    node_radius,
    pair_junctions,
)
from cablekit.detect.instances_graph import SkeletonGraph
from cablekit.detect.instances_shapes import split_side_by_side
from cablekit.detect.spline import (
    BSplineCurve,
    basis_matrix,
    chord_length_parameters,
    clamped_uniform_knots,
    resample_polyline,
)

if TYPE_CHECKING:
    from cablekit.detect.cable_instances import Cable, Crossing, InstancesConfig


def describe_all(
    graph: SkeletonGraph, cfg: InstancesConfig, rgb: np.ndarray | None
) -> tuple[dict[Port, EndDescriptor], list[float]]:
    """Descriptors of every branch end, and each node's trim radius."""
    inc = graph.incident()
    trims = [node_radius(graph, j, inc[j], cfg.trim_widths) for j in range(len(graph.nodes))]
    desc = {}
    for k, b in enumerate(graph.branches):
        for side in (0, 1):
            desc[(k, side)] = describe_end(
                graph, (k, side), trims[b.ends[side]], cfg.reach_widths, cfg.min_reach_px, rgb
            )
    if rgb is not None and desc:
        means = np.array([d.colour for d in desc.values()], dtype=np.float32).reshape(-1, 1, 3)
        lab = cv2.cvtColor(means / 255.0, cv2.COLOR_RGB2Lab).reshape(-1, 3)
        for d, c in zip(desc.values(), lab, strict=True):
            d.colour = c.astype(np.float64)
    return desc, trims


def free_tips(
    graph: SkeletonGraph,
    desc: dict[Port, EndDescriptor],
    clean: np.ndarray,
    offset: tuple[int, int],
    shape: tuple[int, int],
    border_px: float,
) -> dict[Port, tuple[np.ndarray, bool]]:
    """Each free end continued along its direction to the mask's edge: ``port -> (tip, leaves)``.

    ``tip`` is in crop coordinates; ``leaves`` says whether it lies within
    ``border_px`` of the image border (``shape`` = (H, W) of the image).
    """
    ports = [
        (k, s)
        for k, b in enumerate(graph.branches)
        for s in (0, 1)
        if not graph.junction[b.ends[s]]
    ]
    if not ports:
        return {}
    start = np.array([desc[p].anchor for p in ports])
    out_dir = -np.array([desc[p].direction for p in ports])
    rad = np.array([graph.branches[k].oriented(s)[1][0] for k, s in ports])
    steps = np.arange(1, int(np.ceil(2 * rad.max() + 4)) + 1) * 0.5
    pts = start[:, None, :] + steps[None, :, None] * out_dir[:, None, :]
    ij = np.round(pts).astype(int)
    h, w = clean.shape
    ok = (ij[..., 0] >= 0) & (ij[..., 0] < w) & (ij[..., 1] >= 0) & (ij[..., 1] < h)
    inside = np.zeros(ok.shape, dtype=bool)
    inside[ok] = clean[ij[..., 1][ok], ij[..., 0][ok]]
    first_out = np.argmin(np.c_[inside, np.zeros(len(ports), bool)], axis=1)
    reach = np.where(first_out > 0, steps[np.maximum(first_out - 1, 0)], 0.0)
    tips = start + reach[:, None] * out_dir
    ox, oy = offset
    hh, ww = shape
    gx, gy = tips[:, 0] + ox, tips[:, 1] + oy
    edge = np.minimum.reduce([gx, gy, ww - 1 - gx, hh - 1 - gy])
    leaves = edge <= border_px
    return {p: (tips[i], bool(leaves[i])) for i, p in enumerate(ports)}


def _hermite(p0: np.ndarray, t0: np.ndarray, p1: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """Interior points of a cubic Hermite curve from ``p0`` (direction ``t0``) to ``p1``, ``(M, 2)``."""
    chord = float(np.linalg.norm(p1 - p0))
    n = int(np.ceil(chord))
    if n < 2:
        return np.empty((0, 2))
    t = np.linspace(0.0, 1.0, n + 1)[1:-1, None]
    h00, h10 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t
    h01, h11 = -2 * t**3 + 3 * t**2, t**3 - t**2
    return h00 * p0 + h10 * chord * t0 + h01 * p1 + h11 * chord * t1


def _smooth(points: np.ndarray, closed: bool, window: int = 5) -> np.ndarray:
    """Moving average along a polyline (ends kept; wraps when closed)."""
    if len(points) <= window:
        return points
    k = np.ones(window) / window
    half = window // 2
    if closed:
        ext = np.vstack([points[-half - 1 : -1], points, points[1 : half + 1]])
        return np.column_stack([np.convolve(ext[:, d], k, mode="valid") for d in (0, 1)])
    out = points.copy()
    for d in (0, 1):
        out[half:-half, d] = np.convolve(points[:, d], k, mode="valid")
    return out


class _ChainBuilder:
    """Turns chains of branches into centre lines (crop coordinates)."""

    def __init__(self, graph, desc, trims, tips, partner):
        self.graph, self.desc, self.trims, self.tips, self.partner = (
            graph,
            desc,
            trims,
            tips,
            partner,
        )
        self.inc = graph.incident()

    def _cross_width(self, node: int, port: Port) -> float:
        others = [self.graph.branches[k].width for k, s in self.inc[node] if (k, s) != port]
        return max(others, default=0.0)

    def _piece(self, port: Port) -> tuple[np.ndarray, np.ndarray]:
        """Pixels and radii of branch ``port[0]`` entered at ``port``, junction middles trimmed."""
        k, s = port
        b = self.graph.branches[k]
        px, rad = b.oriented(s)
        entry, leave = self.desc[(k, s)], self.desc[(k, 1 - s)]
        lo = entry.index if self.graph.junction[b.ends[s]] else 0
        hi = len(px) - 1 - (leave.index if self.graph.junction[b.ends[1 - s]] else 0)
        if hi < lo:
            lo = hi = (lo + hi) // 2
        return px[lo : hi + 1], rad[lo : hi + 1]

    def _end_point(self, port: Port, at_start: bool) -> tuple[np.ndarray | None, bool]:
        """The point added beyond an unpaired end, and whether it leaves the image."""
        k, s = port
        node = self.graph.branches[k].ends[s]
        if not self.graph.junction[node]:
            tip, leaves = self.tips[port]
            return tip, leaves
        d = self.desc[port]
        gap = float(np.linalg.norm(d.anchor - self.graph.nodes[node]))
        ext = max(0.0, gap - 0.5 * self._cross_width(node, port))
        return d.anchor - ext * d.direction, False

    def line(self, chain: list[Port], closed: bool) -> tuple[np.ndarray, np.ndarray, list[bool]]:
        """Centre line ``(N, 2)``, radii along it, and whether each end leaves the image."""
        parts, radii = [], []
        leaves = [False, False]
        head, head_leaves = (None, False) if closed else self._end_point(chain[0], True)
        if head is not None:
            parts.append(head[None])
            leaves[0] = head_leaves
        prev = None
        for port in chain:
            px, rad = self._piece(port)
            if prev is not None:
                parts.append(self._bridge(prev, port, parts[-1][-1], px[0]))
            parts.append(px)
            radii.append(rad)
            prev = (port[0], 1 - port[1])
        if closed:
            parts.append(self._bridge(prev, chain[0], parts[-1][-1], parts[0][0]))
            parts.append(parts[0][:1])
        else:
            tail, tail_leaves = self._end_point(prev, False)
            parts.append(tail[None])
            leaves[1] = tail_leaves
        return np.vstack(parts), np.concatenate(radii), leaves

    def _bridge(self, leave: Port, enter: Port, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """Points through the junction (or gap) from branch end ``leave`` into ``enter``."""
        t0 = -self.desc[leave].direction
        t1 = self.desc[enter].direction
        if self.partner.get(leave, (None, 0))[1] == -1:  # a gap: from tip to tip
            p0 = self.tips[leave][0]
            p1 = self.tips[enter][0]
            return np.vstack([p0[None], _hermite(p0, t0, p1, t1), p1[None]])
        return _hermite(p0, t0, p1, t1)


def build_cables(
    graph: SkeletonGraph,
    clean: np.ndarray,
    rgb: np.ndarray | None,
    cfg: InstancesConfig,
    offset: tuple[int, int],
    shape: tuple[int, int],
) -> tuple[list[Cable], list[Crossing]]:
    """Pair, join, chain and fit: the cables (image coordinates) and the crossings."""
    from cablekit.detect.cable_instances import Cable

    forced = split_side_by_side(
        graph,
        cfg.trim_widths,
        cfg.reach_widths,
        cfg.min_reach_px,
        cfg.side_by_side_ratio,
        cfg.side_by_side_turn_deg,
    )
    desc, trims = describe_all(graph, cfg, rgb)
    partner = pair_junctions(graph, desc, cfg.weights, forced)
    tips = free_tips(graph, desc, clean, offset, shape, cfg.border_px)
    join_gaps(graph, tips, desc, cfg.weights, cfg.max_gap_px, cfg.max_gap_widths, partner)
    chains = chain_cables(len(graph.branches), partner)
    builder = _ChainBuilder(graph, desc, trims, tips, partner)
    shift = np.asarray(offset, dtype=np.float64)
    made = []
    for chain, closed in chains:
        pts, rad, leaves = builder.line(chain, closed)
        pts = _smooth(_dedupe(pts), closed)
        if len(pts) < 2 or np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() < 1.0:
            pts = np.vstack([pts[:1], pts[:1] + np.array([[1.0, 0.0]])])
        line = resample_polyline(pts, cfg.spacing_px)
        if len(line) < 4:
            line = resample_polyline(
                pts, max(0.25, np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() / 4)
            )
        length = float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())
        n_ctrl = int(np.clip(round(length / cfg.control_spacing_px) + 3, 4, cfg.max_control))
        line = line + shift
        width = float(max(1.0, 2.0 * np.median(rad) - 1.0)) if rad.size else 1.0
        made.append((length, line, width, leaves, closed, chain, n_ctrl))
    made.sort(key=lambda m: -m[0])
    cables, label_of = [], {}
    for i, (_, line, width, leaves, closed, chain, n_ctrl) in enumerate(made):
        spline = fit_spline(line, min(n_ctrl, len(line)))
        ends = np.vstack([line[0], line[-1]])
        cables.append(Cable(i + 1, line, spline, width, ends, (leaves[0], leaves[1]), closed))
        for k, _ in chain:
            label_of[k] = i + 1
    crossings = _crossings(graph, partner, label_of, shift)
    return cables, crossings


def fit_spline(points: np.ndarray, n_control: int) -> BSplineCurve:
    """The least-squares cubic B-spline of :func:`~cablekit.detect.spline.fit_bspline` (Eq. 6).

    Chord-length parameters and clamped uniform knots, as there; the normal
    equations ``B^T B q = B^T x`` are solved directly (a few ms less per
    cable than the pseudo-inverse, for the same curve).

    Parameters
    ----------
    points : (n_s, 2) float array
        Ordered centre-line points, pixels, at least 4 distinct.
    n_control : int
        Control points, at least 4 and at most ``n_s``.
    """
    u = chord_length_parameters(points)
    knots = clamped_uniform_knots(n_control, 3)
    basis = basis_matrix(u, knots, 3)
    gram = basis.T @ basis + 1e-9 * np.eye(n_control)
    return BSplineCurve(knots, np.linalg.solve(gram, basis.T @ points), 3)


def _dedupe(points: np.ndarray) -> np.ndarray:
    keep = np.r_[True, np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-6]
    return points[keep]


def _crossings(graph, partner, label_of, shift) -> list[Crossing]:
    """Junctions where two cables pass (or one passes twice), with the labels there."""
    from cablekit.detect.cable_instances import Crossing

    out = []
    for node, ends in enumerate(graph.incident()):
        if not graph.junction[node] or len(ends) < 3:
            continue
        passes = sum(1 for p in ends if p in partner and partner[p][1] == node) // 2
        labels = sorted({label_of[k] for k, _ in ends if k in label_of})
        if passes >= 2 or (passes >= 1 and len(labels) >= 2):
            x, y = graph.nodes[node] + shift
            out.append(Crossing((float(x), float(y)), tuple(labels)))
    return out


def label_pixels(clean: np.ndarray, cables: list[Cable], offset: tuple[int, int]) -> np.ndarray:
    """Label of the nearest centre line, measured inside the mask, at each mask pixel, ``(h, w)``.

    The centre lines are drawn into a label image; their pixels on the mask
    seed a breadth-first growth through the mask, 4- and 8-neighbour steps
    alternating (an octagonal distance within 8 % of the Euclidean one), so
    each pixel takes the label of the line it reaches first without leaving
    the mask: a line never labels another piece across the background. A
    pixel two lines reach in the same step takes either. Each step touches
    only the growth's front, so the cost grows with the mask's area.

    Returns
    -------
    (h, w) uint16 array
        0 off the mask (and on a piece no line runs over).
    """
    h, w = clean.shape
    if not cables or not clean.any():
        return np.zeros((h, w), dtype=np.uint16)
    canvas = np.zeros((h + 2, w + 2), dtype=np.uint16)
    shift = np.asarray(offset, dtype=np.float64) - 1.0  # the canvas has a 1-px margin
    for c in cables:
        pts = np.round((c.centre_line - shift) * 16).astype(np.int32)
        cv2.polylines(canvas, [pts], False, int(c.label), 1, cv2.LINE_8, shift=4)
    inside = np.zeros((h + 2, w + 2), dtype=bool)
    inside[1:-1, 1:-1] = clean
    labels = np.where(inside, canvas, 0).ravel()
    inside = inside.ravel()
    stride = w + 2
    steps = (
        np.array([-stride, -1, 1, stride]),
        np.array([-stride - 1, -stride, -stride + 1, -1, 1, stride - 1, stride, stride + 1]),
    )
    stamp = np.empty(labels.size, dtype=np.int32)
    front = np.flatnonzero(labels)
    for step in range(labels.size):
        if front.size == 0:
            break
        offsets = steps[step % 2]
        reached = (front[:, None] + offsets[None, :]).ravel()
        source = np.repeat(front, offsets.size)
        new = inside[reached] & (labels[reached] == 0)
        reached, source = reached[new], source[new]
        labels[reached] = labels[source]
        front = _first_each(reached, stamp)
    return labels.reshape(h + 2, w + 2)[1:-1, 1:-1].copy()


def _first_each(idx: np.ndarray, stamp: np.ndarray) -> np.ndarray:
    """``idx`` without repeats, O(n) (``stamp``: scratch as large as the flat image)."""
    pos = np.arange(idx.size, dtype=np.int32)
    stamp[idx] = pos
    return idx[stamp[idx] == pos]


def _cable_colours(cables: list[Cable], lab: np.ndarray, offset: tuple[int, int]) -> np.ndarray:
    """Median CIELAB colour along each cable's centre line, ``(n + 1, 3)`` (row 0 unused)."""
    h, w = lab.shape[:2]
    out = np.zeros((len(cables) + 1, 3))
    for c in cables:
        ij = np.round(c.centre_line - np.asarray(offset)).astype(int)
        ok = (ij[:, 0] >= 0) & (ij[:, 0] < w) & (ij[:, 1] >= 0) & (ij[:, 1] < h)
        if ok.any():
            out[c.label] = np.median(lab[ij[ok, 1], ij[ok, 0]], axis=0)
    return out


def _window_distance(line: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    """Distance of each pixel of ``box`` (x0, y0, x1, y1) to a polyline (crop coordinates)."""
    x0, y0, x1, y1 = box
    canvas = np.ones((y1 - y0, x1 - x0), dtype=np.uint8)
    pts = np.round((line - [x0, y0]) * 16).astype(np.int32)
    cv2.polylines(canvas, [pts], False, 0, 1, cv2.LINE_8, shift=4)
    return cv2.distanceTransform(canvas, cv2.DIST_L2, cv2.DIST_MASK_5)


def overlaps_to_top(
    labels: np.ndarray,
    clean: np.ndarray,
    cables: list[Cable],
    crossings: list[Crossing],
    rgb: np.ndarray,
    offset: tuple[int, int],
    min_difference: float,
) -> None:
    """Give the pixels two crossing cables share to the one on top, by colour (in place).

    At each crossing of two cables, the mask pixels within half a width (plus
    half a pixel) of both centre lines show the upper cable. Their mean CIELAB
    colour is compared with each cable's median colour along its line; when
    one is nearer by more than ``min_difference`` (Delta E), it gets them all.

    Parameters
    ----------
    labels : (h, w) uint16 array
        Nearest-line labels of the crop, changed in place.
    clean : (h, w) bool array
    rgb : (h, w, 3) uint8 array
        The crop of the image.
    """
    lab = cv2.cvtColor(rgb.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    colour = _cable_colours(cables, lab, offset)
    by_label = {c.label: c for c in cables}
    h, w = clean.shape
    shift = np.asarray(offset, dtype=np.float64)
    for cross in crossings:
        if len(cross.labels) != 2:
            continue
        a, b = (by_label[k] for k in cross.labels)
        reach = 4.0 * max(a.width, b.width) + 8.0
        cx, cy = np.asarray(cross.position) - shift
        box = (
            max(0, int(cx - reach)),
            max(0, int(cy - reach)),
            min(w, int(cx + reach) + 1),
            min(h, int(cy + reach) + 1),
        )
        if box[2] <= box[0] or box[3] <= box[1]:
            continue
        near_a = _window_distance(a.centre_line - shift, box) <= 0.5 * a.width + 0.5
        near_b = _window_distance(b.centre_line - shift, box) <= 0.5 * b.width + 0.5
        x0, y0, x1, y1 = box
        zone = near_a & near_b & clean[y0:y1, x0:x1]
        if zone.sum() < 4:
            continue
        seen = lab[y0:y1, x0:x1][zone].mean(axis=0)
        da = float(np.linalg.norm(seen - colour[a.label]))
        db = float(np.linalg.norm(seen - colour[b.label]))
        if abs(da - db) >= min_difference:
            labels[y0:y1, x0:x1][zone] = a.label if da < db else b.label
