"""Seed growing along the cable prior (recall; not in paper 000).

DIS recovers only part of a thin cable's motion, so MCor's confident pixels
(the seeds, the ``mcor_prior`` mask of one action) cover only stretches of the
grasped cable. Growing extends them, once per action, through the pixels that

1. lie on a cable (prior ``P > prior_min``),
2. move coherently with the gripper, under looser bounds than the seeds:
   ``|c0| > grow_c0_min`` and ``R^2 > grow_r2_min`` (a neighbour bumped out of
   step has a low R^2 and is not entered; a static cable has ``c0 ~ 0``), and
3. are not where the prior is wider than one cable (:func:`crossing_mask`):
   where two cables cross at a shallow angle or touch, the prior's half-width
   (distance to the nearest non-cable pixel) exceeds ``grow_crossing`` times
   the seeds' typical half-width ``t``; those pixels, dilated by ``1.5 t``
   (the ends of a contact are narrower), are never entered: growing stops
   where the prior cannot tell one cable from two, and only seeds cover it.
   (A perpendicular crossing is ~1.4 t wide and is not blocked: the crossed
   cable's arms stay out when they do not move with the gripper.)

Pixels an action cannot see (too few valid samples, so ``c0`` is NaN: mostly
the robot arm covered them in its images) carry no motion evidence either way. With
``occluded_min`` they are allowed where the prior exceeds it, so growing
follows the grasped cable through the stretch the arm hid while it moved.
Another cable under the arm is allowed too, so ``colour_max`` adds a colour
check. The seeds' palette (:func:`seed_palette`) is the seed colours that at
least ``colour_share`` of the seeds lie within ``colour_max`` (CIE76 Delta E)
of, in the target image: the grasped cable's colour or colours (a striped cable
has two), not the few seeds on the background band beside it or on a dragged
neighbour. Seeds off the palette are dropped, and a grown pixel must match it
(:func:`colour_matches`).

The grown mask is the union of the 8-connected components of allowed pixels
that hold a seed, plus the seeds. One distance transform and one labelling per
action.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

import cv2
import numpy as np

from cablekit.errors import InputError

#: Seed colours sampled by :func:`seed_palette` (every k-th seed pixel beyond this many).
SEED_COLOURS_MAX = 512


@dataclass(frozen=True)
class GrowBounds:
    """Bounds of seed growing (module docstring).

    Parameters
    ----------
    c0_min : float or None
        Lower bound on ``|c0|`` of a grown pixel (dimensionless); None: pixels
        with motion evidence are not entered (only ``occluded_min`` grows).
    r2_min : float
        Lower bound on ``R^2`` of a grown pixel.
    prior_min : float
        Cable-prior gate of a grown pixel (that of the method).
    crossing : float
        A pixel whose prior half-width exceeds ``crossing`` times the seeds'
        typical half-width is not entered (``inf``: no crossing guard).
    occluded_min : float or None
        Prior gate of the pixels the action cannot see (``c0`` NaN); None
        (default): they are not entered.
    colour_max : float or None
        CIE76 Delta E bound of the colour check (module docstring); None
        (default): no colour check.
    colour_share : float
        Share of the seeds a palette colour must have within ``colour_max``
        (in [0, 1]; default 0.05; 0 keeps every seed colour).
    """

    c0_min: float | None = 0.1
    r2_min: float = 0.4
    prior_min: float = 0.5
    crossing: float = 1.6
    occluded_min: float | None = None
    colour_max: float | None = None
    colour_share: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None and f.name in ("c0_min", "occluded_min", "colour_max"):
                continue
            if not isinstance(value, int | float) or np.isnan(value) or value < 0:
                raise InputError(f"grow {f.name}: expected a non-negative number, got {value!r}")
        if self.colour_share > 1:
            raise InputError(
                f"grow colour_share: expected a value in [0, 1], got {self.colour_share}"
            )


def growth_from(values: Mapping[str, object]) -> GrowBounds | None:
    """The growing bounds named by ``grow_*`` keys and ``prior_min`` (a threshold dict or
    :meth:`SegmentationConfig.to_dict`); None when ``grow_c0_min`` and ``grow_occluded``
    are both absent or None: no growing. Missing keys take :class:`GrowBounds`' defaults."""
    c0, occluded = values.get("grow_c0_min"), values.get("grow_occluded")
    if c0 is None and occluded is None:
        return None
    return GrowBounds(
        c0,
        values.get("grow_r2_min", GrowBounds.r2_min),
        values["prior_min"],
        values.get("grow_crossing", GrowBounds.crossing),
        occluded,
        values.get("grow_colour"),
        values.get("grow_colour_share", GrowBounds.colour_share),
    )


