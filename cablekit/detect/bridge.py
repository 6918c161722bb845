"""Join the pieces of a cable mask split by a crossing cable (or any short occlusion).

A cable crossed by another one (lying above it) shows in the mask as two or
more components whose cut ends face each other across a gap about as wide as
the crossing cable. Each component's 2D centre line gives its ends and their
outward directions; two ends of different components are joined when the gap
is at most ``max_gap_widths`` cable widths, each end points at the other
(at most ``max_offset_widths`` to the side) and the direction runs on across the gap (the two
directions within ``max_turn_deg`` of each other). The gap is bridged by a
cubic Hermite curve between the ends with their directions, painted with the
cable's width; the bridges are returned too, so that later steps can treat
the bridged pixels as unknown rather than as seen.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from cablekit.detect.spline import BSplineCurve


@dataclass(frozen=True)
class BridgeConfig:
    """Settings of :func:`chain_components`.

    Attributes
    ----------
    enabled : bool
        Bridge gaps at all (False: the largest component alone, as before).
    max_gap_widths : float
        Longest gap bridged, in cable widths, between the ends one width in from
        each cut (:func:`curve_ends`): 6 bridges up to 4 widths of hidden cable.
    max_offset_widths : float
        Largest sideways offset of one end from the other's direction line, in cable widths.
    max_turn_deg : float
        Largest angle between the two ends' directions across the gap.
    min_length_widths : float
        Components with fewer pixels than this many squared cable widths are ignored.
    max_components : int
        Only the largest this many components are considered: each costs a 2D
        model of its own, so a mask of hundreds of stripes or specks would
        otherwise take minutes per view (a real cable's mask is cut into a few).
    """

    enabled: bool = True
    max_gap_widths: float = 6.0
    max_offset_widths: float = 1.0
    max_turn_deg: float = 70.0
    min_length_widths: float = 2.0
    max_components: int = 16


@dataclass(frozen=True)
class Bridge:
    """A bridged gap between the ends of two mask components.

    Attributes
    ----------
    components : (2,) int tuple
        Indices of the joined components.
    polyline : (K, 2) float array
        Centre line across the gap, pixels ``(u, v)``, about 0.5 px apart, end to end.
    """

    components: tuple[int, int]
    polyline: np.ndarray


def curve_ends(curve: BSplineCurve, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Both ends of a 2D curve, one cable width in, and their outward unit directions, ``(2, 2)``.

    The last width, where a slanted cut (a crossing cable) pulls the centre
    line sideways and its tracked tip into the cut's acute corner, is left
    out: the end is the point one width before the curve's end and its
    direction the chord from three widths to one width before it.
    """
    n = 400
    pts = curve.sample(n)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    total = s[-1]
    at_s = [
        min(width, 0.25 * total),
        min(3 * width, 0.5 * total),
        max(total - width, 0.75 * total),
        max(total - 3 * width, 0.5 * total),
    ]
    at = np.column_stack([np.interp(at_s, s, pts[:, k]) for k in range(2)])
    ends = at[[0, 2]]
    dirs = np.stack([at[0] - at[1], at[2] - at[3]])
    dirs /= np.maximum(np.linalg.norm(dirs, axis=1, keepdims=True), 1e-12)
    return ends, dirs


def end_pair_cost(
    pa: np.ndarray, da: np.ndarray, pb: np.ndarray, db: np.ndarray, width: float, cfg: BridgeConfig
) -> float:
    """Cost of joining end ``a`` (point, outward direction) to end ``b``; inf when they do not face.

    The ends face each other when each lies ahead of the other (not more than
    half a width behind), at most ``max_offset_widths`` (plus what the turn
    across the gap accounts for) to the side of the other's direction line, within ``max_gap_widths``, and the directions turn
    by at most ``max_turn_deg``. The cost is the gap and the offsets in cable
    widths plus the turn (radians).
    """
    gap = pb - pa
    dist = float(np.linalg.norm(gap))
    if dist > cfg.max_gap_widths * width:
        return np.inf
    turn = float(np.arccos(np.clip(-(da @ db), -1.0, 1.0)))
    if turn > np.deg2rad(cfg.max_turn_deg):
        return np.inf
    ahead_a, ahead_b = float(da @ gap), float(-(db @ gap))
    side_a = abs(float(da[0] * gap[1] - da[1] * gap[0]))
    side_b = abs(float(db[0] * gap[1] - db[1] * gap[0]))
    if min(ahead_a, ahead_b) < -0.5 * width:
        return np.inf
    # a bend across the gap moves the far end sideways by about dist * sin(turn / 2)
    if max(side_a, side_b) > cfg.max_offset_widths * width + dist * np.sin(0.5 * turn):
        return np.inf
    return (dist + side_a + side_b) / width + turn


def hermite_bridge(
    pa: np.ndarray, da: np.ndarray, pb: np.ndarray, db: np.ndarray, spacing: float = 0.5
) -> np.ndarray:
    """Cubic Hermite curve from ``pa`` leaving along ``da`` to ``pb`` arriving along ``-db``, (K, 2).

    The tangent lengths are the gap's length, which keeps the curve close to
    a circular arc for the small turns of a crossing.
    """
    dist = float(np.linalg.norm(pb - pa))
    n = max(2, int(np.ceil(dist / spacing)) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    h00, h10 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t
    h01, h11 = -2 * t**3 + 3 * t**2, t**3 - t**2
    return h00 * pa + h10 * dist * da + h01 * pb + h11 * dist * (-db)


def chain_components(
    ends: list[tuple[np.ndarray, np.ndarray]],
    sizes: np.ndarray,
    width: float,
    config: BridgeConfig | None = None,
) -> tuple[list[int], list[Bridge]]:
    """Join facing ends of components into chains; the chain with the most pixels.

    Pairs of ends are joined greedily, cheapest first (:func:`end_pair_cost`),
    each end at most once and never closing a cycle.

    Parameters
    ----------
    ends : list of ((2, 2), (2, 2)) float arrays
        Per component, its curve's end points and outward directions (:func:`curve_ends`).
    sizes : (n,) array
        Pixels of each component.
    width : float
        Cable width, pixels.
    config : BridgeConfig, optional

    Returns
    -------
    members : list of int
        The components of the chain kept.
    bridges : list of Bridge
        The gaps bridged inside it.
    """
    cfg = config or BridgeConfig()
    n = len(ends)
    pairs = []
    for a in range(n):
        for b in range(a + 1, n):
            for ea in range(2):
                for eb in range(2):
                    pa, da = ends[a][0][ea], ends[a][1][ea]
                    pb, db = ends[b][0][eb], ends[b][1][eb]
                    cost = end_pair_cost(pa, da, pb, db, width, cfg)
                    if np.isfinite(cost):
                        pairs.append((cost, a, ea, b, eb))
    group = list(range(n))

    def root(i: int) -> int:
        while group[i] != i:
            i = group[i]
        return i

    used: set[tuple[int, int]] = set()
    chosen: list[tuple[int, int, int, int]] = []
    for _, a, ea, b, eb in sorted(pairs):
        if (a, ea) in used or (b, eb) in used or root(a) == root(b):
            continue
        used |= {(a, ea), (b, eb)}
        group[root(b)] = root(a)
        chosen.append((a, ea, b, eb))
    roots = np.array([root(i) for i in range(n)])
    totals = np.bincount(roots, weights=np.asarray(sizes, dtype=np.float64), minlength=n)
    best = int(np.argmax(totals))
    members = [i for i in range(n) if roots[i] == best]
    bridges = [
        Bridge(
            (a, b),
            hermite_bridge(ends[a][0][ea], ends[a][1][ea], ends[b][0][eb], ends[b][1][eb]),
        )
        for a, ea, b, eb in chosen
        if roots[a] == best
    ]
    return members, bridges


def paint_bridges(shape: tuple[int, int], bridges: list[Bridge], width: float) -> np.ndarray:
    """Pixels within half the cable width of any bridge's centre line, ``(H, W)`` bool."""
    out = np.zeros(shape, dtype=bool)
    if not bridges:
        return out
    pts = np.vstack([b.polyline for b in bridges])
    lo = np.maximum(np.floor(pts.min(axis=0) - width).astype(int), 0)
    hi = np.minimum(np.ceil(pts.max(axis=0) + width).astype(int) + 1, [shape[1], shape[0]])
    if (hi <= lo).any():
        return out
    seed = np.ones((hi[1] - lo[1], hi[0] - lo[0]), dtype=bool)
    cells = np.round(pts - lo).astype(int)
    ok = (cells >= 0).all(axis=1) & (cells[:, 0] < seed.shape[1]) & (cells[:, 1] < seed.shape[0])
    seed[cells[ok, 1], cells[ok, 0]] = False
    near = ndimage.distance_transform_edt(seed) <= 0.5 * width
    out[lo[1] : hi[1], lo[0] : hi[0]] = near
    return out
