"""Find the interaction's actions in a gripper trajectory.

The MCor paper's robot moves the grasped cable back and forth periodically
along one direction, rests, then along a second direction (Sec. III, Fig. 2).
A recording without an action topic is labelled from its gripper positions:

1. a step moves when the gripper speed exceeds ``rest_speed``;
2. consecutive moving steps form a run; runs separated by a short pause
   (``max_pause`` seconds, e.g. the stop at a turning point) whose principal
   directions are parallel are merged;
3. a run is an action when it is a back-and-forth: mostly along one line
   (second singular value below ``max_off_axis`` of the first), with at least
   ``min_reversals`` reversals along that line, ending near where it began
   (net displacement below ``max_net`` of its extent). Approach and retreat
   motions are one-way and stay -1.

Frames are labelled from the rest frame before the first moving step to the
last frame of the run, ids 0, 1, ... in order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.errors import InputError

#: Fastest gripper speed (m/s) ``rest_speed`` may be: a robot arm moves at most a few
#: metres a second, so a rest threshold above it would call every motion a rest.
MAX_REST_SPEED = 10.0


@dataclass(frozen=True)
class ActionDetectionConfig:
    """Thresholds of :func:`detect_actions`.

    Parameters
    ----------
    rest_speed : float
        Gripper speed below which it rests, m/s.
    max_pause : float
        Longest pause inside one action (at a turning point), seconds.
    parallel_cos : float
        Runs are merged only when ``|cos|`` of their directions is at least this.
    max_off_axis : float
        Largest ratio of the second to the first singular value of an action's positions.
    min_reversals : int
        Fewest direction reversals along the action's axis.
    max_net : float
        Largest net displacement of an action as a fraction of its extent.
    """

    rest_speed: float = 0.01
    max_pause: float = 0.25
    parallel_cos: float = 0.9
    max_off_axis: float = 0.35
    min_reversals: int = 1
    max_net: float = 0.3

    def __post_init__(self) -> None:
        if not 0 < self.rest_speed <= MAX_REST_SPEED:
            raise InputError(
                f"--rest-speed: expected a gripper speed in (0, {MAX_REST_SPEED:g}] m/s, "
                f"got {self.rest_speed}"
            )
        if not 0 <= self.max_pause <= 3600 or self.min_reversals < 1:
            raise InputError(f"action detection: invalid thresholds {self}")
        for name in ("parallel_cos", "max_off_axis", "max_net"):
            if not 0 <= getattr(self, name) <= 1:
                value = getattr(self, name)
                raise InputError(f"action detection: {name}: expected 0..1, got {value}")


def moving_steps(positions: np.ndarray, times_s: np.ndarray, rest_speed: float) -> np.ndarray:
    """Whether the gripper moves between frame ``i - 1`` and ``i``, ``(N,)`` bool (False at 0)."""
    step = np.linalg.norm(np.diff(positions, axis=0), axis=1)
    dt = np.diff(times_s)
    speed = np.where(dt > 0, step / np.where(dt > 0, dt, 1.0), np.where(step > 0, np.inf, 0.0))
    return np.concatenate([[False], speed > rest_speed])


def runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` indices of the runs of True in ``flags``."""
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1, strict=True))


def principal_axis(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit first principal axis of ``(N, 3)`` points and their singular values."""
    centred = points - points.mean(axis=0)
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    return vt[0], s


def reversals(projection: np.ndarray, noise: float) -> int:
    """Sign changes of the motion along a line, ignoring steps below ``noise`` metres."""
    d = np.diff(projection)
    signs = np.sign(d[np.abs(d) > noise])
    return int(np.count_nonzero(signs[1:] != signs[:-1]))


def _merge_runs(
    spans: list[tuple[int, int]], positions: np.ndarray, times_s: np.ndarray, config
) -> list[tuple[int, int]]:
    merged: list[tuple[int, int]] = []
    for first, last in spans:
        if merged:
            a, b = merged[-1]
            pause = times_s[first - 1] - times_s[b]
            axis_a, _ = principal_axis(positions[a - 1 : b + 1])
            axis_b, _ = principal_axis(positions[first - 1 : last + 1])
            if pause <= config.max_pause and abs(axis_a @ axis_b) >= config.parallel_cos:
                merged[-1] = (a, last)
                continue
        merged.append((first, last))
    return merged


def is_back_and_forth(points: np.ndarray, config: ActionDetectionConfig) -> bool:
    """Whether positions ``(N, 3)`` are a periodic back-and-forth along one line (step 3)."""
    if len(points) < 3:
        return False
    axis, s = principal_axis(points)
    if s[0] <= 0 or (len(s) > 1 and s[1] > config.max_off_axis * s[0]):
        return False
    projection = points @ axis
    extent = projection.max() - projection.min()
    net = np.linalg.norm(points[-1] - points[0])
    return (
        reversals(projection, 0.01 * extent) >= config.min_reversals
        and net <= config.max_net * extent
    )


def detect_actions(
    positions: np.ndarray, times_s: np.ndarray, config: ActionDetectionConfig | None = None
) -> np.ndarray:
    """Action id per frame from the gripper trajectory (-1 = no action).

    Parameters
    ----------
    positions : (N, 3) float array
        Gripper positions, metres, robot base frame.
    times_s : (N,) float array
        Frame times, seconds, increasing.
    config : ActionDetectionConfig

    Returns
    -------
    (N,) int64 array of action ids 0, 1, ... in temporal order.
    """
    config = config or ActionDetectionConfig()
    positions = np.asarray(positions, dtype=np.float64)
    times_s = np.asarray(times_s, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 3 or len(times_s) != len(positions):
        raise InputError(
            f"gripper trajectory: expected (N, 3) positions and N times, got {positions.shape} "
            f"and {times_s.shape}"
        )
    actions = np.full(len(positions), -1, dtype=np.int64)
    if len(positions) < 3:
        return actions
    spans = runs(moving_steps(positions, times_s, config.rest_speed))
    action = 0
    for first, last in _merge_runs(spans, positions, times_s, config):
        if is_back_and_forth(positions[first - 1 : last + 1], config):
            actions[first - 1 : last + 1] = action
            action += 1
    return actions
