"""Segmentation results, masks and vote images (MCor paper, Sec. III, III-A, III-B, V-B).

An :class:`ActionResult` holds one action's float images (c0, c1, R^2,
flow-std, MSeg count). Turning them into masks is a cheap comparison, so the
evaluation can search grids of thresholds over stored results without
recomputing flow:

* MSeg (Eq. 1): ``S_a(p) > tau_s N_a`` (:func:`mseg_mask`);
* MCor (Eq. 4): ``|c0| > c0_min`` and ``R^2 > R2_min`` (:func:`mcor_mask`);
* no-gripper ablation: ``std(d_phi) > std_min`` (:func:`flowstd_mask`);
* with a cable prior (not in the paper; :mod:`cablekit.detect.prior`),
  ``mcor_prior`` and ``mseg_prior``: the same masks where the target image's
  cable probability exceeds ``prior_min`` (:func:`prior_gate`); with
  ``prior_soft`` the score (``|c0|``, ``S_a``) is also multiplied by the
  probability before its threshold (:func:`soft_scores`); with growing
  (``grow_c0_min`` set) ``mcor_prior`` is grown along the prior
  (:mod:`cablekit.interactive.grow`); with the regional fallback
  (``fallback_kept`` set) the regions of MCor's mask that the prior misses are
  kept as MCor segments them (:mod:`cablekit.interactive.fallback`).

The vote image ``V(p) = sum_a M_a(p)`` (:func:`vote_image`); "union" is
``V >= 1`` and "intersection" ``V == A`` (:func:`union`, :func:`intersection`);
:class:`VoteAccumulator` adds unit votes over the actions of several grasps
(Table VIII).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from cablekit.errors import InputError
from cablekit.interactive.config import (
    METHODS,
    PRIOR_METHODS,
    SegmentationConfig,
)
from cablekit.interactive.fallback import FallbackBounds, fallback_from, fallback_masks
from cablekit.interactive.grow import GrowBounds, grow_masks, growth_from


@dataclass
class ActionResult:
    """Float images of one action; every image is (H, W) float32, NaN where undefined.

    Parameters
    ----------
    action : int
        Action id.
    n_samples : int
        ``N_a``, samples after delta_g sub-sampling (the reference included).
    c0 : (H, W) float32
        Slope of Eq. 4 (dimensionless, >= 0: the principal flow direction is
        oriented along the gripper motion). NaN when the gripper did not move.
    c1 : (H, W) float32
        Offset of Eq. 4, metres.
    r2 : (H, W) float32
        Coefficient of determination of Eq. 4 in [0, 1]; NaN where the
        projected flow is constant (static pixels) or the gripper did not move.
    flow_std : (H, W) float32
        Population standard deviation of ``d_phi`` (Eq. 3), metres.
    mseg_count : (H, W) float32
        ``S_a`` of Eq. 1: samples with ``|phi_ak - phi_a1| > tau_m``. Where
        arm masks excluded samples, the valid samples' count scaled by
        ``N_a / N_a(p)``, so that ``mseg_count > tau_s N_a`` is Eq. 1 with the
        pixel's valid count (NaN where undefined).
    indices : tuple of int
        Image indices of the samples (may be empty).
    valid_count : (H, W) float32 or None
        ``N_a(p)``, the valid samples per pixel (NaN where undefined), when
        samples were excluded (arm masks, photometric check); None otherwise
        (every pixel has ``N_a``). Informative: the other images already
        account for it.
    """

    action: int
    n_samples: int
    c0: np.ndarray
    c1: np.ndarray
    r2: np.ndarray
    flow_std: np.ndarray
    mseg_count: np.ndarray
    indices: tuple[int, ...] = ()
    valid_count: np.ndarray | None = None

    #: Names of the float images, in storage order.
    IMAGES = ("c0", "c1", "r2", "flow_std", "mseg_count")

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.c0.shape)  # type: ignore[return-value]


@dataclass
class StageTimings:
    """Seconds spent per stage of a run (Table VI), summed over frames.

    ``read`` (loading frames), ``flow`` (stage 1), ``correlation`` (stage 2),
    ``wall`` (first frame to result), ``frames`` (samples processed),
    ``latency`` (from the target image to the result: ``set_target`` to the
    end of ``result()``; offline every flow follows the target, online only one
    per action, :mod:`cablekit.interactive.online`).
    """

    read: float = 0.0
    flow: float = 0.0
    correlation: float = 0.0
    wall: float = 0.0
    frames: int = 0
    latency: float = 0.0

    def frames_per_second(self) -> float:
        return self.frames / self.wall if self.wall > 0 else 0.0

    def to_dict(self) -> dict[str, float]:
        per = max(self.frames, 1)
        return {
            "read_s": self.read,
            "flow_s": self.flow,
            "correlation_s": self.correlation,
            "wall_s": self.wall,
            "latency_s": self.latency,
            "frames": self.frames,
            "flow_ms_per_frame": 1e3 * self.flow / per,
            "correlation_ms_per_frame": 1e3 * self.correlation / per,
            "frames_per_second": self.frames_per_second(),
        }


@dataclass
class SegmentationResult:
    """All actions of one sequence, in the target image frame.

    Parameters
    ----------
    sequence : str
        Sequence name.
    image_size : (width, height)
    actions : list of ActionResult
    config : SegmentationConfig or None
        Thresholds used while accumulating (tau_n, tau_m, delta_g) and the
        default mask thresholds (None: unknown; pass a config to :meth:`masks`).
    target_index : int
        Image index of the target image, -1 when unknown.
    depth_mode : str
        ``"gripper"`` or ``"pixel"`` (Eq. 3).
    flow : str
        Name of the flow estimator.
    timings : StageTimings
    prior : (H, W) float32 or None
        Cable probability of the target image in [0, 1] (the prior methods need it).
    prior_source : str
        Where the prior came from (``"model"``, ``"truth"``, a file path; ``"none"``).
    target_image : (H, W, 3) uint8 or None
        The target image (RGB), for the colour check of seed growing
        (``grow_colour``); the pipeline keeps it, None: not kept.
    online : dict or None
        Online mode (:mod:`cablekit.interactive.online`): what the target image
        cost (``OnlineTimings.to_dict()``); None offline.
    """

    sequence: str
    image_size: tuple[int, int]
    actions: list[ActionResult]
    config: SegmentationConfig | None
    target_index: int = -1
    depth_mode: str = "gripper"
    flow: str = ""
    timings: StageTimings = field(default_factory=StageTimings)
    prior: np.ndarray | None = None
    prior_source: str = "none"
    target_image: np.ndarray | None = None
    online: dict | None = None

    def masks(self, method: str, config: SegmentationConfig | None = None) -> list[np.ndarray]:
        """Per-action masks ``M_a`` of one method (thresholds from ``config`` or the stored one)."""
        cfg = config if config is not None else self.config
        return [action_mask(a, method, cfg, self.prior, self.target_image) for a in self.actions]

    def votes(self, method: str, config: SegmentationConfig | None = None) -> np.ndarray:
        """Vote image ``V`` of one method (``(H, W)`` uint16)."""
        w, h = self.image_size
        return vote_image(self.masks(method, config), (h, w))


def threshold_in_dtype(threshold: float | np.ndarray, image: np.ndarray) -> np.ndarray:
    """A threshold (or grid of them) cast to the dtype in which ``image > threshold`` compares.

    A float32 image is compared with float32 thresholds, as ``image > x`` with a
    Python float does in NumPy 2, so the masks below and the vectorised threshold
    search of :mod:`cablekit.evaluate.search` agree pixel for pixel.
    """
    dtype = np.result_type(np.asarray(image).dtype, 1.0)
    return np.asarray(threshold, dtype=np.float64).astype(dtype)


def exceeds(image: np.ndarray, threshold: float | np.ndarray) -> np.ndarray:
    """``image > threshold`` in the image's dtype; NaN (undefined) never passes. Any shape."""
    image = np.asarray(image)
    return image > threshold_in_dtype(threshold, image)


