"""What the target image shows about the explored cable, for the checked sampler.

:func:`target_view` (step 1 of :mod:`cablekit.explore.proposals`): the cable mask of the
learned prior, its pixels of the explored cable's colours (:func:`colour_palette`, a
CIELAB palette of the first grasp's drawn segment), its per-cable instances and the
explored instance; :func:`off_cable_reason` (step 2): whether a proposal's segment lies on
the explored cable, and if not why (:data:`CHECK_REASONS`). The thresholds are
:class:`ProposalCheckConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cablekit.errors import InputError

#: Why a proposal is off the explored cable (the order the report prints them).
CHECK_REASONS = ("no cable", "other colour", "other instance")


@dataclass(frozen=True)
class ProposalCheckConfig:
    """How the checked sampler judges and moves proposals (defaults chosen on validation
    seeds, docs/results.md "Exploration").

    Parameters
    ----------
    prior_min : float
        Cable where the prior is at least this (in [0, 1]; the fused method's gate).
    cable_share : float
        A segment lies on a cable when at least this share of its pixels is on the cable
        mask (in [0, 1]; the ground truth's rule for Table VII uses 0.3).
    colour_max : float
        A pixel has the explored colour within this distance of a palette colour
        (:func:`colour_distance_space`: CIELAB with ``L`` weighted by ``lightness_weight``).
    lightness_weight : float
        Weight of ``L`` in the colour distance (in [0, 1]; below 1 tolerates the shading
        along a round cable).
    colour_share : float
        A segment has the explored colour when at least this share of its cable pixels
        has it (in [0, 1]; a striped cable's stripes are part of its palette).
    palette_share : float
        A reference colour enters the palette when at least this share of the reference
        pixels lies within ``colour_max`` of it (drops edge pixels blended with the
        background).
    instance_overlap : float
        Besides the instance the segmentation overlaps most, an instance is explored when
        the segmentation's explored-colour pixels cover at least this share of it (in
        [0, 1]; the pieces a cable's instances break into at a crossing or an occlusion).
    drop_other_instance : bool
        Drop a proposal of the explored colour on another instance that cannot be moved
        (True), or keep it (False, default: instances split and merge cables more often
        than a cable of the explored colour is the wrong one).
    max_move : float
        Farthest a proposal is moved, metres (converted to pixels at its segment's depth).
    move_tries : int
        Nearest candidate pixels tried before the proposal is dropped.
    """

    prior_min: float = 0.35
    cable_share: float = 0.3
    colour_max: float = 10.0
    lightness_weight: float = 0.5
    colour_share: float = 0.3
    palette_share: float = 0.05
    instance_overlap: float = 0.5
    drop_other_instance: bool = False
    max_move: float = 0.05
    move_tries: int = 3

    def __post_init__(self) -> None:
        for name in (
            "prior_min", "cable_share", "lightness_weight", "colour_share", "palette_share",
            "instance_overlap",
        ):  # fmt: skip
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise InputError(f"{name}: expected a value in [0, 1], got {value}")
        for name in ("colour_max", "max_move"):
            if not getattr(self, name) >= 0.0:
                raise InputError(
                    f"{name}: expected a non-negative number, got {getattr(self, name)}"
                )
        if self.move_tries < 1:
            raise InputError(f"move_tries: expected at least 1, got {self.move_tries}")


def image_lab(image: np.ndarray) -> np.ndarray:
    """CIELAB of an (H, W, 3) uint8 RGB image, (H, W, 3) float32 (``L`` in [0, 100])."""
    rgb = np.asarray(image)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise InputError(f"target image: expected an (H, W, 3) RGB image, got shape {rgb.shape}")
    return cv2.cvtColor(rgb.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)


def colour_distance_space(lab: np.ndarray, lightness_weight: float) -> np.ndarray:
    """CIELAB colours (..., 3) with ``L`` scaled by ``lightness_weight``, float64: Euclidean
    distances there are CIE76 Delta E with lightness down-weighted."""
    out = np.asarray(lab, np.float64).copy()
    out[..., 0] *= lightness_weight
    return out


def colour_palette(
    colours: np.ndarray, config: ProposalCheckConfig, samples: int = 600
) -> np.ndarray:
    """The explored cable's palette from reference colours, (n, 3) float64 in the distance
    space (:func:`colour_distance_space`).

    ``colours`` (N, 3) CIELAB (e.g. the drawn segment's pixels); every k-th of them (at
    most ``samples``) is kept when at least ``palette_share`` of the samples lie within
    ``colour_max`` of it. Empty when ``colours`` is.
    """
    space = colour_distance_space(np.asarray(colours).reshape(-1, 3), config.lightness_weight)
    space = space[:: max(1, int(np.ceil(len(space) / samples)))]
    if not len(space):
        return space
    from scipy.spatial import cKDTree  # SciPy loads on first use, not at import

    near = cKDTree(space).query_ball_point(space, config.colour_max, return_length=True)
    return space[np.asarray(near) >= config.palette_share * len(space)]


def palette_matches(
    lab: np.ndarray, pixels: np.ndarray, palette: np.ndarray, config: ProposalCheckConfig
) -> np.ndarray:
    """(H, W) bool: the ``pixels`` (H, W) bool of ``lab`` (H, W, 3) within ``colour_max`` of a
    ``palette`` colour (all of them when the palette is empty: no colour known)."""
    pixels = np.asarray(pixels, bool)
    if not len(palette):
        return pixels.copy()
    from scipy.spatial import cKDTree

    space = colour_distance_space(lab[pixels], config.lightness_weight)
    dist, _ = cKDTree(palette).query(space, distance_upper_bound=config.colour_max)
    out = np.zeros(pixels.shape, bool)
    out[pixels] = np.isfinite(dist)
    return out


def segment_palette(
    image: np.ndarray, segment: np.ndarray, config: ProposalCheckConfig | None = None
) -> np.ndarray:
    """:func:`colour_palette` of the pixels ``segment`` (H, W) bool of ``image`` (H, W, 3)
    uint8 RGB: the loop's is the drawn segment of the first grasp in its first image (the
    cable the person chose), less the arm."""
    config = config or ProposalCheckConfig()
    _check_shapes(image, segment)
    return colour_palette(image_lab(image)[np.asarray(segment, bool)], config)


def main_instance(labels: np.ndarray, pixels: np.ndarray) -> int:
    """The instance label overlapping ``pixels`` (H, W) bool most, 0 for none."""
    on = labels[np.asarray(pixels, bool)]
    on = on[on > 0]
    if not on.size:
        return 0
    values, counts = np.unique(on, return_counts=True)
    return int(values[np.argmax(counts)])


def explored_instances(
    labels: np.ndarray, segmentation: np.ndarray, colour: np.ndarray, overlap: float
) -> tuple[int, ...]:
    """The explored cable's instance labels: the one overlapping the segmentation's pixels of
    the explored colour most, and every instance the segmentation's explored-colour pixels
    cover by at least ``overlap`` of its pixels (all masks (H, W) bool; empty when the
    segmentation overlaps none)."""
    seen = np.asarray(segmentation, bool) & colour
    first = main_instance(labels, seen)
    if first == 0:
        return ()
    n = int(labels.max()) + 1
    covered = np.bincount(labels[seen].ravel(), minlength=n)
    size = np.bincount(labels.ravel(), minlength=n)
    more = [k for k in range(1, n) if k != first and 0 < covered[k] >= overlap * size[k]]
    return (first, *more)


@dataclass(frozen=True)
class TargetView:
    """What the target image shows about the explored cable (:func:`target_view`).

    Attributes
    ----------
    cable : (H, W) bool
        Cable mask of the prior.
    colour : (H, W) bool
        Cable pixels with the explored colour (a palette colour within ``colour_max``).
    labels : (H, W) uint16
        Per-cable instances of ``cable``, 0 = none.
    explored : tuple of int
        The explored cable's instance labels (:func:`explored_instances`); empty when the
        segmentation's pixels of the explored colour overlap no instance (then every cable
        pixel of the colour counts).
    """

    cable: np.ndarray
    colour: np.ndarray
    labels: np.ndarray
    explored: tuple[int, ...]

    @property
    def explored_mask(self) -> np.ndarray:
        """(H, W) bool: pixels of the explored instances with the explored colour."""
        if not self.explored:
            return self.colour
        return self.colour & np.isin(self.labels, self.explored)


def _check_shapes(image: np.ndarray, *masks: np.ndarray) -> None:
    for m in masks:
        if np.shape(m) != np.shape(image)[:2]:
            raise InputError(
                f"prior, segmentation: expected the target image's size {np.shape(image)[:2]}, "
                f"got {np.shape(m)}"
            )


def target_view(
    image: np.ndarray,
    prior: np.ndarray,
    segmentation: np.ndarray,
    palette: np.ndarray | None = None,
    config: ProposalCheckConfig | None = None,
) -> TargetView:
    """The explored cable in the target image (module docstring, step 1).

    Parameters
    ----------
    image : (H, W, 3) uint8
        The target image, RGB.
    prior : (H, W) float
        Its cable probability in [0, 1] (e.g. :func:`cablekit.detect.prior.model_prior`).
    segmentation : (H, W) bool
        The current segmentation of the explored cable (the latest grasp's union).
    palette : (n, 3) float, optional
        The explored cable's colours (:func:`colour_palette`); the loop's come from the
        drawn segment of the first grasp. Default: the palette of ``segmentation`` on the
        cable mask.
    config : ProposalCheckConfig, optional
    """
    from cablekit.detect import instances

    config = config or ProposalCheckConfig()
    prior, segmentation = np.asarray(prior), np.asarray(segmentation, bool)
    _check_shapes(image, prior, segmentation)
    lab = image_lab(image)
    cable = prior >= config.prior_min
    if palette is None:
        palette = colour_palette(lab[segmentation & cable], config)
    colour = palette_matches(lab, cable, palette, config)
    labels = instances(cable, image).labels
    explored = explored_instances(labels, segmentation, colour, config.instance_overlap)
    return TargetView(cable, colour, labels, explored)


def off_cable_reason(
    segment: np.ndarray, view: TargetView, config: ProposalCheckConfig
) -> str | None:
    """Why a proposal's segment (H, W) bool is off the explored cable, None when it is on it
    (module docstring, step 2; one of :data:`CHECK_REASONS`)."""
    segment = np.asarray(segment, bool)
    on = segment & view.cable
    n_on = int(np.count_nonzero(on))
    if n_on == 0 or n_on < config.cable_share * np.count_nonzero(segment):
        return "no cable"
    coloured = on & view.colour
    if np.count_nonzero(coloured) < config.colour_share * n_on:
        return "other colour"
    if view.explored and main_instance(view.labels, coloured) not in view.explored:
        return "other instance"
    return None
