"""Crossings: pair the branch ends at each junction, join ends across gaps, chain cables.

Part of :mod:`cablekit.detect.instances` (see its docstring for the design).
Every branch end at a node gets an :class:`EndDescriptor`: where the branch
leaves the junction's distorted middle (its *anchor*), its direction, width,
curvature and colour there. At each junction the ends are paired by an exact
minimum-cost matching over all partial pairings (a cable may end at the
junction); free ends facing each other across a small gap are paired too.
Following pairs from branch to branch gives each cable's chain of branches.
"""

from __future__ import annotations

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
        Cost per pixel of width times the curvature mismatch (radians per pixel).
    unpaired : float
        Cost of leaving an end unpaired (the cable ends at the junction).
    max_turn_deg : float
        Ends turning more than this are never paired.
    """

    width: float = 1.0
    colour: float = 0.02
    curvature: float = 0.5
    unpaired: float = 1.0
    max_turn_deg: float = 75.0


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
    spread = float(np.linalg.norm(graph.members[node] - graph.nodes[node], axis=1).max())
    return spread + trim_widths * end_width(graph, node, incident)


def describe_end(
    graph: SkeletonGraph,
    port: Port,
    trim: float,
    reach_widths: float,
    min_reach_px: float,
    lab: np.ndarray | None,
) -> EndDescriptor:
    """The :class:`EndDescriptor` of ``port`` for a node of radius ``trim``."""
    k, side = port
    branch = graph.branches[k]
    px, rad = branch.oriented(side)
    node = graph.nodes[branch.ends[side]]
    outside = np.flatnonzero(np.linalg.norm(px - node, axis=1) > trim)
    a = int(outside[0]) if outside.size else len(px) - 1
    reach = max(min_reach_px, reach_widths * branch.width)
    step = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(px[a:], axis=0), axis=1))])
    b = a + int(np.searchsorted(step, reach))
    b = min(b, len(px) - 1)
    lo = a
    if b - a < 2:  # too short beyond the junction: use all of the branch
        lo, b = 0, len(px) - 1
    seg = px[lo : b + 1]
    d = seg[-1] - seg[0]
    norm = float(np.linalg.norm(d))
    d = d / norm if norm > 1e-9 else np.array([1.0, 0.0])
    m = len(seg) // 2
    d1, d2 = seg[m] - seg[0], seg[-1] - seg[m]
    n1, n2 = np.linalg.norm(d1), np.linalg.norm(d2)
    curv = 0.0
    if n1 > 1e-9 and n2 > 1e-9:
        turn = np.arctan2(d1[0] * d2[1] - d1[1] * d2[0], d1 @ d2)
        curv = float(turn / max(0.5 * (n1 + n2), 1.0))
    width = float(max(1.0, 2.0 * np.median(rad[lo : b + 1]) - 1.0))
    colour = None
    if lab is not None:
        ij = np.round(seg).astype(int)
        colour = lab[ij[:, 1], ij[:, 0]].mean(axis=0)
    return EndDescriptor(px[a].copy(), a, d, width, curv, colour)


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    """Angle between two unit vectors, radians."""
    return float(np.arccos(np.clip(u @ v, -1.0, 1.0)))


def pair_cost(e: EndDescriptor, f: EndDescriptor, weights: PairingWeights) -> float:
    """Cost of one cable passing from end ``e`` through the node into end ``f`` (inf: never).

    Direction continuity (the turn from ``-d_e`` to ``d_f``, and the chord
    between the anchors against both, so offset parallel ends pay), curvature
    continuity, matching width and, with an image, matching colour.
    """
    turn = _angle(-e.direction, f.direction)
    if turn > np.radians(weights.max_turn_deg):
        return np.inf
    chord = f.anchor - e.anchor
    length = float(np.linalg.norm(chord))
    geo = turn
    if length > 0.5 * max(e.width, f.width):
        c = chord / length
        geo = max(turn, 2.0 * max(_angle(-e.direction, c), _angle(f.direction, c)))
    cost = geo + weights.width * abs(e.width - f.width) / max(e.width, f.width)
    cost += weights.curvature * abs(e.curvature + f.curvature) * max(e.width, f.width)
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
    graph: SkeletonGraph, descriptors: dict[Port, EndDescriptor], weights: PairingWeights
) -> dict[Port, tuple[Port, int]]:
    """Pair the branch ends at every junction.

    Returns
    -------
    dict
        ``port -> (partner port, node)``, both directions.
    """
    partner: dict[Port, tuple[Port, int]] = {}
    for node, ends in enumerate(graph.incident()):
        if not graph.junction[node] or len(ends) < 2:
            continue
        n = len(ends)
        costs = np.full((n, n), np.inf)
        for i in range(n):
            for j in range(i + 1, n):
                c = pair_cost(descriptors[ends[i]], descriptors[ends[j]], weights)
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
            # seen from the gap, a free end's branch runs away from it: flip both
            c = pair_cost(_flipped(e2), _flipped(f2), weights)
            if np.isfinite(c) and c < 2.0 * weights.unpaired:
                cand.append((c, p, q))
    for _, p, q in sorted(cand):
        if p not in partner and q not in partner:
            partner[p] = (q, -1)
            partner[q] = (p, -1)


def _flipped(e: EndDescriptor) -> EndDescriptor:
    return EndDescriptor(e.anchor, e.index, -e.direction, e.width, -e.curvature, e.colour)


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


def merge_shallow_crossings(
    graph: SkeletonGraph,
    max_link_widths: float,
    trim_widths: float,
    reach_widths: float,
    min_reach_px: float,
    max_cost: float,
    weights: PairingWeights,
) -> None:
    """Merge two three-way junctions joined by a longer link where they form an X.

    Cables crossing at a shallow angle overlap over several widths: their
    skeleton has two three-way junctions far apart. A link up to
    ``max_link_widths`` widths long is absorbed when, seen from the merged
    node, the four outer ends pair across the link (each pair one end of
    either junction) at a cost below ``max_cost`` each.
    """
    inc = graph.incident()
    order = sorted(range(len(graph.branches)), key=lambda k: graph.branches[k].length)
    absorbed: set[int] = set()
    touched: set[int] = set()
    for k in order:
        b = graph.branches[k]
        a, c = b.ends
        if a == c or not (graph.junction[a] and graph.junction[c]) or {a, c} & touched:
            continue
        if len(inc[a]) != 3 or len(inc[c]) != 3:
            continue
        wide = max(end_width(graph, a, inc[a]), end_width(graph, c, inc[c]))
        if b.length > max_link_widths * wide:
            continue
        outer = [p for p in inc[a] if p[0] != k] + [p for p in inc[c] if p[0] != k]
        if len(outer) != 4 or len({p[0] for p in outer}) != 4:
            continue
        centre = 0.5 * (graph.nodes[a] + graph.nodes[c])
        trim = 0.5 * float(np.linalg.norm(graph.nodes[a] - graph.nodes[c])) + trim_widths * wide
        saved = graph.nodes[a], graph.nodes[c]
        graph.nodes[a] = graph.nodes[c] = centre
        desc = [describe_end(graph, p, trim, reach_widths, min_reach_px, None) for p in outer]
        graph.nodes[a], graph.nodes[c] = saved
        cost = {(i, j): pair_cost(desc[i], desc[j], weights) for i in (0, 1) for j in (2, 3)}
        best = min(cost[0, 2] + cost[1, 3], cost[0, 3] + cost[1, 2])
        worst = min(max(cost[0, 2], cost[1, 3]), max(cost[0, 3], cost[1, 2]))
        if np.isfinite(best) and worst < max_cost:
            absorbed.add(k)
            touched |= {a, c}
    if not absorbed:
        return
    for k in absorbed:
        a, c = graph.branches[k].ends
        pts = np.vstack([graph.members[a], graph.members[c]])
        graph.members[a] = pts
        graph.nodes[a] = pts.mean(axis=0)
        graph.internal.append(graph.branches[k])
        for b in graph.branches:
            b.ends = [a if e == c else e for e in b.ends]
        graph.junction[c] = False
        graph.members[c] = graph.nodes[c].reshape(1, 2)
    graph.branches = [b for k, b in enumerate(graph.branches) if k not in absorbed]
