"""Regional fallback of the fused method: where the prior misses what the motion shows
(not in paper 000).

The cable prior gates MCor (``mcor_prior``) to remove the band of background
beside the moved cable into which a CPU flow (DIS) bleeds the cable's motion.
The band lies along a cable the prior sees. On an image unlike the prior
model's training images (a striped cable, an odd board, a real photo) the
prior can miss the grasped cable itself: the gate then removes the cable, and
growing, which follows the prior, cannot bring it back. Falling back to MCor for
the whole image (:func:`cablekit.detect.prior.prior_keeps_mcor`) helps only
where the prior misses all of it.

The rule, per action:

1. **MCor's own mask** ``M``: ``|c0| > c0_min`` and ``R^2 > r2_min`` at MCor's
   validated thresholds (:data:`~cablekit.interactive.config.DIS_MCOR_THRESHOLDS`),
   so that a region kept is exactly what MCor alone segments there.
2. **Regions**: the 8-connected components of ``M``.
3. **The prior disagrees** with a region when it keeps (``P > prior_min``)
   less than ``kept_max`` of the region's pixels. A band DIS bleeds into is
   joined to the cable it lies beside, which the prior keeps, so its region
   keeps about MCor's precision; a stretch of cable the prior does not see
   keeps next to nothing.
4. **The motion evidence is strong** when the region has at least
   ``min_pixels`` pixels (a few specks say little either way).
5. Such a region's pixels of ``M`` are added to the fused mask **after
   growing**: they are not seeds, so growth, which runs along the prior and
   the seeds' colours, does not start from a region the prior does not see
   and cannot leak from it. Elsewhere the fused mask is unchanged: a region the
   prior keeps stays gated (its band removed), and a small region stays out.

Why these values (``FUSED_THRESHOLDS``: ``fallback_kept`` 0.35, ``fallback_pixels``
200), chosen on validation sequences only. Simulated (seeds 5150 and 0, 640x360):
the prior kept at least 0.45 of every region of 60 px or more, about the share of
the region on the grasped cable (the prior there is right), so shares up to 0.45
change no simulated validation result. Drawn (``tests/drawn_scenes.py``: striped,
banded, dotted cables on boards the model never saw; 960x540): in the regions of
200 px or more that lie mostly (>= 70 %) on the grasped cable and that the prior
misses in part (it keeps 0.2 less than the share on the cable, or less), it kept
0-0.40 (most under 0.26); in the regions that are mostly band
(< 60 % on the cable), 0.41-0.67. So the share must stay under 0.41: 0.35 leaves a
margin either side. Mean F_0.4 on the drawn validation sequences is flat for shares
0.25-0.4 (0.776-0.781) and sizes 100-400 px, and lower from 0.45; the size is the
middle of that range (a cable region of 200 px is ~30 px of a 6 px cable at
640x360). Figures in ``docs/results.md``, "Regional fallback".

A stretch of cable that the prior sees only in parts (dashes along a striped
cable) is joined into one region with the parts it sees, keeps more than the
share and stays gated: the rule restores a cable the prior misses over a whole
stretch, not one it misses stripe by stripe.

Cost: one labelling of ``M`` per action.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

import cv2
import numpy as np

from cablekit.errors import InputError


@dataclass(frozen=True)
class FallbackBounds:
    """Bounds of the regional fallback (module docstring).

    Parameters
    ----------
    kept_max : float
        A region falls back when the prior keeps less than this share of its
        pixels (in [0, 1]).
    min_pixels : float
        ... and it has at least this many pixels.
    c0_min, r2_min : float
        MCor's thresholds of the regions' mask ``M`` (``|c0|`` dimensionless,
        ``R^2`` in [0, 1]).
    prior_min : float
        The prior's gate (that of the method).
    """

    kept_max: float = 0.35
    min_pixels: float = 200.0
    c0_min: float = 0.155
    r2_min: float = 0.89
    prior_min: float = 0.35

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, int | float) or not np.isfinite(value) or value < 0:
                raise InputError(
                    f"fallback {f.name}: expected a finite non-negative number, got {value!r}"
                )
        for name in ("kept_max", "r2_min", "prior_min"):
            if getattr(self, name) > 1:
                raise InputError(
                    f"fallback {name}: expected a value in [0, 1], got {getattr(self, name)}"
                )


def fallback_from(values: Mapping[str, object]) -> FallbackBounds | None:
    """The fallback bounds named by ``fallback_*`` keys and ``prior_min`` (a threshold dict or
    :meth:`SegmentationConfig.to_dict`); None when ``fallback_kept`` is absent or None (no
    fallback). Missing keys take :class:`FallbackBounds`' defaults."""
    kept = values.get("fallback_kept")
    if kept is None:
        return None
    return FallbackBounds(
        kept,
        values.get("fallback_pixels", FallbackBounds.min_pixels),
        values.get("fallback_c0_min", FallbackBounds.c0_min),
        values.get("fallback_r2_min", FallbackBounds.r2_min),
        values["prior_min"],
    )


def disagreeing_regions(mask: np.ndarray, gate: np.ndarray, bounds: FallbackBounds) -> np.ndarray:
    """The pixels of ``mask`` in its regions that the prior disagrees with (steps 2-4).

    Parameters
    ----------
    mask : (H, W) bool
        MCor's mask ``M`` of one action.
    gate : (H, W) bool
        Where the prior keeps pixels (``P > prior_min``).
    bounds : FallbackBounds

    Returns
    -------
    (H, W) bool, a subset of ``mask``.
    """
    mask = np.asarray(mask, bool)
    out = np.zeros(mask.shape, bool)
    if not mask.any():
        return out
    n, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    inside = labels[mask]
    size = np.bincount(inside, minlength=n)
    kept = np.bincount(inside, weights=np.asarray(gate, bool)[mask], minlength=n)
    falls = (size >= bounds.min_pixels) & (kept < bounds.kept_max * size)
    falls[0] = False
    out[mask] = falls[inside]
    return out


def fallback_masks(
    c0: np.ndarray, r2: np.ndarray, prior: np.ndarray, bounds: FallbackBounds
) -> np.ndarray:
    """The pixels the fallback adds to each action's fused mask (module docstring).

    Parameters
    ----------
    c0, r2 : (A, H, W) or (H, W) float32
        MCor's slope and coefficient of determination per action (NaN: undefined).
    prior : (H, W) float32 in [0, 1]
    bounds : FallbackBounds

    Returns
    -------
    bool array of ``c0``'s shape.
    """
    from cablekit.interactive.result import mcor_masks, prior_gate

    masks = mcor_masks(c0, r2, bounds.c0_min, bounds.r2_min)
    gate = prior_gate(prior, bounds.prior_min)
    if masks.ndim == 2:
        return disagreeing_regions(masks, gate, bounds)
    return np.stack([disagreeing_regions(m, gate, bounds) for m in masks])
