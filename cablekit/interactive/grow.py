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

The grown mask is the union of the 8-connected components of allowed pixels
that hold a seed, plus the seeds. One distance transform and one labelling per
action.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cablekit.errors import InputError


@dataclass(frozen=True)
class GrowBounds:
    """Bounds of seed growing (module docstring).

    Parameters
    ----------
    c0_min : float
        Lower bound on ``|c0|`` of a grown pixel (dimensionless).
    r2_min : float
        Lower bound on ``R^2`` of a grown pixel.
    prior_min : float
        Cable-prior gate of a grown pixel (that of the method).
    crossing : float
        A pixel whose prior half-width exceeds ``crossing`` times the seeds'
        typical half-width is not entered (``inf``: no crossing guard).
    """

    c0_min: float = 0.1
    r2_min: float = 0.4
    prior_min: float = 0.5
    crossing: float = 1.6

    def __post_init__(self) -> None:
        for name in ("c0_min", "r2_min", "prior_min", "crossing"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or np.isnan(value) or value < 0:
                raise InputError(f"grow {name}: expected a non-negative number, got {value!r}")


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


def grow_seeds(
    seeds: np.ndarray,
    c0: np.ndarray,
    r2: np.ndarray,
    prior: np.ndarray,
    bounds: GrowBounds,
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

    Returns
    -------
    (H, W) bool, a superset of ``seeds``.
    """
    seeds = np.asarray(seeds, bool)
    if not seeds.any():
        return seeds.copy()
    gate = np.asarray(prior) > np.float32(bounds.prior_min)
    with np.errstate(invalid="ignore"):
        coherent = (
            gate
            & (np.abs(np.asarray(c0)) > np.float32(bounds.c0_min))
            & (np.asarray(r2) > np.float32(bounds.r2_min))
        )
    allowed = (coherent & ~crossing_mask(gate, seeds, bounds.crossing)) | seeds
    n, labels = cv2.connectedComponents(allowed.astype(np.uint8), connectivity=8)
    keep = np.zeros(n, bool)
    keep[labels[seeds]] = True
    keep[0] = False
    return keep[labels]


def grow_masks(
    seeds: np.ndarray, c0: np.ndarray, r2: np.ndarray, prior: np.ndarray, bounds: GrowBounds
) -> np.ndarray:
    """:func:`grow_seeds` of every action of (A, H, W) stacks; returns (A, H, W) bool."""
    return np.stack(
        [grow_seeds(s, c, r, prior, bounds) for s, c, r in zip(seeds, c0, r2, strict=True)]
    )
