"""Junction shapes that need more than pairing: shallow crossings, self-crossing loops, side by side.

Part of :mod:`cablekit.detect.cable_instances` (see its docstring for the design).
Two cables crossing at a shallow angle (or a cable crossing itself at the
neck of a loop) thin to two three-way junctions joined by a long link; they
are merged into one four-way node when the four other ends pair across the
link. Two cables touching along a stretch thin to one branch twice as wide;
it is split into one branch per cable.
"""

from __future__ import annotations

import numpy as np

from cablekit.detect.instances_crossings import (
    PairingWeights,
    Port,
    angle_between,
    describe_end,
    node_radius,
    pair_cost,
)
from cablekit.detect.instances_graph import SkeletonGraph, end_width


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
        if len(outer) != 4 or outer[0][0] == outer[1][0] or outer[2][0] == outer[3][0]:
            continue  # (one branch may join the two: the loop of a cable crossing itself)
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


def _side(t: np.ndarray, origin: np.ndarray, q: np.ndarray) -> float:
    """Sign of ``q`` relative to the directed line through ``origin`` along ``t``."""
    r = q - origin
    return float(np.sign(t[0] * r[1] - t[1] * r[0]))


def _tangents(px: np.ndarray, span: int) -> np.ndarray:
    """Unit tangents along an ordered polyline, by differences ``span`` points apart, ``(K, 2)``."""
    idx = np.arange(len(px))
    d = px[np.minimum(idx + span, len(px) - 1)] - px[np.maximum(idx - span, 0)]
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)


def split_side_by_side(
    graph: SkeletonGraph,
    trim_widths: float,
    reach_widths: float,
    min_reach_px: float,
    min_ratio: float,
    max_turn_deg: float,
) -> dict[Port, Port]:
    """Split branches where two cables lie side by side into one branch per cable.

    Two touching cables thin to one branch about twice as wide as either,
    between two three-way junctions (where they meet and part) or a junction
    and a shared end. A branch at least ``min_ratio`` times as wide as the two
    other branches at each of its junctions (and at most 1.25 times their sum),
    both turning by at most ``max_turn_deg`` into it from opposite sides, is
    replaced by two copies offset a quarter of its width to either side, each
    half as wide. Each copy is paired with the branch on its side.

    Returns
    -------
    dict
        The forced pairs ``port -> partner port`` (both directions).
    """
    forced: dict[Port, Port] = {}
    inc = graph.incident()
    for k in range(len(graph.branches)):
        b = graph.branches[k]
        if b.ends[0] == b.ends[1]:
            continue
        plan = _split_plan(
            graph, inc, k, trim_widths, reach_widths, min_reach_px, min_ratio, max_turn_deg
        )
        if plan is None:
            continue
        t = _tangents(b.pixels, max(2, int(b.width)))
        normal = np.column_stack([-t[:, 1], t[:, 0]])
        copies = []
        for sign in (1.0, -1.0):
            px = b.pixels + sign * 0.25 * b.width * normal
            ends = list(b.ends)
            for side in (0, 1):
                if not graph.junction[ends[side]]:
                    ends[side] = graph.add_node(px[0] if side == 0 else px[-1], False)
            copies.append(type(b)(ends, px, 0.5 * b.radius + 0.25))
        graph.branches[k] = copies[0]
        graph.branches.append(copies[1])
        index = {1.0: k, -1.0: len(graph.branches) - 1}
        for side, pairs in plan.items():
            for port, sign in pairs:
                forced[port] = (index[sign], side)
                forced[(index[sign], side)] = port
    return forced


def _split_plan(graph, inc, k, trim_widths, reach_widths, min_reach_px, min_ratio, max_turn_deg):
    """For :func:`split_side_by_side`: ``{side: [(other port, copy sign), ...]}`` or None."""
    b = graph.branches[k]
    plan = {}
    t = _tangents(b.pixels, max(2, int(b.width)))
    for side in (0, 1):
        node = b.ends[side]
        if not graph.junction[node]:
            continue
        others = [p for p in inc[node] if p[0] != k]
        if len(inc[node]) != 3 or len(others) != 2 or others[0][0] == others[1][0]:
            return None
        trim = node_radius(graph, node, inc[node], trim_widths)
        widths = [graph.branches[p[0]].width for p in others]
        if b.width < min_ratio * max(widths) or b.width > 1.25 * sum(widths):
            return None
        mine = describe_end(graph, (k, side), trim, reach_widths, min_reach_px, None)
        signs = []
        for p in others:
            d = describe_end(graph, p, trim, reach_widths, min_reach_px, None)
            if angle_between(-d.direction, mine.direction) > np.radians(max_turn_deg):
                return None
            origin = b.pixels[0] if side == 0 else b.pixels[-1]
            signs.append(_side(t[0] if side == 0 else t[-1], origin, d.anchor))
        if signs[0] * signs[1] >= 0:
            return None
        plan[side] = [(p, s) for p, s in zip(others, signs, strict=True)]
    return plan or None
