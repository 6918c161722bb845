"""Crossings: pair the branch ends at each junction, join ends across gaps, chain cables.

Part of :mod:`cablekit.detect.cable_instances` (see its docstring for the design).
Every branch end at a node gets an :class:`EndDescriptor`: where the branch
leaves the junction's distorted middle (its *anchor*), its direction, width,
curvature and colour there. At each junction the ends are paired by an exact
minimum-cost matching over all partial pairings (a cable may end at the
junction); free ends facing each other across a small gap are paired too.
Following pairs from branch to branch gives each cable's chain of branches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cablekit.detect.instances_graph import SkeletonGraph, end_width

#: A branch end: ``(branch index, side)``, side 0 = the branch's first pixel.
Port = tuple[int, int]


@dataclass(frozen=True)
class PairingWeights:
    """Costs of :func:`pair_cost`, in radians of turning.

    Attributes
    ----------
    width : float
        Cost of a relative width difference of 1 (``|w_i - w_j| / max``).
    colour : float
        Cost per CIELAB unit (Delta E 76) between the two ends' mean colours.
    curvature : float
        Cost per radian of heading that the curvature mismatch (radians per pixel)
        accumulates over half the chord between the anchors.
    unpaired : float
        Cost of leaving an end unpaired (the cable ends at the junction).
    max_turn_deg : float
        Ends turning more than this are never paired.
    closed_loop : float
        Extra cost of pairing a branch's two ends with each other where other
        ends meet too (the cable would be a closed ring, rarer than a loop it
        passes through).
    side_tolerance : float
        Sideways offset between the anchors (in widths) that costs nothing: a
        cut end's skeleton may end off the cable's axis.
    max_bend : float
        Largest turn (radians) an end's curvature may add on the way to the chord's middle.
    """

    width: float = 1.0
    colour: float = 0.02
    curvature: float = 0.5
    unpaired: float = 1.0
    max_turn_deg: float = 75.0
    max_bend: float = 0.6
    side_tolerance: float = 0.35
    closed_loop: float = 0.6


@dataclass
class EndDescriptor:
    """A branch end as seen from its node.

    Attributes
    ----------
    anchor : (2,) float array
        First pixel ``(x, y)`` outside the node's distorted middle (a free end: its last pixel).
    index : int
        Its index in the branch's pixels, counted from this end.
    direction : (2,) unit float array
        From the node into the branch.
    width : float
        Cable width near the end, pixels.
    curvature : float
        Signed turning rate going into the branch, radians per pixel.
    colour : (3,) float array or None
        Mean CIELAB colour along the end (None without an image).
    """

    anchor: np.ndarray
    index: int
    direction: np.ndarray
    width: float
    curvature: float
    colour: np.ndarray | None


def node_radius(graph: SkeletonGraph, node: int, incident: list[Port], trim_widths: float) -> float:
    """Radius of a junction's distorted middle around its position, pixels (0 for a free end)."""
    if not graph.junction[node]:
        return 0.0
    rel = graph.members[node] - graph.nodes[node]
    spread = float(np.hypot(rel[:, 0], rel[:, 1]).max())
    return spread + trim_widths * end_width(graph, node, incident)