def prior_half_width(gate: np.ndarray) -> np.ndarray:
    """Distance (pixels) from each cable pixel to the nearest non-cable pixel, (H, W) float32."""
    return cv2.distanceTransform(np.asarray(gate, np.uint8), cv2.DIST_L2, 3)


def typical_half_width(half_width: np.ndarray, seeds: np.ndarray) -> float:
    """Median over the seeds of the largest half-width within 2 px (the centre line's value)."""
    if not seeds.any():
        return 0.0
    local = cv2.dilate(half_width, np.ones((5, 5), np.uint8))
    return float(np.median(local[seeds].astype(np.float64)))


def crossing_mask(gate: np.ndarray, seeds: np.ndarray, ratio: float) -> np.ndarray:
    """Pixels where the prior is wider than one cable (half-width > ratio x typical ``t``),
    dilated by a disc of radius ``ceil(1.5 t)``; (H, W) bool."""
    if gate.all() or not np.isfinite(ratio):
        return np.zeros(gate.shape, bool)
    half = prior_half_width(gate)
    typical = typical_half_width(half, seeds)
    # no cable-shaped prior (a gate with no background, or wider than a quarter of the
    # image: its distance transform is meaningless) or no guard asked for
    if not 0 < typical <= min(gate.shape) / 4 or not np.isfinite(ratio):
        return np.zeros(gate.shape, bool)
    core = (half > ratio * typical).astype(np.uint8)
    radius = int(np.ceil(1.5 * typical))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    return cv2.dilate(core, kernel).astype(bool)


def target_lab(image: np.ndarray) -> np.ndarray:
    """CIELAB of an RGB image after a 3x3 Gaussian blur (sensor noise), (H, W, 3) float32.

    ``L`` in [0, 100], ``a`` and ``b`` about [-127, 127], so Euclidean distances are
    CIE76 Delta E.
    """
    rgb = np.asarray(image)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise InputError(f"target image: expected an (H, W, 3) RGB image, got shape {rgb.shape}")
    scale = 255.0 if rgb.dtype == np.uint8 else 1.0
    smooth = cv2.GaussianBlur(rgb.astype(np.float32) / np.float32(scale), (3, 3), 0)
    return cv2.cvtColor(smooth, cv2.COLOR_RGB2Lab)


def seed_palette(lab: np.ndarray, seeds: np.ndarray, colour_max: float, share: float) -> np.ndarray:
    """The seeds' shared colours (module docstring), (n, 3) float64 CIELAB.

    Parameters
    ----------
    lab : (H, W, 3) float32
        The target image in CIELAB (:func:`target_lab`).
    seeds : (H, W) bool
    colour_max : float
        Delta E (CIE76) radius.
    share : float
        A sampled seed colour is kept when at least this share of the samples lie
        within ``colour_max`` of it (itself included).

    The samples are every k-th seed pixel in row-major order, at most
    :data:`SEED_COLOURS_MAX`.
    """
    colours = lab[np.asarray(seeds, bool)].astype(np.float64)
    colours = colours[:: max(1, int(np.ceil(len(colours) / SEED_COLOURS_MAX)))]
    if not len(colours):
        return colours
    from scipy.spatial import cKDTree  # SciPy loads on first use, not at import

    neighbours = cKDTree(colours).query_ball_point(colours, colour_max, return_length=True)
    return colours[np.asarray(neighbours) >= share * len(colours)]


