"""Grasp proposals checked against what the target image shows (not in the MCor paper).

Algorithm 1 (:class:`~cablekit.grasp.GraspSampler`) proposes segments of the vote image
farthest from the previous grasps. Its outermost votes are where a segmentation is least
sure: the band of background the flow bleeds into, another cable the grasped one pushed or
that the segmentation grew onto, or where the cable lay before a later grasp moved it. In
simulation such proposals grasp another cable or nothing ("no cable at the proposed
grasp"). The checked sampler (``cablekit explore --sampler checked``, the default) looks at
every proposal in the current target image before the robot tries it:

1. **The target view** (:func:`~cablekit.explore.cable_view.target_view`, once per
   proposal step): the cable mask ``prior >= prior_min`` of the learned cable prior the
   segmentation already computed; its pixels of the explored cable's colours (a palette
   of the first grasp's drawn segment: the cable the person chose, stripes included; a
   segmentation may have leaked onto another cable, and a later grasp may have moved
   one); the per-cable instances of the mask (:func:`cablekit.detect.instances` with the
   image) and the *explored instances*: the one overlapping the current segmentation's
   (the latest grasp's) pixels of the explored colours most, and those the segmentation
   mostly covers (a cable's instances break at crossings and occlusions).
2. **The verdict** (:func:`~cablekit.explore.cable_view.off_cable_reason`): a proposal
   whose segment lies on the explored instances with the explored colours is kept.
   Otherwise it is off the cable for one of :data:`CHECK_REASONS`: ``"no cable"`` (less
   than ``cable_share`` of its pixels on the cable mask), ``"other colour"`` (less than
   ``colour_share`` of those of an explored colour) or ``"other instance"`` (its
   explored-colour pixels mostly on another instance).
3. **The move** (:meth:`ProposalChecker.moved_proposal`): an off-cable proposal goes to the
   nearest pixel of the explored instance with the explored colours within ``max_move``
   metres of its segment (at the segment's depth), not blacklisted and at least ``D_min``
   from every previous grasp; the new segment is that mask inside Algorithm 1's window
   around the pixel and must pass ``graspFromPixel``'s checks (size, eccentricity, a pose
   from depth, the axis angle, the centre's distance to previous grasps). Failing that
   the proposal is dropped, unless its only fault is another instance: then it is kept
   (``"kept: other instance"``; ``drop_other_instance`` drops it), since on validation the
   instances split and merged cables far more often than a cable of the explored colour
   was the wrong one.

Each proposal's outcome is one of :data:`CHECK_OUTCOMES` (``"kept"``, ``"kept: other
instance"``, ``"moved: <reason>"``, ``"dropped: <reason>"``); the exploration records it
and the report counts them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from cablekit.camera import Camera
from cablekit.explore.cable_view import (
    CHECK_REASONS,
    ProposalCheckConfig,
    TargetView,
    off_cable_reason,
)
from cablekit.explore.records import CableExploration
from cablekit.grasp import GraspProposal, GraspSamplerConfig, axis_angle_to_image_plane
from cablekit.grasp.pose import pose_from_points, segment_points
from cablekit.grasp.sampler import (
    candidate_points,
    nearest_grasp_distance,
    segment_eccentricity,
    window_bounds,
    window_component,
)

#: Every outcome of :meth:`ProposalChecker.check`.
CHECK_OUTCOMES = (
    "kept",
    "kept: other instance",
    *(f"moved: {r}" for r in CHECK_REASONS),
    *(f"dropped: {r}" for r in CHECK_REASONS),
)


def depth_scale(segment: np.ndarray, depth: np.ndarray, camera: Camera) -> float:
    """Pixels per metre at the segment's median valid depth (the image's when it has none)."""
    z = depth[np.asarray(segment, bool)]
    z = z[np.isfinite(z) & (z > 0)]
    if not z.size:
        z = depth[np.isfinite(depth) & (depth > 0)]
    return float(camera.focal_length / max(float(np.median(z)) if z.size else 1.0, 1e-6))


def nearest_candidates(
    segment: np.ndarray, allowed: np.ndarray, max_px: float
) -> tuple[np.ndarray, np.ndarray]:
    """Pixels of ``allowed`` within ``max_px`` of ``segment`` (both (H, W) bool), nearest
    first: ``(rows, cols)`` int arrays."""
    outside = (~np.asarray(segment, bool)).astype(np.uint8)
    dist = cv2.distanceTransform(outside, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    rows, cols = np.nonzero(allowed & (dist <= max_px))
    order = np.argsort(dist[rows, cols], kind="stable")
    return rows[order], cols[order]


@dataclass
class CheckResult:
    """A checked proposal: the proposal to try (None when dropped) and the outcome
    (one of :data:`CHECK_OUTCOMES`)."""

    proposal: GraspProposal | None
    outcome: str


@dataclass
class ProposalChecker:
    """Checks, moves or drops Algorithm 1's proposals of one proposal step.

    Parameters
    ----------
    view : TargetView
        The target image's explored cable (:func:`target_view`).
    depth : (H, W) float
        The target image's depth, metres (0 or NaN = missing).
    camera : Camera
    previous_grasps : (G, 3) float
        World points of the previous grasps, metres.
    sampler : GraspSamplerConfig
        Algorithm 1's thresholds, applied to moved segments too.
    config : ProposalCheckConfig
    rng : numpy.random.Generator
        Sub-samples a moved segment's pixels for its pose.
    blacklist : (H, W) bool, optional
        Pixels never to move to (segments found unreachable); the checker adds every
        segment it returns, kept or moved (the robot tries each once).
    """

    view: TargetView
    depth: np.ndarray
    camera: Camera
    previous_grasps: np.ndarray
    sampler: GraspSamplerConfig
    config: ProposalCheckConfig
    rng: np.random.Generator
    blacklist: np.ndarray | None = None
    _allowed: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        taken = np.zeros(self.depth.shape, bool) if self.blacklist is None else self.blacklist
        self._allowed = self.view.explored_mask & ~taken
        self.previous_grasps = np.asarray(self.previous_grasps, float).reshape(-1, 3)

    def check(self, proposal: GraspProposal) -> CheckResult:
        """Keep, move or drop one proposal (module docstring, steps 2 and 3)."""
        segment = proposal.full_mask(self.depth.shape)
        reason = off_cable_reason(segment, self.view, self.config)
        if reason is None:
            self._allowed &= ~segment  # tried by the robot: never a move's target
            return CheckResult(proposal, "kept")
        moved = self.moved_proposal(proposal, segment)
        if moved is None and reason == "other instance" and not self.config.drop_other_instance:
            self._allowed &= ~segment
            return CheckResult(proposal, "kept: other instance")
        if moved is None:
            return CheckResult(None, f"dropped: {reason}")
        self._allowed &= ~moved.full_mask(self.depth.shape)
        return CheckResult(moved, f"moved: {reason}")

    def moved_proposal(self, proposal: GraspProposal, segment: np.ndarray) -> GraspProposal | None:
        """The proposal moved onto the explored cable (module docstring, step 3), or None."""
        max_px = self.config.max_move * depth_scale(segment, self.depth, self.camera)
        rows, cols = nearest_candidates(segment, self._allowed, max_px)
        if rows.size and self.previous_grasps.shape[0]:
            points = candidate_points(rows, cols, self.depth, self.camera)
            far = nearest_grasp_distance(points, self.previous_grasps) >= self.sampler.min_distance
            rows, cols = rows[far], cols[far]
        tried = np.zeros(self.depth.shape, bool)
        tries = 0
        for r, c in zip(rows.tolist(), cols.tolist(), strict=True):
            if tried[r, c]:
                continue
            moved, piece = self.segment_at(r, c, proposal)
            if moved is not None:
                return moved
            tried |= piece
            tries += 1
            if tries >= self.config.move_tries:
                break
        return None

    def segment_at(
        self, row: int, col: int, proposal: GraspProposal
    ) -> tuple[GraspProposal | None, np.ndarray]:
        """``graspFromPixel`` on the explored cable at pixel ``(row, col)``: the proposal (None
        when a check fails) and the segment tried, (H, W) bool."""
        cfg = self.sampler
        shape = self.depth.shape
        top, bottom, left, right = window_bounds(row, col, cfg.window_px, shape)
        piece = np.zeros(shape, bool)
        piece[top:bottom, left:right] = window_component(
            self._allowed[top:bottom, left:right], row - top, col - left
        )
        seg_rows, seg_cols = np.nonzero(piece)
        if not cfg.min_area_px <= seg_rows.size <= cfg.max_area_px:
            return None, piece
        eccentricity = segment_eccentricity(seg_rows, seg_cols)
        if eccentricity < cfg.min_eccentricity:
            return None, piece
        uv = np.column_stack([seg_cols, seg_rows])
        points = segment_points(uv, self.depth, self.camera, self.rng, cfg.pose.max_points)
        pose = pose_from_points(points, cfg.pose)
        if pose is None:
            return None, piece
        angle = axis_angle_to_image_plane(pose.axis, self.camera)
        if angle > cfg.max_axis_angle_deg:
            return None, piece
        distance = float(nearest_grasp_distance(pose.center[None], self.previous_grasps)[0])
        if distance < cfg.min_distance:
            return None, piece
        r0, r1 = int(seg_rows.min()), int(seg_rows.max()) + 1
        c0, c1 = int(seg_cols.min()), int(seg_cols.max()) + 1
        moved = replace(
            proposal,
            pixel=(col, row),
            bbox=(c0, r0, c1 - c0, r1 - r0),
            mask=piece[r0:r1, c0:c1].copy(),
            pose=pose,
            distance=distance,
            eccentricity=eccentricity,
            axis_angle_deg=angle,
        )
        return moved, piece


def check_counts(records: list[CableExploration]) -> dict[str, int]:
    """How many proposals the checked sampler kept, moved and dropped over explored cables,
    by outcome (:data:`CHECK_OUTCOMES` order, outcomes that occurred); empty with the
    paper's sampler."""
    seen = [p.check for r in records for p in r.proposals if p.check]
    seen += [d["outcome"] for r in records for d in r.dropped]
    return {k: seen.count(k) for k in CHECK_OUTCOMES if k in seen}