def describe_end(
    graph: SkeletonGraph,
    port: Port,
    trim: float,
    reach_widths: float,
    min_reach_px: float,
    rgb: np.ndarray | None,
) -> EndDescriptor:
    """The :class:`EndDescriptor` of ``port`` for a node of radius ``trim``.

    At a free end the first half width is left out of the fit (a thinned cut
    end hooks to a corner) and the anchor is the end projected onto the
    fitted axis. ``rgb`` gives the colour as a mean RGB (converted later).
    """
    k, side = port
    branch = graph.branches[k]
    px, rad = branch.oriented(side)
    free = not graph.junction[branch.ends[side]]
    node = graph.nodes[branch.ends[side]]
    outside = np.flatnonzero(np.hypot(px[:, 0] - node[0], px[:, 1] - node[1]) > trim)
    a = int(outside[0]) if outside.size else len(px) - 1
    gaps = np.diff(px, axis=0)
    step = np.concatenate([[0.0], np.cumsum(np.hypot(gaps[:, 0], gaps[:, 1]))])
    lo = int(np.searchsorted(step, step[a] + (0.5 * branch.width if free else 0.0)))
    lo = min(lo, len(px) - 1)
    reach = max(min_reach_px, reach_widths * branch.width)
    b = min(int(np.searchsorted(step, step[lo] + reach)), len(px) - 1)
    if b - lo < 4:  # too short beyond the junction: use all of the branch
        lo, b = 0, len(px) - 1
    seg = px[lo : b + 1]
    d, curv = _heading_and_curvature(seg)
    width = float(max(1.0, 2.0 * np.median(rad[lo : b + 1]) - 1.0))
    anchor = px[a].copy()
    if free and len(seg) >= 3:
        centre = seg.mean(axis=0)
        anchor = centre + ((anchor - centre) @ d) * d
    colour = None
    if rgb is not None:
        h, w = rgb.shape[:2]
        ij = np.clip(np.round(seg).astype(int), 0, [w - 1, h - 1])
        colour = rgb[ij[:, 1], ij[:, 0]].astype(np.float64).mean(axis=0)
    return EndDescriptor(anchor, a, d, width, curv, colour)


def _heading_and_curvature(seg: np.ndarray) -> tuple[np.ndarray, float]:
    """Unit direction at ``seg[0]`` and signed curvature (rad/px) of a quadratic through ``seg``.

    In the frame of the chord ``seg[0] -> seg[-1]`` (``x`` along it, ``y`` to
    its left in image axes), ``y = a + b x + c x^2`` is fitted by least squares;
    the direction is ``(1, b)`` and the curvature ``2 c / (1 + b^2)^1.5``.
    """
    chord = seg[-1] - seg[0]
    norm = math.hypot(chord[0], chord[1])
    if norm < 1e-9:
        return np.array([1.0, 0.0]), 0.0
    u = chord / norm
    v = np.array([-u[1], u[0]])
    rel = seg - seg[0]
    x, y = rel @ u, rel @ v
    if len(seg) < 5:
        return u, 0.0
    scale = max(float(np.abs(x).max()), 1e-9)
    t = x / scale  # conditioned: the normal equations of y = a + b' t + c' t^2
    p = [float(len(t)), *(float((t**k).sum()) for k in range(1, 5))]
    gram = np.array([[p[0], p[1], p[2]], [p[1], p[2], p[3]], [p[2], p[3], p[4]]])
    rhs = np.array([y.sum(), (t * y).sum(), (t * t * y).sum()])
    try:
        _, b, c = np.linalg.solve(gram, rhs)
    except np.linalg.LinAlgError:
        return u, 0.0
    b, c = float(b) / scale, float(c) / scale**2
    d = u + b * v
    return d / math.hypot(d[0], d[1]), 2.0 * c / (1.0 + b * b) ** 1.5


def _wrap(angle: float) -> float:
    """Angle in ``(-pi, pi]``."""
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def angle_between(u: np.ndarray, v: np.ndarray) -> float:
    """Angle between two unit vectors, radians."""
    return float(np.arccos(np.clip(u @ v, -1.0, 1.0)))


