"""Centre-line walk over the mask's skeleton, for loops and tight folds.

The superpixel walk (:mod:`cablekit.detect.walk`) is the longest path of a
tree: where the cable crosses itself in the image or folds back tighter than
its width, the mask's loop or lobe is a side branch of that tree and the walk
cuts across its base. This module finds such lobes (mask left far from the
walk) and walks the mask's skeleton instead: short branches between junctions
are contracted (the two junctions of an X-shaped crossing become one), short
spurs are pruned, and the walk goes from one terminal to the other over every
branch, straight on at each junction (direction continuity, so a self-crossing
is passed twice), around a loop once and out and back along a long dead end
(a fold whose hole is closed).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from skimage.draw import line as draw_line
from skimage.morphology import skeletonize

_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class Branch:
    """One skeleton branch between two nodes.

    Attributes
    ----------
    ends : tuple of int
        Node ids at the start and the end of ``pixels``.
    pixels : (K, 2) float array
        Ordered skeleton pixels ``(u, v)`` from ``ends[0]`` to ``ends[1]``.
    """

    ends: tuple[int, int]
    pixels: np.ndarray

    @property
    def length(self) -> float:
        """Polyline length, pixels."""
        return float(np.linalg.norm(np.diff(self.pixels, axis=0), axis=1).sum())


def uncovered_area(mask: np.ndarray, points: np.ndarray, width: float) -> float:
    """Mask area farther than ``0.85 width`` from a polyline extended at its ends, pixels.

    Parameters
    ----------
    mask : (H, W) bool array
    points : (L, 2) float array
        Ordered polyline ``(u, v)`` (e.g. the walk's centroids).
    width : float
        Cable width, pixels.
    """
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) >= 2:
        head = pts[0] - pts[1]
        tail = pts[-1] - pts[-2]
        ext = 1.5 * width
        head = pts[0] + ext * head / max(np.linalg.norm(head), 1e-9)
        tail = pts[-1] + ext * tail / max(np.linalg.norm(tail), 1e-9)
        pts = np.vstack([head, pts, tail])
    return float((mask & (_distance_to_polyline(mask.shape, pts) > 0.85 * width)).sum())


def _distance_to_polyline(shape: tuple[int, int], pts: np.ndarray) -> np.ndarray:
    """Distance of every pixel to a rasterised polyline ``(u, v)``, ``(H, W)``."""
    drawn = np.zeros(shape, dtype=bool)
    h, w = shape
    ij = np.round(pts).astype(int)
    for a, b in itertools.pairwise(ij):
        rr, cc = draw_line(a[1], a[0], b[1], b[0])
        ok = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        drawn[rr[ok], cc[ok]] = True
    if not drawn.any():
        return np.full(shape, np.inf)
    return ndimage.distance_transform_edt(~drawn)


def _order_pixels(rc: np.ndarray) -> np.ndarray:
    """Pixels ``(row, col)`` of a thin open path in walking order, from an end."""
    if len(rc) <= 2:
        return rc
    index = {(int(r), int(c)): k for k, (r, c) in enumerate(rc)}
    steps = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
    steps.sort(key=lambda s: abs(s[0]) + abs(s[1]))  # 4-neighbours first

    def neighbours(k: int) -> list[int]:
        r, c = rc[k]
        return [index[(r + dr, c + dc)] for dr, dc in steps if (r + dr, c + dc) in index]

    degree = np.array([len(neighbours(k)) for k in range(len(rc))])
    start = int(np.argmin(degree))
    order, seen = [start], {start}
    while True:
        nxt = [k for k in neighbours(order[-1]) if k not in seen]
        if not nxt:
            break
        order.append(nxt[0])
        seen.add(nxt[0])
    return rc[order]


def skeleton_branches(mask: np.ndarray) -> tuple[np.ndarray, list[Branch], np.ndarray]:
    """The mask's skeleton as nodes (junctions, free ends) and the branches between them.

    Returns
    -------
    nodes : (N, 2) float array
        Node positions ``(u, v)``: junction clusters (their mean pixel) and free ends.
    branches : list of Branch
    is_free : (N,) bool array
        True for a free end (a skeleton pixel with one neighbour).
    """
    skel = skeletonize(mask)
    count = ndimage.convolve(skel.astype(int), _EIGHT.astype(int), mode="constant") - 1
    junction = skel & (count >= 3)
    jlab, nj = ndimage.label(junction, structure=_EIGHT)
    nodes = [np.argwhere(jlab == k + 1).mean(axis=0)[::-1] for k in range(nj)]
    is_free = [False] * nj
    blab, nb = ndimage.label(skel & ~junction, structure=_EIGHT)
    near_j = ndimage.grey_dilation(jlab, footprint=_EIGHT)
    branches = []
    for k in range(nb):
        rc = _order_pixels(np.argwhere(blab == k + 1))
        ends = []
        for r, c in (rc[0], rc[-1]):
            j = int(near_j[r, c])
            if j > 0:
                ends.append(j - 1)
            else:
                nodes.append(np.array([c, r], dtype=np.float64))
                is_free.append(True)
                ends.append(len(nodes) - 1)
        if len(rc) == 1 and ends[0] != ends[1] and is_free[ends[1]]:
            nodes.pop()
            is_free.pop()
            ends[1] = ends[0]
        branches.append(Branch((ends[0], ends[1]), rc[:, ::-1].astype(np.float64)))
    return np.asarray(nodes).reshape(-1, 2), branches, np.asarray(is_free, dtype=bool)


def contract_short_links(
    nodes: np.ndarray, branches: list[Branch], is_free: np.ndarray, max_length: float
) -> tuple[np.ndarray, list[Branch]]:
    """Merge junctions joined by a branch shorter than ``max_length`` (an X's two halves).

    Returns the merged node positions (means of the merged junctions; free ends
    kept) and the remaining branches with renumbered ends.
    """
    parent = list(range(len(nodes)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    kept = []
    for b in branches:
        a, c = b.ends
        if a != c and not is_free[a] and not is_free[c] and b.length < max_length:
            parent[root(a)] = root(c)
        else:
            kept.append(b)
    roots = np.array([root(i) for i in range(len(nodes))])
    merged = np.array([nodes[roots == roots[i]].mean(axis=0) for i in range(len(nodes))])
    out = [Branch((int(roots[b.ends[0]]), int(roots[b.ends[1]])), b.pixels) for b in kept]
    return merged, out


def _leaving(branch: Branch, node: int, nodes: np.ndarray, reach: float) -> np.ndarray:
    """Unit direction in which ``branch`` leaves ``node``: to its pixel ``reach`` along."""
    px = branch.pixels if branch.ends[0] == node else branch.pixels[::-1]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(px, axis=0), axis=1))])
    far = px[min(int(np.searchsorted(s, reach)), len(px) - 1)]
    d = far - nodes[node]
    return d / max(np.linalg.norm(d), 1e-9)


def _oriented(branch: Branch, node: int) -> np.ndarray:
    """The branch's pixels starting at ``node``."""
    return branch.pixels if branch.ends[0] == node else branch.pixels[::-1]


def _trimmed(px: np.ndarray, start: np.ndarray | None, end: np.ndarray | None, r: float):
    """Pixels farther than ``r`` from the junction positions ``start`` / ``end`` (None: keep)."""
    keep = np.ones(len(px), dtype=bool)
    for q in (start, end):
        if q is not None:
            keep &= np.linalg.norm(px - q, axis=1) > r
    return px[keep] if keep.sum() >= 2 else px[[0, -1]] if len(px) >= 2 else px


def walk_counts(branches: list[Branch], n_nodes: int, start: int, end: int) -> list[int] | None:
    """How often each branch is walked so that one walk from ``start`` to ``end`` covers all.

    Every node but ``start`` and ``end`` needs an even number of branch ends
    (a loop counts twice); odd nodes are paired by walking the shortest branch
    joining two of them twice (a dead end: out and back; the link of an
    X-shaped crossing: once per pass). None when an odd node has no such partner.
    """
    counts = [1] * len(branches)
    degree = np.zeros(n_nodes, dtype=int)
    for b in branches:
        np.add.at(degree, list(b.ends), 1)
    odd = {int(i) for i in np.flatnonzero(degree % 2)} ^ {start, end}
    for k in sorted(range(len(branches)), key=lambda k: branches[k].length):
        a, c = branches[k].ends
        if a != c and a in odd and c in odd:
            counts[k] += 1
            odd -= {a, c}
    return None if odd else counts


def traverse(
    nodes: np.ndarray,
    branches: list[Branch],
    is_free: np.ndarray,
    start: int,
    end: int,
    width: float,
) -> tuple[np.ndarray, int]:
    """Walk from node ``start`` to ``end`` over every branch, straight on at junctions.

    Each branch is walked :func:`walk_counts` times. At a junction the next
    branch is the one leaving most nearly in the arrival direction, the branch
    to ``end`` kept for last; a loop (both ends at one junction) is entered at
    its better-aligned end. Branch pixels within ``0.6 width`` of a junction
    are left out where three or more meet, so the path runs straight through
    the junction.

    Returns
    -------
    path : (K, 2) float array
        Ordered centre-line points ``(u, v)``.
    left : int
        Branch walks not made (0 when the walk covered the skeleton; -1 when
        no such walk exists).
    """
    reach, trim = max(width, 3.0), 0.6 * width
    counts = walk_counts(branches, len(nodes), start, end)
    if counts is None:
        return nodes[[start, end]], -1
    degree = np.zeros(len(nodes), dtype=int)
    for b, c in zip(branches, counts, strict=True):
        np.add.at(degree, list(b.ends), c)
    junction = ~is_free & (degree >= 3)

    def jpos(i: int) -> np.ndarray | None:
        return nodes[i] if junction[i] else None

    path = [nodes[start][None]]
    node, heading = start, None
    for _ in range(sum(counts) + 1):
        options = [k for k in range(len(branches)) if counts[k] and node in branches[k].ends]
        if not options:
            break
        to_end = [k for k in options if end in branches[k].ends and node != end]
        if len(options) > len(to_end):
            options = [k for k in options if k not in to_end]
        cand = []
        for k in options:
            b = branches[k]
            px = _oriented(b, node)
            for flip in (False, True) if b.ends[0] == b.ends[1] else (False,):
                q = px[::-1] if flip else px
                d = _leaving(Branch((node, node), q), node, nodes, reach)
                cand.append((0.0 if heading is None else float(d @ heading), k, q))
        _, k, px = max(cand, key=lambda c: c[0])
        counts[k] -= 1
        b = branches[k]
        other = b.ends[1] if b.ends[0] == node else b.ends[0]
        path.append(_trimmed(px, jpos(node), jpos(other), trim))
        tail = px[-min(len(px), max(2, int(reach))) :]
        arrive = tail[-1] - tail[0]
        heading = arrive / max(np.linalg.norm(arrive), 1e-9)
        node = other
        if node == end and not sum(counts):
            break
    path.append(nodes[node][None])
    return np.vstack(path), int(sum(counts)) if node == end else max(int(sum(counts)), 1)


def extend_to_cap(branch: Branch, free: int, mask: np.ndarray, width: float) -> Branch:
    """A dead end's pixels continued from its free end to the fold's apex.

    The skeleton of a closed fold stops short of the fold's round end; the
    cable's centre line turns half a width inside the mask's edge. The branch
    is continued straight (its last width's direction) to that point.
    """
    px = branch.pixels if branch.ends[1] == free else branch.pixels[::-1]
    back = px[max(0, len(px) - 1 - int(max(width, 3.0)))]
    d = px[-1] - back
    if np.linalg.norm(d) < 1e-9:
        return branch
    d /= np.linalg.norm(d)
    s = np.arange(1.0, 2.0 * width, 1.0)
    ray = px[-1] + s[:, None] * d
    inside = ndimage.map_coordinates(mask.astype(float), [ray[:, 1], ray[:, 0]], order=1, cval=0.0)
    out = np.flatnonzero(inside < 0.5)
    reach = (s[out[0]] if out.size else s[-1]) - 0.5 * width
    if reach < 1.0:
        return branch
    px = np.vstack([px, px[-1] + np.arange(1.0, reach + 0.5, 1.0)[:, None] * d])
    return Branch(branch.ends, px if branch.ends[1] == free else px[::-1])


def mask_core(mask: np.ndarray, width: float, margin: float) -> np.ndarray:
    """The mask shrunk by ``(0.5 - margin) width``: a band around the centre line, ``(H, W)``.

    The tube's silhouette is its centre line widened by half a width, so the
    shrunk mask keeps the centre line where the strands of a fold merge: its
    skeleton runs on to the fold's apex instead of stopping in the middle of
    the merged blob. The mask itself is returned when the shrinking splits it
    (a mask narrower than its typical width somewhere).
    """
    core = ndimage.distance_transform_edt(mask) > (0.5 - margin) * width
    _, n = ndimage.label(core, structure=_EIGHT)
    if n != 1:
        return mask
    return core


def skeleton_walk(
    mask: np.ndarray,
    width: float,
    ends: np.ndarray,
    spur_widths: float = 0.5,
    core_margin: float = 0.25,
) -> np.ndarray | None:
    """Ordered centre-line points over the mask's skeleton, terminal to terminal.

    Parameters
    ----------
    mask : (H, W) bool array
        Cleaned cable mask (one component).
    width : float
        Cable width, pixels.
    ends : (2, 2) float array
        Approximate cable ends ``(u, v)`` (e.g. the superpixel walk's end
        centroids); the free ends of the skeleton nearest them are the terminals.
    spur_widths : float
        Dead ends are continued to the fold's apex (:func:`extend_to_cap`);
        those whose apex lies less than this many widths from their junction
        are pruned (skeleton noise at the mask's edge).
    core_margin : float
        The skeleton is that of :func:`mask_core` with this margin, in widths.

    Returns
    -------
    (K, 2) float array (the last half width at either terminal left out:
    the tips are tracked afterwards), or None when the skeleton has no two distinct
    terminals or the walk misses a branch.
    """
    nodes, branches, is_free = skeleton_branches(mask_core(mask, width, core_margin))
    if len(branches) == 0 or is_free.sum() < 2:
        return None
    free = np.flatnonzero(is_free)
    d = np.linalg.norm(nodes[free][None] - np.asarray(ends)[:, None], axis=2)
    a = int(free[np.argmin(d[0])])
    d[1, free == a] = np.inf
    b = int(free[np.argmin(d[1])])
    kept = []
    for br in branches:
        tip = [e for e in br.ends if is_free[e] and e not in (a, b)]
        if not tip:
            kept.append(br)
            continue
        if br.ends[0] == br.ends[1]:
            continue
        ext = extend_to_cap(br, tip[0], mask, width)
        base = br.ends[1] if br.ends[0] == tip[0] else br.ends[0]
        far = ext.pixels[-1] if ext.ends[1] == tip[0] else ext.pixels[0]
        if np.linalg.norm(far - nodes[base]) >= spur_widths * width:
            kept.append(ext)
    nodes, kept = contract_short_links(nodes, kept, is_free, width)
    path, left = traverse(nodes, kept, is_free, a, b, width)
    if left:
        return None
    # the skeleton's last pixels can hook aside; the tips are tracked afterwards
    return _trimmed(path, path[0], path[-1], 0.5 * width)
