"""Multi-grasp analysis (Sec. V-B of the MCor paper): proposal categories and the cable spline.

* :func:`categorize_proposal` sorts a grasp proposal into the categories of
  Table VII (correct & reachable, correct & unreachable, wrong cable,
  background) against ground-truth instance labels.
* :func:`cable_spline` fits a smooth 2D B-spline through the segments with at
  least two votes, ordered along the cable (Fig. 6), and
  :func:`endpoints_match` says whether its ends match the cable's true
  endpoints within a tolerance (:func:`end_error`; the paper: 8 of 9 cables
  with >= 3 grasps).

Segmentation metrics at action thresholds live in ``cablekit.evaluate``.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse.csgraph import minimum_spanning_tree
from scipy.spatial.distance import cdist
from skimage.morphology import skeletonize

from cablekit.detect.spline import BSplineCurve, distinct_points, smoothing_spline
from cablekit.detect.walk import tree_diameter_path
from cablekit.errors import InputError


class ProposalCategory(enum.Enum):
    """Grasp proposal categories of Table VII (MCor paper)."""

    CORRECT_REACHABLE = "correct & reachable"
    CORRECT_UNREACHABLE = "correct & unreachable"
    WRONG_CABLE = "wrong, another cable"
    BACKGROUND = "wrong, background"


@dataclass(frozen=True)
class ProposalCounts:
    """Counts of grasp proposals per category (one column pair of Table VII)."""

    correct_reachable: int = 0
    correct_unreachable: int = 0
    wrong_cable: int = 0
    background: int = 0

    @property
    def total(self) -> int:
        return (
            self.correct_reachable + self.correct_unreachable + self.wrong_cable + self.background
        )

    def count(self, category: ProposalCategory) -> int:
        """Number of proposals in ``category``."""
        return int(getattr(self, category.name.lower()))

    def percent(self, category: ProposalCategory) -> float:
        """Share of ``category`` among all proposals, percent (0 when there are none)."""
        return 100.0 * self.count(category) / self.total if self.total else 0.0

    def __add__(self, other: ProposalCounts) -> ProposalCounts:
        return ProposalCounts(
            self.correct_reachable + other.correct_reachable,
            self.correct_unreachable + other.correct_unreachable,
            self.wrong_cable + other.wrong_cable,
            self.background + other.background,
        )


def instance_labels(masks: Sequence[np.ndarray]) -> np.ndarray:
    """Label image from ground-truth instance masks.

    Parameters
    ----------
    masks : sequence of (H, W) bool arrays
        One visible-part mask per cable; where masks overlap the later one wins.

    Returns
    -------
    (H, W) int32 array: 0 = background, ``i + 1`` = ``masks[i]``.
    """
    if len(masks) == 0:
        raise InputError("masks: expected at least one (H, W) instance mask")
    shape = np.asarray(masks[0]).shape
    labels = np.zeros(shape, np.int32)
    for i, m in enumerate(masks):
        m = np.asarray(m, dtype=bool)
        if m.shape != shape or m.ndim != 2:
            raise InputError(f"masks[{i}]: expected shape {shape}, got {m.shape}")
        labels[m] = i + 1
    return labels


def segment_label(segment: np.ndarray, labels: np.ndarray, min_cable_fraction: float = 0.3) -> int:
    """Cable instance a proposed segment lies on, 0 for background.

    The cable label covering most of the segment's pixels, provided cables
    cover at least ``min_cable_fraction`` of them (a predicted segment is often
    wider than the thin ground-truth cable); otherwise 0.

    Parameters
    ----------
    segment : (H, W) bool array
    labels : (H, W) int array, 0 = background (see :func:`instance_labels`)
    min_cable_fraction : float
    """
    segment = np.asarray(segment, dtype=bool)
    if segment.shape != labels.shape:
        raise InputError(f"segment: expected shape {labels.shape}, got {segment.shape}")
    on = labels[segment]
    cable = on[on > 0]
    if on.size == 0 or cable.size < min_cable_fraction * on.size:
        return 0
    values, counts = np.unique(cable, return_counts=True)
    return int(values[np.argmax(counts)])


def categorize_proposal(
    segment: np.ndarray,
    reachable: bool,
    labels: np.ndarray,
    target_label: int,
    min_cable_fraction: float = 0.3,
) -> ProposalCategory:
    """Table VII category of one grasp proposal.

    Parameters
    ----------
    segment : (H, W) bool array
        The proposal's segment (``GraspProposal.full_mask``).
    reachable : bool
        Whether the robot (motion planner) could reach it.
    labels : (H, W) int array
        Ground-truth instance labels of the target image, 0 = background.
    target_label : int
        Label of the explored cable.
    min_cable_fraction : float
        See :func:`segment_label`.
    """
    lab = segment_label(segment, labels, min_cable_fraction)
    if lab == 0:
        return ProposalCategory.BACKGROUND
    if lab != target_label:
        return ProposalCategory.WRONG_CABLE
    return ProposalCategory.CORRECT_REACHABLE if reachable else ProposalCategory.CORRECT_UNREACHABLE


def count_categories(categories: Iterable[ProposalCategory]) -> ProposalCounts:
    """Tally proposal categories into a :class:`ProposalCounts` (Table VII)."""
    n = dict.fromkeys(ProposalCategory, 0)
    for c in categories:
        n[ProposalCategory(c)] += 1
    return ProposalCounts(
        n[ProposalCategory.CORRECT_REACHABLE],
        n[ProposalCategory.CORRECT_UNREACHABLE],
        n[ProposalCategory.WRONG_CABLE],
        n[ProposalCategory.BACKGROUND],
    )


# --- the cable spline (Fig. 6) -------------------------------------------------------------


@dataclass(frozen=True)
class CableSplineConfig:
    """Settings of :func:`cable_spline`.

    Parameters
    ----------
    min_votes : int
        Pixels with at least this many votes form the cable (Fig. 6: 2).
    min_component_px : int
        Connected components smaller than this are dropped first (specks).
    max_path_points : int
        The skeleton is thinned to about this many points before ordering.
    smoothing_px : float
        RMS distance of the spline from the ordered points, pixels
        (``splprep``'s ``s = m * smoothing_px**2``).
    n_samples : int
        Points sampled along the fitted spline.
    degree : int
        B-spline degree.
    """

    min_votes: int = 2
    min_component_px: int = 30
    max_path_points: int = 600
    smoothing_px: float = 2.0
    n_samples: int = 200
    degree: int = 3


@dataclass(frozen=True)
class CableSpline:
    """A 2D B-spline along a cable in the image.

    Attributes
    ----------
    curve : BSplineCurve
        The spline, parameter in [0, 1] (chord length of ``path``).
    samples : (n_samples, 2) float array
        ``(u, v)`` points along the spline, from one end to the other.
    path : (M, 2) float array
        The ordered centre-line points ``(u, v)`` the spline was fitted to.
    """

    curve: BSplineCurve
    samples: np.ndarray
    path: np.ndarray

    @property
    def endpoints(self) -> np.ndarray:
        """The two ends ``(u, v)``, (2, 2)."""
        return self.samples[[0, -1]]

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """``(u, v)`` at parameters ``t`` in [0, 1], (N, 2)."""
        return self.curve(np.asarray(t, dtype=np.float64))


def thin_points(points: np.ndarray, max_points: int) -> np.ndarray:
    """Keep one point per grid cell so that about ``max_points`` remain, (M, 2)."""
    if len(points) <= max_points:
        return points
    step = int(np.ceil(len(points) / max_points))
    _, first = np.unique(points // step, axis=0, return_index=True)
    return points[np.sort(first)]


def drop_small_components(mask: np.ndarray, min_area_px: int) -> np.ndarray:
    """The mask without its 8-connected components smaller than ``min_area_px``, (H, W) bool."""
    _, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    keep = stats[:, cv2.CC_STAT_AREA] >= min_area_px
    keep[0] = False
    return keep[labels]


def principal_path(points: np.ndarray) -> np.ndarray:
    """Order points along the longest path of their Euclidean minimum spanning tree.

    Gaps between segments are bridged by the shortest tree edges; side branches
    are dropped. The path is the tree's diameter (two Dijkstra passes).

    Parameters
    ----------
    points : (N, 2) float array

    Returns
    -------
    (M, 2) float array, M <= N, from one end of the cable to the other.
    """
    if len(points) < 3:
        return points.copy()
    dist = cdist(points, points)
    # duplicate points would be dropped by the sparse MST: nudge zero distances
    dist[dist == 0] = 1e-9
    np.fill_diagonal(dist, 0.0)
    tree = minimum_spanning_tree(dist)
    return points[tree_diameter_path(tree + tree.T)]


def ordered_centerline(mask: np.ndarray, config: CableSplineConfig | None = None) -> np.ndarray:
    """Skeleton points of a cable mask ordered along its principal path, ``(u, v)``, (M, 2).

    Parameters
    ----------
    mask : (H, W) bool array
    config : CableSplineConfig, optional (uses ``min_component_px`` and ``max_path_points``)

    Returns
    -------
    (M, 2) float array; empty when nothing is left after removing specks.
    """
    config = config or CableSplineConfig()
    mask = np.asarray(mask, dtype=bool)
    if mask.ndim != 2:
        raise InputError(f"mask: expected an (H, W) array, got shape {mask.shape}")
    if config.min_component_px > 1:
        mask = drop_small_components(mask, config.min_component_px)
    rows, cols = np.nonzero(skeletonize(mask))
    pts = np.column_stack([cols, rows]).astype(np.float64)
    return principal_path(thin_points(pts, config.max_path_points))


def fit_spline_2d(
    points: np.ndarray, smoothing_px: float = 2.0, n_samples: int = 200, degree: int = 3
) -> CableSpline | None:
    """Smoothing B-spline through ordered 2D points (:func:`~cablekit.detect.spline.smoothing_spline`).

    Parameters
    ----------
    points : (M, 2) float array, ordered ``(u, v)``.
    smoothing_px : float
        RMS residual allowed, pixels.
    n_samples : int
    degree : int

    Returns
    -------
    CableSpline, or None with fewer than 2 distinct points.
    """
    pts = distinct_points(np.asarray(points, dtype=np.float64).reshape(-1, 2))
    if len(pts) < 2:
        return None
    curve = smoothing_spline(pts, smoothing_px, degree)
    return CableSpline(curve=curve, samples=curve.sample(n_samples), path=pts)


def cable_spline(votes: np.ndarray, config: CableSplineConfig | None = None) -> CableSpline | None:
    """2D B-spline through the segments with >= ``min_votes`` votes (Fig. 6, MCor paper).

    Parameters
    ----------
    votes : (H, W) int array
        Multi-grasp vote image (each action of each grasp adds a unit vote).
    config : CableSplineConfig, optional

    Returns
    -------
    CableSpline ordered along the cable, or None when no segment has enough votes.
    """
    config = config or CableSplineConfig()
    votes = np.asarray(votes)
    if votes.ndim != 2:
        raise InputError(f"votes: expected an (H, W) array, got shape {votes.shape}")
    path = ordered_centerline(votes >= config.min_votes, config)
    return fit_spline_2d(path, config.smoothing_px, config.n_samples, config.degree)


def mask_endpoints(mask: np.ndarray, config: CableSplineConfig | None = None) -> np.ndarray | None:
    """Ends ``(u, v)`` of a cable mask's principal path, (2, 2); None for an empty mask.

    Gives the true endpoints from a ground-truth mask when the 3D centre line is
    not known (real data).
    """
    path = ordered_centerline(mask, config)
    return path[[0, -1]] if len(path) >= 2 else None


def end_error(ends: np.ndarray, true_ends: np.ndarray) -> float:
    """Larger distance of the two ends from the true ends, best of both pairings, pixels.

    Parameters
    ----------
    ends, true_ends : (2, 2) float arrays of ``(u, v)``, in either order.
    """
    e = np.asarray(ends, dtype=np.float64).reshape(2, 2)
    t = np.asarray(true_ends, dtype=np.float64).reshape(2, 2)
    return float(
        min(np.linalg.norm(e - t, axis=1).max(), np.linalg.norm(e - t[::-1], axis=1).max())
    )


def endpoints_match(ends: np.ndarray, true_ends: np.ndarray, tolerance_px: float) -> bool:
    """Whether both ends of a spline lie within ``tolerance_px`` of the true endpoints.

    Parameters
    ----------
    ends, true_ends : (2, 2) float arrays of ``(u, v)``, in either order.
    tolerance_px : float
    """
    return bool(end_error(ends, true_ends) <= tolerance_px)