def pair_cost(e: EndDescriptor, f: EndDescriptor, weights: PairingWeights) -> float:
    """Cost of one cable passing from end ``e`` through the node into end ``f`` (inf: never).

    Each end's heading is carried with its own curvature (at most
    ``weights.max_bend`` radians) to the middle of the chord between the
    anchors: the two predicted headings must agree (direction and curvature
    continuity: a tangential touch curves back, a crossing goes on) and match
    the chord's direction (so offset parallel ends pay; the chord is seen
    from the middle heading, ``side_tolerance`` widths of sideways offset
    free, and a chord running backwards costs a right angle). Then matching width
    and, with an image, matching colour.
    """
    chord = f.anchor - e.anchor
    length = math.hypot(chord[0], chord[1])
    bend_e = float(np.clip(e.curvature * length / 2, -weights.max_bend, weights.max_bend))
    bend_f = float(np.clip(f.curvature * length / 2, -weights.max_bend, weights.max_bend))
    head_e = np.arctan2(e.direction[1], e.direction[0]) + np.pi - bend_e
    head_f = np.arctan2(f.direction[1], f.direction[0]) - bend_f
    turn = abs(_wrap(head_f - head_e))
    if turn > np.radians(weights.max_turn_deg):
        return np.inf
    geo = turn
    if length > 0.5 * max(e.width, f.width):
        mid = head_e + 0.5 * _wrap(head_f - head_e)
        along = chord[0] * np.cos(mid) + chord[1] * np.sin(mid)
        side = abs(chord[1] * np.cos(mid) - chord[0] * np.sin(mid))
        side = max(0.0, side - weights.side_tolerance * max(e.width, f.width))
        geo = max(turn, 2.0 * float(np.arctan2(side, max(along, 0.0))))
    cost = geo + weights.width * abs(e.width - f.width) / max(e.width, f.width)
    # the heading a curvature jump at the node would cost over half the chord
    reach = max(0.5 * length, e.width, f.width)
    cost += weights.curvature * min(abs(e.curvature + f.curvature) * reach, 2 * weights.max_bend)
    if e.colour is not None and f.colour is not None:
        cost += weights.colour * float(np.linalg.norm(e.colour - f.colour))
    return cost


def best_matching(costs: np.ndarray, unpaired: float) -> list[tuple[int, int]]:
    """Minimum-cost partial matching of ``n`` items, each unpaired at cost ``unpaired``.

    Exact dynamic programme over subsets for ``n <= 14``, greedy beyond.

    Parameters
    ----------
    costs : (n, n) float array
        Symmetric pair costs (inf: not allowed).
    """
    n = len(costs)
    if n > 14:
        return _greedy_matching(costs, unpaired)
    memo: dict[int, tuple[float, tuple[tuple[int, int], ...]]] = {0: (0.0, ())}

    def solve(mask: int) -> tuple[float, tuple[tuple[int, int], ...]]:
        if mask in memo:
            return memo[mask]
        i = (mask & -mask).bit_length() - 1
        rest = mask & ~(1 << i)
        c, pairs = solve(rest)
        best = (c + unpaired, pairs)
        j_mask = rest
        while j_mask:
            j = (j_mask & -j_mask).bit_length() - 1
            j_mask &= j_mask - 1
            if np.isfinite(costs[i, j]):
                c, pairs = solve(rest & ~(1 << j))
                if c + costs[i, j] < best[0]:
                    best = (c + costs[i, j], ((i, j), *pairs))
        memo[mask] = best
        return best

    return list(solve((1 << n) - 1)[1])


def _greedy_matching(costs: np.ndarray, unpaired: float) -> list[tuple[int, int]]:
    iu, ju = np.triu_indices(len(costs), 1)
    order = np.argsort(costs[iu, ju])
    used, out = set(), []
    for t in order:
        i, j = int(iu[t]), int(ju[t])
        if costs[i, j] < 2 * unpaired and i not in used and j not in used:
            out.append((i, j))
            used |= {i, j}
    return out


