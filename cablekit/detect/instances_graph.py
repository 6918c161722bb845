"""Skeleton graph of an all-cable mask: thinning, branches between nodes, spur pruning.

Part of :mod:`cablekit.detect.cable_instances` (see its docstring for the design).
The mask is thinned to a one-pixel skeleton and cut into *branches* (paths of
pixels with two neighbours) between *nodes*: junction clusters (pixels with
three or more neighbours, touching ones grouped) and free ends. Everything is
vectorised over pixels; Python loops run over branches and nodes only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra
from skimage.morphology import skeletonize

#: Neighbour offsets ``(row, col)`` in Zhang-Suen order P2..P9 (N, NE, E, SE, S, SW, W, NW).
_RING = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))


def _corner_tables() -> np.ndarray:
    """Deletion tables over the 256 neighbour codes (bit k = neighbour P(k+2)), ``(4, 256)``.

    Each marks pixels at the inside corner of a 4-connected step (two
    4-neighbours at a right angle, the three opposite pixels empty): the step's
    two other pixels touch diagonally, so removing it keeps the line connected
    and leaves every pixel of a line two neighbours.
    """
    bits = ((np.arange(256)[:, None] >> np.arange(8)) & 1).astype(bool)
    p2, p3, p4, p5, p6, p7, p8, p9 = bits.T
    return np.stack(
        [
            p2 & p4 & ~p6 & ~p7 & ~p8,
            p4 & p6 & ~p8 & ~p9 & ~p2,
            p6 & p8 & ~p2 & ~p3 & ~p4,
            p8 & p2 & ~p4 & ~p5 & ~p6,
        ]
    )


_CORNER = _corner_tables()


def _codes(flat: np.ndarray, idx: np.ndarray, off: np.ndarray) -> np.ndarray:
    """Neighbour codes (0-255) of the flat pixel indices ``idx``."""
    bits = flat[idx[:, None] + off[None, :]]
    return np.packbits(bits, axis=1, bitorder="little").ravel()


def thin(mask: np.ndarray) -> np.ndarray:
    """One-pixel-wide skeleton of a binary mask, ``(H, W)`` bool.

    scikit-image's thinning (crop the mask first: its cost grows with the
    array's size times the mask's width), then the inside corners of
    4-connected steps removed, so every pixel of a line has two neighbours.

    Parameters
    ----------
    mask : (H, W) bool array
    """
    h, w = mask.shape
    pad = np.zeros((h + 2, w + 2), dtype=np.uint8)
    pad[1:-1, 1:-1] = skeletonize(mask)
    flat = pad.ravel()
    off = np.array([dr * (w + 2) + dc for dr, dc in _RING], dtype=np.int64)
    on = np.flatnonzero(flat)
    for table in _CORNER:
        on = on[flat[on] > 0]
        flat[on[table[_codes(flat, on, off)]]] = 0
    return pad[1:-1, 1:-1].astype(bool)


@dataclass
class Branch:
    """A skeleton path between two nodes.

    Attributes
    ----------
    ends : list of int
        Node ids at the first and the last pixel of ``pixels``.
    pixels : (K, 2) float array
        Ordered pixel centres ``(x, y)`` from ``ends[0]`` to ``ends[1]``.
    radius : (K,) float array
        Distance from each pixel to the mask's edge (pixels); the local cable
        width is about ``2 radius - 1``.
    """

    ends: list[int]
    pixels: np.ndarray
    radius: np.ndarray

    @cached_property
    def length(self) -> float:
        """Polyline length, pixels."""
        d = np.diff(self.pixels, axis=0)
        return float(np.hypot(d[:, 0], d[:, 1]).sum())

    @cached_property
    def width(self) -> float:
        """Median cable width along the branch, pixels."""
        return float(max(1.0, 2.0 * np.median(self.radius) - 1.0))

    def oriented(self, side: int) -> tuple[np.ndarray, np.ndarray]:
        """``(pixels, radius)`` starting at end ``side`` (0: as stored, 1: reversed)."""
        return (self.pixels, self.radius) if side == 0 else (self.pixels[::-1], self.radius[::-1])


@dataclass
class SkeletonGraph:
    """Nodes and branches of a skeleton.

    Attributes
    ----------
    nodes : list of (2,) float arrays
        Node positions ``(x, y)``: a junction cluster's mean pixel, or a free end.
    junction : list of bool
        True for junction nodes, False for free ends.
    members : list of (M, 2) float arrays
        For each node, the junction positions merged into it (``(1, 2)`` for a free end).
    branches : list of Branch
    internal : list of Branch
        Short links absorbed into merged junctions (the middle of an X-shaped crossing).
    """

    nodes: list[np.ndarray]
    junction: list[bool]
    members: list[np.ndarray]
    branches: list[Branch]
    internal: list[Branch] = field(default_factory=list)

    def incident(self) -> list[list[tuple[int, int]]]:
        """For each node, the branch ends at it as ``(branch index, side)`` pairs."""
        out: list[list[tuple[int, int]]] = [[] for _ in self.nodes]
        for k, b in enumerate(self.branches):
            out[b.ends[0]].append((k, 0))
            out[b.ends[1]].append((k, 1))
        return out

    def add_node(self, position: np.ndarray, junction: bool) -> int:
        """Append a node; returns its id."""
        self.nodes.append(np.asarray(position, dtype=np.float64))
        self.junction.append(bool(junction))
        self.members.append(np.asarray(position, dtype=np.float64).reshape(1, 2))
        return len(self.nodes) - 1


def skeleton_graph(skeleton: np.ndarray, radius: np.ndarray) -> SkeletonGraph:
    """Cut a one-pixel skeleton into branches between junction clusters and free ends.

    Parameters
    ----------
    skeleton : (H, W) bool array
        Output of :func:`thin`.
    radius : (H, W) float array
        Distance of each mask pixel to the background (pixels).

    Returns
    -------
    SkeletonGraph
        Branches are simple paths; a skeleton cycle without junctions is cut at
        one pixel, both its ends on one free-end node.
    """
    h, w = skeleton.shape
    pad = np.zeros((h + 2, w + 2), dtype=bool)
    pad[1:-1, 1:-1] = skeleton
    flat = pad.ravel()
    idx = np.flatnonzero(flat)
    graph = SkeletonGraph([], [], [], [])
    if idx.size == 0:
        return graph
    n = idx.size
    off = np.array([dr * (w + 2) + dc for dr, dc in _RING], dtype=np.int64)
    nb = flat[idx[:, None] + off[None, :]]
    is_j = nb.sum(axis=1) >= 3
    fwd = np.array([2, 3, 4, 5])  # E, SE, S, SW: each edge once
    ii, kk = np.nonzero(nb[:, fwd])
    jj = np.searchsorted(idx, idx[ii] + off[fwd][kk])
    same = is_j[ii] == is_j[jj]
    adj = coo_matrix((np.ones(same.sum()), (ii[same], jj[same])), shape=(n, n)).tocsr()
    _, comp = connected_components(adj, directed=False)
    rows, cols = idx // (w + 2) - 1, idx % (w + 2) - 1
    xy = np.column_stack([cols, rows]).astype(np.float64)
    rad = radius[rows, cols].astype(np.float64)
    # junction clusters become the first nodes
    jcomp = np.unique(comp[is_j])
    node_of_comp = np.full(comp.max() + 1, -1, dtype=np.int64)
    node_of_comp[jcomp] = np.arange(jcomp.size)
    sums = np.zeros((jcomp.size, 2))
    np.add.at(sums, node_of_comp[comp[is_j]], xy[is_j])
    counts = np.bincount(node_of_comp[comp[is_j]], minlength=jcomp.size)
    for p in sums / np.maximum(counts, 1)[:, None]:
        graph.add_node(p, True)
    _add_branches(graph, xy, rad, comp, is_j, ii[~same], jj[~same], adj, node_of_comp)
    return graph


def _add_branches(
    graph: SkeletonGraph,
    xy: np.ndarray,
    rad: np.ndarray,
    comp: np.ndarray,
    is_j: np.ndarray,
    link_a: np.ndarray,
    link_b: np.ndarray,
    adj,
    node_of_comp: np.ndarray,
) -> None:
    """Order the pixels of each branch component and attach its ends to nodes."""
    path = ~is_j
    if not path.any():
        return
    sym = (adj + adj.T).tocsr()
    degree = np.asarray(sym.sum(axis=1)).ravel()
    pix = np.flatnonzero(path)
    pcomp = comp[pix]
    # one start per component: an end pixel (degree <= 1) where there is one
    key = np.where(degree[pix] <= 1, 0, 1)
    order = np.lexsort((pix, key, pcomp))
    first = np.r_[True, pcomp[order][1:] != pcomp[order][:-1]]
    starts = pix[order][first]
    cyclic = degree[starts] == 2
    if cyclic.any():  # cut each junction-free cycle next to its start
        sym = sym.tolil()
        for s in starts[cyclic]:
            t = sym.rows[s][0]
            sym[s, t] = 0
            sym[t, s] = 0
        sym = sym.tocsr()
    dist = dijkstra(sym, directed=False, indices=starts, min_only=True)
    ordered = pix[np.lexsort((dist[pix], pcomp))]
    bounds = np.flatnonzero(np.r_[True, comp[ordered][1:] != comp[ordered][:-1], True])
    # which junction cluster each path pixel touches (ends only have such links)
    a_path = np.where(is_j[link_a], link_b, link_a)
    a_junc = np.where(is_j[link_a], link_a, link_b)
    touch: dict[int, list[int]] = {}
    for p, q in zip(a_path.tolist(), a_junc.tolist(), strict=True):
        node = int(node_of_comp[comp[q]])
        if node not in touch.setdefault(p, []):
            touch[p].append(node)
    for k in range(len(bounds) - 1):
        seg = ordered[bounds[k] : bounds[k + 1]]
        head = touch.get(int(seg[0]), [])
        tail = touch.get(int(seg[-1]), [])
        if len(seg) == 1:
            ends = [*head, -1, -1][:2]
        else:
            ends = [head[0] if head else -1, tail[0] if tail else -1]
        if ends[0] >= 0 and ends[0] == ends[1] and len(seg) <= 2:
            continue  # a pixel or two inside one junction cluster
        cyc = bool(degree[seg[0]] == 2 and not head and not tail and len(seg) > 2)
        for side in (0, 1):
            if ends[side] < 0:
                if side == 1 and cyc:
                    ends[1] = ends[0]
                else:
                    ends[side] = graph.add_node(xy[seg[0] if side == 0 else seg[-1]], False)
        pts, r = xy[seg], rad[seg]
        if cyc:
            pts, r = np.vstack([pts, pts[:1]]), np.r_[r, r[:1]]
        graph.branches.append(Branch(ends, pts, r))


def end_width(graph: SkeletonGraph, node: int, incident: list[tuple[int, int]]) -> float:
    """Largest width of the branches at ``node``, pixels."""
    return max((graph.branches[k].width for k, _ in incident), default=1.0)


def prune_spurs(graph: SkeletonGraph, spur_widths: float, min_spur_px: float, rounds: int = 3):
    """Remove short dead ends at junctions (skeleton noise) and join what they split.

    A branch from a junction to a free end is a spur when its length plus the
    mask's depth at its tip is below ``spur_widths`` times the widest branch
    at the junction (and at least ``min_spur_px``). Junctions left with two
    branch ends are dissolved (the two branches joined), with one end they
    become free ends. Repeated ``rounds`` times (forks at a cut cable end).
    """
    for _ in range(rounds):
        inc = graph.incident()
        drop = set()
        for k, b in enumerate(graph.branches):
            free = [not graph.junction[e] for e in b.ends]
            if free[0] == free[1]:
                continue
            j = b.ends[1] if free[0] else b.ends[0]
            tip = b.radius[0] if free[0] else b.radius[-1]
            limit = max(min_spur_px, spur_widths * end_width(graph, j, inc[j]))
            if b.length + tip < limit and len(inc[j]) >= 3:
                drop.add(k)
        if not drop:
            break
        graph.branches = [b for k, b in enumerate(graph.branches) if k not in drop]
        dissolve_junctions(graph)


def dissolve_junctions(graph: SkeletonGraph) -> None:
    """Join the two branches at each junction of degree 2; a junction of degree 1 turns free."""
    changed = True
    while changed:
        changed = False
        inc = graph.incident()
        for j, ends in enumerate(inc):
            if not graph.junction[j] or len(ends) > 2:
                continue
            if len(ends) <= 1:
                graph.junction[j] = False
                continue
            (k1, s1), (k2, s2) = ends
            if k1 == k2:
                continue  # a loop through this junction alone: kept, paired later
            b1, b2 = graph.branches[k1], graph.branches[k2]
            p1, r1 = b1.oriented(1 - s1)  # ends at j
            p2, r2 = b2.oriented(s2)  # starts at j
            joined = Branch(
                [b1.ends[1 - s1], b2.ends[1 - s2]],
                np.vstack([p1, graph.nodes[j][None], p2]),
                np.r_[r1, 0.5 * (r1[-1] + r2[0]), r2],
            )
            graph.branches = [b for k, b in enumerate(graph.branches) if k not in (k1, k2)]
            graph.branches.append(joined)
            graph.junction[j] = False  # now isolated
            changed = True
            break


def merge_close_junctions(graph: SkeletonGraph, link_widths: float) -> None:
    """Merge junctions joined by a branch shorter than ``link_widths`` widths (an X's halves).

    Two cables crossing at an angle thin to two three-way junctions joined by
    a short link; merged, they form one node with the four branch ends to be
    paired. The link is kept in ``graph.internal``.
    """
    parent = list(range(len(graph.nodes)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    inc = graph.incident()
    kept = []
    for b in graph.branches:
        a, c = b.ends
        if a != c and graph.junction[a] and graph.junction[c]:
            wide = max(end_width(graph, a, inc[a]), end_width(graph, c, inc[c]))
            if b.length < link_widths * wide:
                parent[root(a)] = root(c)
                graph.internal.append(b)
                continue
        kept.append(b)
    roots = np.array([root(i) for i in range(len(graph.nodes))])
    for r in np.unique(roots):
        group = np.flatnonzero(roots == r)
        if len(group) > 1:
            pts = np.vstack([graph.members[g] for g in group])
            graph.nodes[r] = pts.mean(axis=0)
            graph.members[r] = pts
    for b in kept:
        b.ends = [int(roots[b.ends[0]]), int(roots[b.ends[1]])]
    graph.branches = kept