def mcor_masks(c0: np.ndarray, r2: np.ndarray, c0_min: float, r2_min: float) -> np.ndarray:
    """MCor motion masks (Sec. III-B): ``|c0| > c0_min`` and ``R^2 > R2_min``.

    The one implementation of the MCor threshold: ``c0`` and ``r2`` are (H, W)
    images of one action or (A, H, W) stacks; the result has their shape, bool.
    """
    return exceeds(np.abs(c0), c0_min) & exceeds(r2, r2_min)


def mseg_masks(mseg_count: np.ndarray, n_samples: int | np.ndarray, tau_s: float) -> np.ndarray:
    """MSeg motion masks (Eq. 1): ``S_a(p) > tau_s N_a``.

    ``mseg_count`` is (H, W) with a scalar ``n_samples`` or (A, H, W) with one
    ``N_a`` per action, (A,); the result has its shape, bool.
    """
    count = np.asarray(mseg_count)
    limit = tau_s * np.asarray(n_samples, dtype=np.float64)
    return exceeds(count, limit.reshape(limit.shape + (1,) * (count.ndim - limit.ndim)))


def flowstd_masks(flow_std: np.ndarray, std_min: float) -> np.ndarray:
    """No-gripper ablation masks: ``std(d_phi) > std_min`` (metres); any shape, bool."""
    return exceeds(flow_std, std_min)