def colour_matches(
    lab: np.ndarray, palette: np.ndarray, pixels: np.ndarray, colour_max: float
) -> np.ndarray:
    """The ``pixels`` whose colour lies within ``colour_max`` Delta E of a palette colour.

    Parameters
    ----------
    lab : (H, W, 3) float32, the target image in CIELAB
    palette : (n, 3) float CIELAB colours (:func:`seed_palette`)
    pixels : (H, W) bool
    colour_max : float

    Returns
    -------
    (H, W) bool, a subset of ``pixels`` (empty for an empty palette).
    """
    out = np.zeros(pixels.shape, bool)
    if not len(palette) or not pixels.any():
        return out
    from scipy.spatial import cKDTree

    distance, _ = cKDTree(palette).query(lab[pixels].astype(np.float64), k=1)
    out[pixels] = distance <= colour_max
    return out


def grow_seeds(
    seeds: np.ndarray,
    c0: np.ndarray,
    r2: np.ndarray,
    prior: np.ndarray,
    bounds: GrowBounds,
    lab: np.ndarray | None = None,
) -> np.ndarray:
    """Grow one action's seed mask along the prior (module docstring).

    Parameters
    ----------
    seeds : (H, W) bool
        Confident pixels (the ``mcor_prior`` mask of the action).
    c0, r2 : (H, W) float32
        The action's MCor slope and coefficient of determination (NaN: undefined).
    prior : (H, W) float32
        Cable probability of the target image.
    bounds : GrowBounds
    lab : (H, W, 3) float32, optional
        The target image in CIELAB (:func:`target_lab`); needed when
        ``bounds.colour_max`` is set.

    Returns
    -------
    (H, W) bool: a superset of ``seeds``, less the seeds off their palette when
    ``bounds.colour_max`` is set.
    """
    seeds = np.asarray(seeds, bool)
    if not seeds.any():
        return seeds.copy()
    palette = None
    if bounds.colour_max is not None:
        if lab is None:
            raise InputError(
                "grow colour_max: the colour check needs the target image "
                "(SegmentationResult.target_image, kept by the pipeline)"
            )
        palette = seed_palette(lab, seeds, bounds.colour_max, bounds.colour_share)
        seeds = colour_matches(lab, palette, seeds, bounds.colour_max)
        if not seeds.any():
            return seeds
    prior = np.asarray(prior)
    gate = prior > np.float32(bounds.prior_min)
    c0 = np.asarray(c0)
    candidates = np.zeros(seeds.shape, bool)
    if bounds.c0_min is not None:
        with np.errstate(invalid="ignore"):
            candidates |= (
                gate
                & (np.abs(c0) > np.float32(bounds.c0_min))
                & (np.asarray(r2) > np.float32(bounds.r2_min))
            )
    if bounds.occluded_min is not None:
        candidates |= np.isnan(c0) & (prior > np.float32(bounds.occluded_min))
    candidates &= ~crossing_mask(gate, seeds, bounds.crossing)
    if palette is not None:
        candidates = colour_matches(lab, palette, candidates, bounds.colour_max)
    allowed = candidates | seeds
    n, labels = cv2.connectedComponents(allowed.astype(np.uint8), connectivity=8)
    keep = np.zeros(n, bool)
    keep[labels[seeds]] = True
    keep[0] = False
    return keep[labels]


def grow_masks(
    seeds: np.ndarray,
    c0: np.ndarray,
    r2: np.ndarray,
    prior: np.ndarray,
    bounds: GrowBounds,
    image: np.ndarray | None = None,
) -> np.ndarray:
    """:func:`grow_seeds` of every action of (A, H, W) stacks; returns (A, H, W) bool.

    ``image`` is the (H, W, 3) RGB target image (converted once by :func:`target_lab`);
    needed when ``bounds.colour_max`` is set.
    """
    lab = None
    if image is not None and bounds.colour_max is not None:
        if np.shape(image)[:2] != np.shape(prior):
            raise InputError(
                f"target image: expected size {np.shape(prior)}, got {np.shape(image)[:2]}"
            )
        lab = target_lab(image)
    return np.stack(
        [grow_seeds(s, c, r, prior, bounds, lab) for s, c, r in zip(seeds, c0, r2, strict=True)]
    )
