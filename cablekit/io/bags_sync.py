"""Time alignment of bag streams: nearest-partner matching, pose interpolation, TF chains.

Pure functions over arrays of integer nanosecond stamps; no file access.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from cablekit.errors import InputError


def match_nearest(master_ns: np.ndarray, other_ns: np.ndarray, tolerance_ns: int) -> np.ndarray:
    """Approximate time synchronisation: the partner of every master stamp, or -1.

    Each master stamp gets the nearest other stamp within ``tolerance_ns``; an
    other message is used at most once (the closer master keeps it, the other
    master has no partner), as ``message_filters.ApproximateTime`` pairs.

    Parameters
    ----------
    master_ns : (N,) int64 array
        Stamps of the master stream (the colour images), nanoseconds.
    other_ns : (M,) int64 array
        Stamps of the stream to pair with it.
    tolerance_ns : int
        Largest accepted ``|t_master - t_other|``.

    Returns
    -------
    (N,) int64 array of indices into ``other_ns``, -1 where none is within tolerance.
    """
    master = np.asarray(master_ns, dtype=np.int64)
    other = np.asarray(other_ns, dtype=np.int64)
    out = np.full(len(master), -1, dtype=np.int64)
    if len(other) == 0 or len(master) == 0:
        return out
    order = np.argsort(other, kind="stable")
    sorted_other = other[order]
    right = np.clip(np.searchsorted(sorted_other, master), 0, len(other) - 1)
    left = np.clip(right - 1, 0, len(other) - 1)
    pick = np.where(
        np.abs(sorted_other[left] - master) <= np.abs(sorted_other[right] - master), left, right
    )
    gap = np.abs(sorted_other[pick] - master)
    candidate = np.where(gap <= tolerance_ns, order[pick], -1)
    best: dict[int, int] = {}
    for i in np.argsort(gap, kind="stable"):
        j = int(candidate[i])
        if j >= 0 and j not in best:
            best[j] = int(i)
            out[i] = j
    return out


def step_values(stamps_ns: np.ndarray, values: np.ndarray, query_ns: np.ndarray, before: int):
    """The value of the latest message at or before each query time (``before`` when none)."""
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    order = np.argsort(stamps, kind="stable")
    idx = np.searchsorted(stamps[order], np.asarray(query_ns, dtype=np.int64), side="right") - 1
    vals = np.asarray(values)[order]
    return np.where(idx >= 0, vals[np.clip(idx, 0, None)] if len(vals) else before, before)


def slerp(q0: np.ndarray, q1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions ``(N, 4)`` with weights ``(N,)``."""
    dot = np.sum(q0 * q1, axis=1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    dot = np.clip(np.abs(dot), -1.0, 1.0)
    theta = np.arccos(dot)
    small = theta < 1e-9
    sin = np.where(small, 1.0, np.sin(theta))
    a = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / sin)
    b = np.where(small, w, np.sin(w * theta) / sin)
    q = a[:, None] * q0 + b[:, None] * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@dataclass