def prior_gate(prior: np.ndarray, prior_min: float) -> np.ndarray:
    """Cable-prior gate: ``P(p) > prior_min`` (NaN never passes); (H, W) bool."""
    return exceeds(prior, prior_min)


def soft_scores(score: np.ndarray, prior: np.ndarray) -> np.ndarray:
    """Soft gating: ``|score| * P(p)`` in float32; ``score`` (H, W) or (A, H, W), prior (H, W)."""
    return (np.abs(np.asarray(score, np.float32)) * np.asarray(prior, np.float32)).astype(
        np.float32
    )


def mcor_prior_masks(
    c0: np.ndarray,
    r2: np.ndarray,
    prior: np.ndarray,
    thresholds: tuple[float, float, float],
    soft: bool = False,
    grow: GrowBounds | None = None,
    image: np.ndarray | None = None,
    fallback: FallbackBounds | None = None,
) -> np.ndarray:
    """MCor gated by a cable prior: :func:`mcor_masks` and ``P > prior_min``.

    Parameters
    ----------
    c0, r2 : (H, W) or (A, H, W) float32
    prior : (H, W) float32 in [0, 1]
    thresholds : (c0_min, r2_min, prior_min)
    soft : bool
        Threshold ``|c0| P`` instead of ``|c0|`` (:func:`soft_scores`).
    grow : GrowBounds, optional
        Grow each action's mask along the prior (:func:`~cablekit.interactive.grow.grow_seeds`).
    image : (H, W, 3) uint8, optional
        The RGB target image, for growing's colour check (``grow.colour_max``).
    fallback : FallbackBounds, optional
        Add, after growing, the regions of MCor's mask that the prior misses
        (:func:`~cablekit.interactive.fallback.fallback_masks`).

    Returns
    -------
    bool array of ``c0``'s shape.
    """
    c0_min, r2_min, prior_min = thresholds
    score = soft_scores(c0, prior) if soft else c0
    masks = mcor_masks(score, r2, c0_min, r2_min) & prior_gate(prior, prior_min)
    if grow is not None and masks.ndim == 2:
        masks = grow_masks(masks[None], c0[None], r2[None], prior, grow, image)[0]
    elif grow is not None:
        masks = grow_masks(masks, c0, r2, prior, grow, image)
    if fallback is not None:
        masks = masks | fallback_masks(c0, r2, prior, fallback)
    return masks


def grow_bounds(config: SegmentationConfig) -> GrowBounds | None:
    """The growing bounds of a config (:func:`~cablekit.interactive.grow.growth_from`;
    None when ``grow_c0_min`` and ``grow_occluded`` are both None: no growing)."""
    return growth_from(config.to_dict())


def fallback_bounds(config: SegmentationConfig) -> FallbackBounds | None:
    """The regional fallback's bounds of a config (:func:`~cablekit.interactive.fallback.fallback_from`;
    None when ``fallback_kept`` is None: no fallback)."""
    return fallback_from(config.to_dict())


