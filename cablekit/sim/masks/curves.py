"""Procedural cable centre lines (no physics) and their capsule chains.

A centre line is an ``(N, 3)`` float array of points in metres, world frame
(z up, the table top is ``z = 0``). Shapes: a cable lying on the table (a
smooth random walk of the heading), a cable hanging between two anchors
(catenary-like sag), a cable dangling from one anchor, and harness bundles
(several cables along one path). Crossings are lifted so a cable lies on the
ones below it.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial import cKDTree


def smooth_walk(
    rng: np.random.Generator, start: np.ndarray, length: float, step: float, curl: float
) -> np.ndarray:
    """A planar smooth random walk: ``(N, 2)`` points ``step`` apart, ``length`` long.

    The heading's rate of change is smoothed white noise of standard deviation
    ``curl`` radians per metre, so curl ~ 5 gives gentle arcs and ~ 40 loops.
    """
    n = max(int(np.ceil(length / step)), 2)
    rate = gaussian_filter1d(rng.standard_normal(n), sigma=max(n / 12.0, 1.0), mode="wrap")
    rate = rate / max(float(np.std(rate)), 1e-9) * curl + rng.normal(0.0, curl / 3)
    heading = rng.uniform(0, 2 * np.pi) + np.cumsum(rate * step)
    steps = np.stack([np.cos(heading), np.sin(heading)], axis=1) * step
    return (
        np.asarray(start, float)[None, :2]
        + np.concatenate([[[0.0, 0.0]], np.cumsum(steps, 0)])[:-1]
    )


def lying_cable(
    rng: np.random.Generator, center: np.ndarray, extent: float, radius: float, step: float
) -> np.ndarray:
    """A cable lying on the table near ``center``; ``extent`` scales its length (metres)."""
    start = np.asarray(center, float)[:2] + rng.uniform(-extent, extent, 2)
    length = rng.uniform(0.6, 2.5) * extent
    curl = float(np.exp(rng.uniform(np.log(2.0), np.log(40.0)))) / max(extent, 0.05) * 0.3
    xy = smooth_walk(rng, start, length, step, curl)
    xy -= xy.mean(0) - (np.asarray(center, float)[:2] + rng.uniform(-0.5, 0.5, 2) * extent)
    z = np.full(len(xy), radius)
    return np.column_stack([xy, z])


def hanging_cable(
    rng: np.random.Generator, center: np.ndarray, extent: float, radius: float, step: float
) -> np.ndarray:
    """A cable hanging between two anchors above the table (sag, sideways wobble)."""
    c = np.asarray(center, float)
    a = c + np.r_[rng.uniform(-1.2, 1.2, 2) * extent, rng.uniform(0.05, 1.0) * extent]
    b = c + np.r_[rng.uniform(-1.2, 1.2, 2) * extent, rng.uniform(0.05, 1.0) * extent]
    span = float(np.linalg.norm(b - a))
    n = max(int(np.ceil(span * 1.3 / step)), 2)
    t = np.linspace(0.0, 1.0, n)[:, None]
    sag = rng.uniform(0.05, 0.8) * span
    points = a + (b - a) * t
    points[:, 2] -= sag * 4.0 * (t[:, 0] * (1.0 - t[:, 0]))
    wobble = gaussian_filter1d(rng.standard_normal((n, 3)), sigma=max(n / 6, 1), axis=0)
    points += wobble / max(float(np.abs(wobble).max()), 1e-9) * rng.uniform(0, 0.15) * span
    points[:, 2] = np.maximum(points[:, 2], radius)
    return points


def dangling_cable(
    rng: np.random.Generator, center: np.ndarray, extent: float, radius: float, step: float
) -> np.ndarray:
    """A cable hanging from one anchor, its lower part lying on the table."""
    c = np.asarray(center, float)
    top = c + np.r_[rng.uniform(-1.0, 1.0, 2) * extent, rng.uniform(0.3, 1.5) * extent]
    n = max(int(np.ceil(top[2] / step)), 2)
    drop = np.linspace(top[2], radius, n)
    swing = gaussian_filter1d(rng.standard_normal((n, 2)), sigma=max(n / 5, 1), axis=0)
    swing = np.cumsum(swing, 0) * step * rng.uniform(0.2, 1.0)
    upper = np.column_stack([top[:2] + swing, drop])
    rest = lying_cable(rng, upper[-1], extent * 0.5, radius, step)
    rest += np.r_[upper[-1, :2] - rest[0, :2], 0.0]
    return np.concatenate([upper, rest[1:]])


def bundle(
    path: np.ndarray, rng: np.random.Generator, count: int, radius: float
) -> list[np.ndarray]:
    """``count`` cables of ``radius`` packed around ``path`` (a harness), slowly twisting."""
    tangent = np.gradient(path, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    up = np.where(np.abs(tangent[:, 2:3]) > 0.9, [[1.0, 0, 0]], [[0, 0, 1.0]])
    side = np.cross(tangent, up)
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-12)
    normal = np.cross(side, tangent)
    ring = radius * (1.0 + np.sqrt(count))
    twist = np.cumsum(np.linalg.norm(np.diff(path, axis=0, prepend=path[:1]), axis=1))
    twist *= rng.uniform(-10.0, 10.0)
    cables = []
    for k in range(count):
        phase = 2 * np.pi * k / count + twist
        r = ring * (0.5 if k % 2 else 1.0)
        offset = side * (r * np.cos(phase))[:, None] + normal * (r * np.sin(phase))[:, None]
        cable = path + offset
        cable[:, 2] = np.maximum(cable[:, 2], radius)
        cables.append(cable)
    return cables


def ring_arc(radius: float, arc: float, points: int) -> np.ndarray:
    """An arc of a circle of ``radius`` m in the ``z = 0`` plane around the origin, ``arc``
    radians long (``2 pi``: the closed ring), as ``(points, 3)`` evenly spaced points."""
    angle = np.linspace(0.0, arc, points)
    return np.column_stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(points)])


def lift_crossings(cables: list[np.ndarray], radii: list[float]) -> list[np.ndarray]:
    """Raise each cable where it crosses an earlier one, so it lies on top of it."""
    out: list[np.ndarray] = []
    for points, radius in zip(cables, radii, strict=True):
        points = points.copy()
        if out:
            below = np.concatenate(out)
            below_r = np.concatenate([np.full(len(p), r) for p, r in zip(out, radii, strict=False)])
            tree = cKDTree(below[:, :2])
            dist, idx = tree.query(points[:, :2])
            touching = dist < (below_r[idx] + radius)
            top = below[idx, 2] + below_r[idx] + radius
            lift = np.where(touching, np.maximum(top - points[:, 2], 0.0), 0.0)
            lift = np.maximum(lift, gaussian_filter1d(lift, 3.0) * 1.5)
            points[:, 2] += lift
        out.append(points)
    return out


def capsule_chain(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres, rotations and half-lengths of the capsules joining consecutive points.

    Returns
    -------
    centers : (N-1, 3) array
    rotations : (N-1, 3, 3) array, local z along the segment.
    half_lengths : (N-1,) array, metres.
    """
    a, b = points[:-1], points[1:]
    d = b - a
    length = np.linalg.norm(d, axis=1)
    z = d / np.maximum(length, 1e-12)[:, None]
    helper = np.where(np.abs(z[:, 0:1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    x = np.cross(helper, z)
    x /= np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)
    y = np.cross(z, x)
    rotations = np.stack([x, y, z], axis=2)
    return 0.5 * (a + b), rotations, 0.5 * length


def interval_sq_distances(
    points: np.ndarray, first: np.ndarray, last: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Squared distances (m^2) of the points strictly inside each interval from its chord.

    For every pair ``(first[k], last[k])`` the points ``first[k] + 1 .. last[k] - 1`` are
    measured against the segment ``points[first[k]] - points[last[k]]``. Returns the
    distances, the point index and the interval index of each measured point (grouped
    by interval, in order).
    """
    lengths = last - first - 1
    offsets = np.cumsum(lengths) - lengths
    interval = np.repeat(np.arange(len(first)), lengths)
    index = np.arange(int(lengths.sum())) - offsets[interval] + first[interval] + 1
    p = points[first][interval]
    d = (points[last] - points[first])[interval]
    inner = points[index] - p
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-24)
    t = np.minimum(np.maximum(np.einsum("ij,ij->i", inner, d) / dd, 0.0), 1.0)
    off = inner - t[:, None] * d
    return np.einsum("ij,ij->i", off, off), index, interval


def simplify_chain(
    points: np.ndarray, tolerance: np.ndarray, breaks: np.ndarray | None = None
) -> np.ndarray:
    """Indices of the points a simplified polyline keeps (Douglas-Peucker, per-point tolerance).

    Every dropped point lies within ``tolerance[i]`` metres of the kept segment
    that replaces it, so a capsule chain through the kept points draws the same
    silhouette to within the tolerance, with far fewer capsules. All intervals of
    one subdivision level are measured at once.

    Parameters
    ----------
    points : (N, 3) array, metres
    tolerance : (N,) array, metres
        Allowed deviation at each point (e.g. a fraction of the pixel size at its depth).
    breaks : (M,) int array, optional
        Indices always kept (e.g. where a striped cable changes colour).

    Returns
    -------
    (K,) int array, increasing; always holds ``0`` and ``N - 1``.
    """
    n = len(points)
    keep = np.zeros(n, bool)
    keep[[0, n - 1]] = True
    if breaks is not None and len(breaks):
        keep[np.asarray(breaks, int)] = True
    tol2 = np.square(tolerance)
    anchors = np.flatnonzero(keep)
    first, last = anchors[:-1], anchors[1:]
    while True:
        wide = last - first >= 2
        first, last = first[wide], last[wide]
        if not len(first):
            return np.flatnonzero(keep)
        dist2, index, interval = interval_sq_distances(points, first, last)
        excess = dist2 - tol2[index]
        order = np.lexsort((-excess, interval))  # per interval, the worst point first
        heads = order[np.searchsorted(interval[order], np.arange(len(first)))]
        split = excess[heads] > 0
        middle = index[heads][split]
        keep[middle] = True
        first = np.concatenate([first[split], middle])
        last = np.concatenate([middle, last[split]])