class PoseTrack:
    """Timed rigid transforms ``parent_T_child`` of one TF edge or pose topic.

    ``static`` tracks (``/tf_static``) hold one value valid at every time.
    """

    stamps_ns: list[int] = field(default_factory=list)
    translations: list[np.ndarray] = field(default_factory=list)
    quaternions: list[np.ndarray] = field(default_factory=list)  # x, y, z, w
    static: bool = False

    def add(self, t_ns: int, translation: np.ndarray, quaternion: np.ndarray) -> None:
        self.stamps_ns.append(int(t_ns))
        self.translations.append(np.asarray(translation, dtype=np.float64))
        q = np.asarray(quaternion, dtype=np.float64)
        norm = np.linalg.norm(q)
        if not np.isfinite(norm) or norm < 1e-9:
            raise InputError(f"pose quaternion {q.tolist()} is not a rotation")
        self.quaternions.append(q / norm)

    def at(self, query_ns: np.ndarray, tolerance_ns: int) -> np.ndarray:
        """Interpolated ``(N, 4, 4)`` transforms at the query times; NaN out of range.

        Translation is linear and rotation spherical between the two nearest
        samples; a query up to ``tolerance_ns`` outside the samples takes the
        end value.
        """
        query = np.asarray(query_ns, dtype=np.int64)
        out = np.full((len(query), 4, 4), np.nan)
        if not self.stamps_ns:
            return out
        order = np.argsort(np.asarray(self.stamps_ns, dtype=np.int64), kind="stable")
        t = np.asarray(self.stamps_ns, dtype=np.int64)[order]
        p = np.asarray(self.translations)[order]
        q = np.asarray(self.quaternions)[order]
        if self.static:
            idx = np.full(len(query), len(t) - 1)
            inside = np.ones(len(query), bool)
            j0 = j1 = idx
            w = np.zeros(len(query))
        else:
            inside = (query >= t[0] - tolerance_ns) & (query <= t[-1] + tolerance_ns)
            j1 = np.clip(np.searchsorted(t, query, side="left"), 0, len(t) - 1)
            j0 = np.clip(j1 - 1, 0, len(t) - 1)
            exact = t[j1] == query
            j0 = np.where(exact | (query < t[0]), j1, j0)
            span = (t[j1] - t[j0]).astype(np.float64)
            w = np.where(span > 0, (query - t[j0]) / np.where(span > 0, span, 1.0), 0.0)
            w = np.clip(w, 0.0, 1.0)
        trans = p[j0] + w[:, None] * (p[j1] - p[j0])
        quat = slerp(q[j0], q[j1], w)
        T = np.zeros((len(query), 4, 4))
        T[:, :3, :3] = Rotation.from_quat(quat).as_matrix()
        T[:, :3, 3] = trans
        T[:, 3, 3] = 1.0
        out[inside] = T[inside]
        return out


def invert_transforms(T: np.ndarray) -> np.ndarray:
    """Inverse of ``(N, 4, 4)`` rigid transforms."""
    R = T[:, :3, :3]
    out = np.zeros_like(T)
    out[:, :3, :3] = np.transpose(R, (0, 2, 1))
    out[:, :3, 3] = -np.einsum("nji,nj->ni", R, T[:, :3, 3])
    out[:, 3, 3] = 1.0
    return out


class TfTree:
    """The TF graph of a bag: one :class:`PoseTrack` per ``(parent, child)`` edge."""

    def __init__(self) -> None:
        self.edges: dict[tuple[str, str], PoseTrack] = {}

    def add(
        self,
        parent: str,
        child: str,
        t_ns: int,
        translation: np.ndarray,
        quaternion: np.ndarray,
        static: bool,
    ) -> None:
        key = (parent.lstrip("/"), child.lstrip("/"))
        track = self.edges.setdefault(key, PoseTrack(static=static))
        track.static = track.static or static
        track.add(t_ns, translation, quaternion)

    def frames(self) -> list[str]:
        return sorted({f for edge in self.edges for f in edge})

    def chain(self, source: str, target: str) -> list[tuple[tuple[str, str], bool]]:
        """The edges from ``source`` to ``target`` (breadth first), each with ``inverted``.

        Raises
        ------
        InputError
            When a frame is unknown or the two are not connected.
        """
        source, target = source.lstrip("/"), target.lstrip("/")
        for name in (source, target):
            if name not in self.frames():
                known = ", ".join(self.frames()) or "none"
                raise InputError(f"TF frame {name!r} is not in the bag (frames: {known})")
        previous: dict[str, tuple[str, tuple[str, str], bool] | None] = {source: None}
        queue = deque([source])
        while queue:
            frame = queue.popleft()
            for parent, child in self.edges:
                for here, there, inverted in ((parent, child, False), (child, parent, True)):
                    if here == frame and there not in previous:
                        previous[there] = (frame, (parent, child), inverted)
                        queue.append(there)
        if target not in previous:
            raise InputError(f"TF frames {source!r} and {target!r} are not connected")
        steps = []
        frame = target
        while previous[frame] is not None:
            before, edge, inverted = previous[frame]  # type: ignore[misc]
            steps.append((edge, inverted))
            frame = before
        return steps[::-1]

    def lookup(self, source: str, target: str, query_ns: np.ndarray, tolerance_ns: int):
        """``source_T_target`` at the query times, ``(N, 4, 4)``; NaN where an edge is missing."""
        T = np.broadcast_to(np.eye(4), (len(query_ns), 4, 4)).copy()
        for edge, inverted in self.chain(source, target):
            step = self.edges[edge].at(query_ns, tolerance_ns)
            T = T @ (invert_transforms(step) if inverted else step)
        return T