def mseg_prior_masks(
    mseg_count: np.ndarray,
    n_samples: int | np.ndarray,
    prior: np.ndarray,
    thresholds: tuple[float, float],
    soft: bool = False,
) -> np.ndarray:
    """MSeg gated by a cable prior: :func:`mseg_masks` (of ``S_a P`` when soft) and
    ``P > prior_min``; ``thresholds`` = (tau_s, prior_min)."""
    tau_s, prior_min = thresholds
    count = soft_scores(mseg_count, prior) if soft else mseg_count
    return mseg_masks(count, n_samples, tau_s) & prior_gate(prior, prior_min)


def mcor_mask(result: ActionResult, c0_min: float, r2_min: float) -> np.ndarray:
    """MCor motion mask of one action (:func:`mcor_masks`), (H, W) bool."""
    return mcor_masks(result.c0, result.r2, c0_min, r2_min)


def mseg_mask(result: ActionResult, tau_s: float) -> np.ndarray:
    """MSeg motion mask of one action (:func:`mseg_masks`), (H, W) bool."""
    return mseg_masks(result.mseg_count, result.n_samples, tau_s)


def flowstd_mask(result: ActionResult, std_min: float) -> np.ndarray:
    """No-gripper ablation mask of one action (:func:`flowstd_masks`), (H, W) bool."""
    return flowstd_masks(result.flow_std, std_min)


def action_mask(
    result: ActionResult,
    method: str,
    config: SegmentationConfig,
    prior: np.ndarray | None = None,
    image: np.ndarray | None = None,
) -> np.ndarray:
    """The mask of ``method`` (one of :data:`METHODS`) with the thresholds of ``config``.

    The prior methods need ``prior``, the target image's (H, W) cable probability;
    growing's colour check (``config.grow_colour``) needs ``image``, the RGB target image.
    """
    if method in PRIOR_METHODS:
        if prior is None:
            raise InputError(f"method {method}: needs a cable prior (--prior model|truth|FILE)")
        if np.shape(prior) != result.shape:
            raise InputError(f"prior: expected size {result.shape}, got {np.shape(prior)}")
        soft = bool(config.prior_soft)
        if method == "mcor_prior":
            t3 = (config.c0_min, config.r2_min, config.prior_min)
            grow, fallback = grow_bounds(config), fallback_bounds(config)
            return mcor_prior_masks(result.c0, result.r2, prior, t3, soft, grow, image, fallback)
        t2 = (config.tau_s, config.prior_min)
        return mseg_prior_masks(result.mseg_count, result.n_samples, prior, t2, soft)
    if method == "mcor":
        return mcor_mask(result, config.c0_min, config.r2_min)
    if method == "mseg":
        return mseg_mask(result, config.tau_s)
    if method == "flowstd":
        return flowstd_mask(result, config.std_min)
    raise InputError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")


def union(votes: np.ndarray) -> np.ndarray:
    """Union of the action masks: ``V >= 1``."""
    return np.asarray(votes) >= 1


def intersection(votes: np.ndarray, n_actions: int) -> np.ndarray:
    """Intersection of the action masks: ``V == A`` (all actions vote); empty for ``A = 0``."""
    if n_actions <= 0:
        return np.zeros(np.shape(votes), bool)
    return np.asarray(votes) >= n_actions