def pair_junctions(
    graph: SkeletonGraph,
    descriptors: dict[Port, EndDescriptor],
    weights: PairingWeights,
    forced: dict[Port, Port] | None = None,
) -> dict[Port, tuple[Port, int]]:
    """Pair the branch ends at every junction (``forced`` pairs first, as given).

    Returns
    -------
    dict
        ``port -> (partner port, node)``, both directions.
    """
    partner: dict[Port, tuple[Port, int]] = {}
    for node, ends in enumerate(graph.incident()):
        if not graph.junction[node] or len(ends) < 2:
            continue
        for p in ends:
            if forced and p in forced:
                partner[p] = (forced[p], node)
        ends = [p for p in ends if p not in partner]
        if len(ends) < 2:
            continue
        n = len(ends)
        costs = np.full((n, n), np.inf)
        for i in range(n):
            for j in range(i + 1, n):
                c = pair_cost(descriptors[ends[i]], descriptors[ends[j]], weights)
                if ends[i][0] == ends[j][0]:  # closing a loop on itself: a ring, rare
                    c += weights.closed_loop
                costs[i, j] = costs[j, i] = c
        if n == 2 and not np.isfinite(costs[0, 1]):
            costs[0, 1] = costs[1, 0] = 0.0  # a bend left by pruning: always go on
        for i, j in best_matching(costs, weights.unpaired):
            partner[ends[i]] = (ends[j], node)
            partner[ends[j]] = (ends[i], node)
    return partner


def join_gaps(
    graph: SkeletonGraph,
    tips: dict[Port, tuple[np.ndarray, bool]],
    descriptors: dict[Port, EndDescriptor],
    weights: PairingWeights,
    max_gap_px: float,
    max_gap_widths: float,
    partner: dict[Port, tuple[Port, int]],
) -> None:
    """Pair free ends that face each other across a gap (a cut cable), greedily by cost.

    ``tips`` maps each free end to its tip ``(x, y)`` and whether it leaves the
    image (such ends are never joined). A pair is a candidate when the tips are
    at most ``max(max_gap_px, max_gap_widths * width)`` apart and
    :func:`pair_cost` (with the tips as anchors) is finite.
    """
    ports = [p for p, (_, leaves) in tips.items() if not leaves]
    cand = []
    for i, p in enumerate(ports):
        for q in ports[i + 1 :]:
            if p[0] == q[0]:
                continue
            e, f = descriptors[p], descriptors[q]
            gap = float(np.linalg.norm(tips[p][0] - tips[q][0]))
            if gap > max(max_gap_px, max_gap_widths * max(e.width, f.width)):
                continue
            e2 = EndDescriptor(tips[p][0], 0, e.direction, e.width, e.curvature, e.colour)
            f2 = EndDescriptor(tips[q][0], 0, f.direction, f.width, f.curvature, f.colour)
            c = pair_cost(e2, f2, weights)  # the gap is the node; each branch leaves it
            if np.isfinite(c) and c < 2.0 * weights.unpaired:
                cand.append((c, p, q))
    for _, p, q in sorted(cand):
        if p not in partner and q not in partner:
            partner[p] = (q, -1)
            partner[q] = (p, -1)


def chain_cables(
    n_branches: int, partner: dict[Port, tuple[Port, int]]
) -> list[tuple[list[Port], bool]]:
    """Chains of branches, each a cable: ``([(branch, entry side), ...], closed)``.

    A chain starts at an unpaired end and follows pairs until an unpaired end;
    branches left over lie on closed loops (every end paired).
    """
    used = np.zeros(n_branches, dtype=bool)
    chains = []

    def walk(port: Port) -> tuple[list[Port], bool]:
        seq: list[Port] = []
        while not used[port[0]]:
            used[port[0]] = True
            seq.append(port)
            nxt = partner.get((port[0], 1 - port[1]))
            if nxt is None:
                return seq, False
            port = nxt[0]
        return seq, port == seq[0]

    starts = [(k, s) for k in range(n_branches) for s in (0, 1) if (k, s) not in partner]
    for port in starts:
        if not used[port[0]]:
            chains.append(walk(port))
    for k in range(n_branches):
        if not used[k]:
            chains.append(walk((k, 0)))
    return chains
