"""Grasp sampling over a vote image (Algorithm 1, Sec. III-C of the MCor paper).

Proposals go from the highest vote level down; within a level, from the
pixels farthest (in metres, by depth back-projection) from every previous
grasp, none nearer than ``D_min``. ``graspFromPixel`` takes the connected
component of the level mask inside a window around the pixel and accepts it
when it is large enough, not too large, elongated, has a 3D pose and an axis
not too steep to the image plane. An accepted segment is blacklisted: no
later proposal of the same sampler contains any of its pixels.

Differences from the paper's pseudo-code, all documented in
:class:`GraspSamplerConfig`: the blacklist is removed from the mask at once
(so proposals never overlap), the pose centre must also lie ``D_min`` from
previous grasps, and pixels right next to a rejected pixel are not retried
at the same level (``retry_spacing_px``; 0 gives the literal loop).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import cv2
import numpy as np

from cablekit.camera import Camera, as_points
from cablekit.errors import InputError
from cablekit.grasp.pose import (
    SegmentPose,
    SegmentPoseConfig,
    axis_angle_to_image_plane,
    pose_from_points,
    segment_points,
)


@dataclass(frozen=True)
class GraspSamplerConfig:
    """Thresholds of Algorithm 1 (MCor paper, Sec. III-C and Table II).

    Parameters
    ----------
    min_distance : float
        ``D_min``, metres (Table II: 0.1): no proposal nearer to a previous grasp.
    window_px : int
        Side of the square window around the pixel in which the connected
        component is taken (~40 px).
    min_area_px, max_area_px : int
        Accepted segment area in pixels (the paper gives no values: ~100 px and
        a bound below the window's 1600 px).
    min_eccentricity : float
        ``sqrt(lambda_max / lambda_min)`` of the segment's pixel covariance.
    max_axis_angle_deg : float
        Largest angle between the 3D axis and the image plane (45 degrees).
    min_vote_level : int
        The last vote level tried (Algorithm 1 goes down to 1).
    retry_spacing_px : int
        After a rejected pixel, the segment's pixels within this Chebyshev
        distance are not tried again at the same level (their windows differ
        by a few pixels only). 0 tries every pixel, as Algorithm 1 does.
    check_center_distance : bool
        Also reject a segment whose pose centre is nearer than ``min_distance``
        to a previous grasp (the robot grasps at the centre, not at the pixel).
    pose : SegmentPoseConfig
        Pose estimation settings (max ~500 points, min ~30 depth points, 0.04 m).
    """

    min_distance: float = 0.1
    window_px: int = 40
    min_area_px: int = 100
    max_area_px: int = 1200
    min_eccentricity: float = 2.0
    max_axis_angle_deg: float = 45.0
    min_vote_level: int = 1
    retry_spacing_px: int = 2
    check_center_distance: bool = True
    pose: SegmentPoseConfig = field(default_factory=SegmentPoseConfig)


@dataclass(frozen=True)
class GraspProposal:
    """A proposed grasp: the pixel it came from, its segment and 3D pose.

    Attributes
    ----------
    pixel : (int, int)
        ``(u, v)`` = (column, row) of the sampled pixel.
    bbox : (int, int, int, int)
        ``(x, y, w, h)`` of the segment's bounding box in the image.
    mask : (h, w) bool array
        The segment inside ``bbox``.
    pose : SegmentPose
        3D centre and axis (world frame of the camera).
    vote_level : int
        The vote level ``nu`` whose mask (votes >= nu) gave the segment.
    distance : float
        Metres from the pixel's 3D point to the nearest previous grasp (inf if none).
    eccentricity : float
    axis_angle_deg : float
        Angle of the axis to the image plane, degrees.
    """

    pixel: tuple[int, int]
    bbox: tuple[int, int, int, int]
    mask: np.ndarray
    pose: SegmentPose
    vote_level: int
    distance: float
    eccentricity: float
    axis_angle_deg: float

    @property
    def area(self) -> int:
        """Segment area in pixels."""
        return int(np.count_nonzero(self.mask))

    def full_mask(self, shape: tuple[int, int]) -> np.ndarray:
        """The segment as an ``(H, W)`` bool mask of the image of ``shape``."""
        out = np.zeros(shape, dtype=bool)
        x, y, w, h = self.bbox
        out[y : y + h, x : x + w] = self.mask
        return out


@dataclass
class SamplerStats:
    """Why pixels were rejected so far (counts of ``graspFromPixel`` calls)."""

    tried: int = 0
    accepted: int = 0
    too_small: int = 0
    too_large: int = 0
    not_elongated: int = 0
    no_pose: int = 0
    too_steep: int = 0
    too_close: int = 0


def segment_eccentricity(rows: np.ndarray, cols: np.ndarray) -> float:
    """Eccentricity ``sqrt(lambda_max / lambda_min)`` of a pixel set's covariance.

    Parameters
    ----------
    rows, cols : (N,) int arrays
        Pixel indices of the segment.

    Returns
    -------
    float; ``inf`` for a straight one-pixel line, 1 for a disc or square.
    """
    if rows.size < 2:
        return 0.0
    pts = np.column_stack([cols, rows]).astype(np.float64)
    cov = np.cov(pts, rowvar=False)
    lam = np.linalg.eigvalsh(cov)
    if lam[1] <= 0:
        return 0.0
    if lam[0] <= 1e-12 * lam[1]:
        return float("inf")
    return float(np.sqrt(lam[1] / lam[0]))


def nearest_grasp_distance(points: np.ndarray, previous_grasps: np.ndarray) -> np.ndarray:
    """Distance of each point to its nearest previous grasp, metres, (N,).

    ``inf`` everywhere when there is no previous grasp. Vectorised over points
    and grasps (``pixelsByGraspDistance`` of Algorithm 1).
    """
    if previous_grasps.shape[0] == 0:
        return np.full(points.shape[0], np.inf)
    d2 = np.full(points.shape[0], np.inf)
    for g in previous_grasps:
        np.minimum(d2, ((points - g) ** 2).sum(axis=1), out=d2)
    return np.sqrt(d2)


def candidate_points(
    rows: np.ndarray, cols: np.ndarray, depth: np.ndarray, camera: Camera
) -> np.ndarray:
    """3D points of candidate pixels; missing depth falls back to the median valid depth.

    Parameters
    ----------
    rows, cols : (N,) int arrays
    depth : (H, W) float array, metres (0 or NaN = missing)
    camera : Camera

    Returns
    -------
    (N, 3) float array; rows of NaN when no candidate pixel has depth.
    """
    z = depth[rows, cols].astype(np.float64)
    valid = np.isfinite(z) & (z > 0)
    if not np.any(valid):
        return np.full((rows.size, 3), np.nan)
    z = np.where(valid, z, np.median(z[valid]))
    return camera.backproject(np.column_stack([cols, rows]).astype(np.float64), z)


def pixels_by_grasp_distance(
    points: np.ndarray, previous_grasps: np.ndarray, min_distance: float
) -> tuple[np.ndarray, np.ndarray]:
    """Order candidates farthest-first from previous grasps, dropping those nearer than D_min.

    ``pixelsByGraspDistance`` of Algorithm 1. Candidates without a 3D point
    (NaN) are kept last when there are no previous grasps, dropped otherwise.

    Parameters
    ----------
    points : (N, 3) float array, metres.
    previous_grasps : (G, 3) float array, metres.
    min_distance : float, metres.

    Returns
    -------
    order : (M,) int array of candidate indices, farthest first (stable).
    distance : (M,) float array, the matching distances.
    """
    d = nearest_grasp_distance(points, previous_grasps)
    if previous_grasps.shape[0] == 0:
        order = np.arange(points.shape[0])
        return order, d
    keep = np.nonzero(np.isfinite(d) & (d >= min_distance))[0]
    order = keep[np.argsort(-d[keep], kind="stable")]
    return order, d[order]


def window_bounds(
    row: int, col: int, window_px: int, shape: tuple[int, int]
) -> tuple[int, int, int, int]:
    """``(top, bottom, left, right)`` of a square window centred on a pixel, clipped to ``shape``."""
    half = window_px // 2
    top, left = max(row - half, 0), max(col - half, 0)
    bottom = min(row - half + window_px, shape[0])
    right = min(col - half + window_px, shape[1])
    return top, bottom, left, right


def window_component(window: np.ndarray, row: int, col: int) -> np.ndarray:
    """Connected component (8-neighbourhood) of a mask window that contains a pixel.

    Parameters
    ----------
    window : (h, w) bool array
        The level mask inside the window (``thresholdImage`` less the blacklist).
    row, col : int
        The seed pixel, in window coordinates.

    Returns
    -------
    (h, w) bool array; all False when the seed pixel is not in the mask.
    """
    win = window.astype(np.uint8)
    if not win[row, col]:
        return np.zeros(window.shape, dtype=bool)
    _, labels = cv2.connectedComponents(win, connectivity=8)
    return labels == labels[row, col]


def _crop(
    component: np.ndarray, top: int, left: int
) -> tuple[tuple[int, int, int, int], np.ndarray]:
    """Bounding box ``(x, y, w, h)`` in image coordinates and the cropped mask."""
    rs = np.nonzero(component.any(axis=1))[0]
    cs = np.nonzero(component.any(axis=0))[0]
    r0, r1, c0, c1 = rs[0], rs[-1] + 1, cs[0], cs[-1] + 1
    return (int(left + c0), int(top + r0), int(c1 - c0), int(r1 - r0)), component[r0:r1, c0:c1]


class GraspSampler:
    """Algorithm 1 of the MCor paper as a stateful iterator of grasp proposals.

    The robot asks for the next proposal until one is reachable::

        sampler = GraspSampler(votes, depth, camera, previous, rng=rng)
        while (p := sampler.next_proposal()) is not None:
            if reachable(p.pose):
                break

    Parameters
    ----------
    votes : (H, W) int array
        Vote image ``V`` (number of actions that segmented each pixel).
    depth : (H, W) float array
        Z-depth of the target image in metres, 0 or NaN = missing.
    camera : Camera
        Camera of the vote and depth images; poses are in its world frame.
    previous_grasps : (G, 3) float array
        World points of previous grasps (e.g. their pose centres), metres.
    config : GraspSamplerConfig, optional
    rng : numpy.random.Generator, optional
        Sub-samples segment pixels for the pose; ``default_rng(0)`` if omitted.
    blacklist : (H, W) bool array, optional
        Pixels never to propose (e.g. segments found unreachable earlier).
    """

    def __init__(
        self,
        votes: np.ndarray,
        depth: np.ndarray,
        camera: Camera,
        previous_grasps: np.ndarray | None = None,
        config: GraspSamplerConfig | None = None,
        rng: np.random.Generator | None = None,
        blacklist: np.ndarray | None = None,
    ) -> None:
        self.votes = np.asarray(votes)
        if self.votes.ndim != 2:
            raise InputError(f"votes: expected an (H, W) array, got shape {self.votes.shape}")
        self.depth = np.asarray(depth, dtype=np.float32)
        if self.depth.shape != self.votes.shape:
            raise InputError(
                f"depth: expected shape {self.votes.shape} like votes, got {self.depth.shape}"
            )
        if (camera.height, camera.width) != self.votes.shape:
            raise InputError(
                f"camera: expected a {self.votes.shape[1]}x{self.votes.shape[0]} camera, got {camera.width}x{camera.height}"
            )
        self.camera = camera
        prev = np.zeros((0, 3)) if previous_grasps is None else np.asarray(previous_grasps)
        self.previous_grasps = (
            as_points(prev, 3, "previous_grasps") if prev.size else np.zeros((0, 3))
        )
        self.config = config or GraspSamplerConfig()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.blacklist = np.zeros(self.votes.shape, dtype=bool)
        if blacklist is not None:
            b = np.asarray(blacklist, dtype=bool)
            if b.shape != self.votes.shape:
                raise InputError(f"blacklist: expected shape {self.votes.shape}, got {b.shape}")
            self.blacklist |= b
        self.stats = SamplerStats()
        self._proposals = self._generate()

    def __iter__(self) -> Iterator[GraspProposal]:
        return self._proposals

    def __next__(self) -> GraspProposal:
        return next(self._proposals)

    def next_proposal(self) -> GraspProposal | None:
        """The next proposal, or None when nothing is left."""
        return next(self._proposals, None)

    # --- Algorithm 1 -------------------------------------------------------------------
    def _generate(self) -> Iterator[GraspProposal]:
        """Lines 2-14 of Algorithm 1: levels from nu_max down, pixels farthest first."""
        cfg = self.config
        rows, cols = np.nonzero((self.votes >= max(cfg.min_vote_level, 1)) & ~self.blacklist)
        if rows.size == 0:
            return
        points = candidate_points(rows, cols, self.depth, self.camera)
        order, distance = pixels_by_grasp_distance(points, self.previous_grasps, cfg.min_distance)
        rows, cols = rows[order], cols[order]
        level_of = self.votes[rows, cols]
        nu_max = int(level_of.max()) if level_of.size else 0
        for nu in range(nu_max, max(cfg.min_vote_level, 1) - 1, -1):
            sel = np.nonzero(level_of >= nu)[0]
            yield from self._level_proposals(nu, rows[sel], cols[sel], distance[sel])

    def _level_proposals(
        self, nu: int, rows: np.ndarray, cols: np.ndarray, distance: np.ndarray
    ) -> Iterator[GraspProposal]:
        """Lines 5-14 of Algorithm 1 for one vote level ``nu``; pixels already sorted."""
        tried = np.zeros(self.votes.shape, dtype=bool)
        level = self.votes >= nu
        s = self.config.retry_spacing_px
        for r, c, d in zip(rows.tolist(), cols.tolist(), distance.tolist(), strict=True):
            if self.blacklist[r, c] or tried[r, c]:
                continue
            proposal, segment, top, left = self._grasp_from_pixel(r, c, nu, d, level)
            if proposal is not None:
                self.blacklist[top : top + segment.shape[0], left : left + segment.shape[1]] |= (
                    segment
                )
                yield proposal
            elif s > 0:
                r0, c0 = max(r - s, top), max(c - s, left)
                sub = segment[r0 - top : r + s + 1 - top, c0 - left : c + s + 1 - left]
                tried[r0 : r0 + sub.shape[0], c0 : c0 + sub.shape[1]] |= sub

    def _grasp_from_pixel(
        self, row: int, col: int, nu: int, distance: float, level: np.ndarray
    ) -> tuple[GraspProposal | None, np.ndarray, int, int]:
        """``graspFromPixel`` of Algorithm 1: segment, size, eccentricity, pose, angle checks."""
        cfg, st = self.config, self.stats
        st.tried += 1
        top, bottom, left, right = window_bounds(row, col, cfg.window_px, level.shape)
        win = level[top:bottom, left:right] & ~self.blacklist[top:bottom, left:right]
        segment = window_component(win, row - top, col - left)
        seg_rows, seg_cols = np.nonzero(segment)
        area = seg_rows.size
        if area < cfg.min_area_px:
            st.too_small += 1
            return None, segment, top, left
        if area > cfg.max_area_px:
            st.too_large += 1
            return None, segment, top, left
        ecc = segment_eccentricity(seg_rows, seg_cols)
        if ecc < cfg.min_eccentricity:
            st.not_elongated += 1
            return None, segment, top, left
        uv = np.column_stack([seg_cols + left, seg_rows + top])
        pts = segment_points(uv, self.depth, self.camera, self.rng, cfg.pose.max_points)
        pose = pose_from_points(pts, cfg.pose)
        if pose is None:
            st.no_pose += 1
            return None, segment, top, left
        angle = axis_angle_to_image_plane(pose.axis, self.camera)
        if angle > cfg.max_axis_angle_deg:
            st.too_steep += 1
            return None, segment, top, left
        if cfg.check_center_distance and self.previous_grasps.shape[0]:
            if (
                nearest_grasp_distance(pose.center[None], self.previous_grasps)[0]
                < cfg.min_distance
            ):
                st.too_close += 1
                return None, segment, top, left
        st.accepted += 1
        bbox, crop = _crop(segment, top, left)
        proposal = GraspProposal(
            pixel=(col, row),
            bbox=bbox,
            mask=crop,
            pose=pose,
            vote_level=nu,
            distance=distance,
            eccentricity=ecc,
            axis_angle_deg=angle,
        )
        return proposal, segment, top, left


def sample_grasps(
    votes: np.ndarray,
    depth: np.ndarray,
    camera: Camera,
    previous_grasps: np.ndarray | None = None,
    config: GraspSamplerConfig | None = None,
    rng: np.random.Generator | None = None,
) -> Iterator[GraspProposal]:
    """Generator form of Algorithm 1 (``GRASPSAMPLER(voteImage, previousGrasps)``).

    See :class:`GraspSampler` for the parameters; yields :class:`GraspProposal`.
    """
    yield from GraspSampler(votes, depth, camera, previous_grasps, config, rng)