class VoteAccumulator:
    """Multi-grasp vote image (Sec. V-B, Table VIII): each action of each grasp adds a unit vote.

    All results must be in the same image frame (same size).

    Parameters
    ----------
    shape : (H, W), optional
        Size of the vote image; by default that of the first mask added.

    Attributes
    ----------
    votes : (H, W) uint16 array or None
        ``V(p)``; None until the first mask (without ``shape``).
    n_actions : int
        Masks added so far.

    Examples
    --------
    >>> import numpy as np
    >>> acc = VoteAccumulator()
    >>> acc.add_masks([np.eye(2, dtype=bool), np.ones((2, 2), bool)])
    >>> acc.votes.tolist(), acc.n_actions
    ([[2, 1], [1, 2]], 2)
    """

    def __init__(self, shape: tuple[int, int] | None = None) -> None:
        self.votes: np.ndarray | None = None if shape is None else np.zeros(shape, np.uint16)
        self.n_actions = 0

    def add_masks(self, masks: Iterable[np.ndarray]) -> None:
        """Add one unit vote per ``(H, W)`` bool mask."""
        for mask in masks:
            m = np.asarray(mask, dtype=bool)
            if self.votes is None:
                self.votes = np.zeros(m.shape, np.uint16)
            if m.shape != self.votes.shape:
                raise InputError(f"masks: expected all of size {self.votes.shape}, got {m.shape}")
            self.votes += m
            self.n_actions += 1

    def add_result(
        self, result: SegmentationResult, method: str, config: SegmentationConfig | None = None
    ) -> None:
        """Add every action of one grasp (sequence)."""
        self.add_masks(result.masks(method, config))

    def at_least(self, threshold: int) -> np.ndarray:
        """Pixels with at least ``threshold`` votes (the action threshold of Table VIII)."""
        if self.votes is None:
            raise InputError("votes: nothing accumulated yet")
        return self.votes >= threshold


def vote_image(masks: Iterable[np.ndarray], shape: tuple[int, int] | None = None) -> np.ndarray:
    """``V(p) = sum_a M_a(p)`` (Sec. III), (H, W) uint16.

    Parameters
    ----------
    masks : iterable of (H, W) bool arrays
    shape : (H, W), optional
        Size of the result when ``masks`` is empty.
    """
    acc = VoteAccumulator(shape)
    acc.add_masks(masks)
    if acc.votes is None:
        raise InputError("masks: expected at least one mask or a shape")
    return acc.votes


def multi_grasp_votes(
    results: Iterable[SegmentationResult],
    method: str,
    config: SegmentationConfig | None = None,
) -> tuple[np.ndarray, int]:
    """Vote image over several grasps of one cable and the number of actions that voted."""
    acc = VoteAccumulator()
    for r in results:
        acc.add_result(r, method, config)
    if acc.votes is None:
        raise InputError("results: expected at least one segmentation result with actions")
    return acc.votes, acc.n_actions


def vote_overlay(
    target_rgb: np.ndarray,
    votes: np.ndarray,
    grasp_mask: np.ndarray | None = None,
    max_votes: int | None = None,
) -> np.ndarray:
    """The target image with votes in shades of green (like Fig. 4) and the grasp marked.

    Parameters
    ----------
    target_rgb : (H, W, 3) uint8
    votes : (H, W) int
        ``V(p)``; brighter green for more votes.
    grasp_mask : (H, W) bool, optional
        The grasped segment; its outline is drawn in red and its centroid marked "+".
    max_votes : int, optional
        Votes mapped to the brightest green (default: the maximum of ``votes``).

    Returns
    -------
    (H, W, 3) uint8 RGB image.
    """
    import cv2

    rgb = np.asarray(target_rgb, dtype=np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[:2] != np.shape(votes):
        raise InputError(
            f"target image: expected (H, W, 3) matching votes {np.shape(votes)}, got {rgb.shape}"
        )
    out = (0.6 * rgb).astype(np.uint8)
    top = max(int(max_votes or 0), int(np.max(votes, initial=0)), 1)
    voted = votes > 0
    level = votes[voted].astype(np.float32) / top
    green = np.stack([40 * (1 - level), 110 + 145 * level, 40 * (1 - level)], axis=1)
    out[voted] = (0.25 * rgb[voted] + 0.75 * green).astype(np.uint8)
    if grasp_mask is not None and np.any(grasp_mask):
        g = np.asarray(grasp_mask, dtype=np.uint8)
        contours, _ = cv2.findContours(g, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(out, contours, -1, (255, 40, 40), 1)
        rows, cols = np.nonzero(g)
        centre = (round(float(cols.mean())), round(float(rows.mean())))
        cv2.drawMarker(out, centre, (255, 40, 40), cv2.MARKER_CROSS, 15, 2)
    return out
