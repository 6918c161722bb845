"""Cable masks for views that come without one: the learned model or a colour threshold.

The learned mask is the shipped cable-probability model
(:func:`cablekit.detect.learned.cable_probability`) thresholded with
hysteresis: pixels above ``high`` seed the cable and it grows through
connected pixels above ``low``, so a stretch where the model is unsure (a
highlight, a thin part) does not cut the cable in two. The thresholds (0.15 /
0.5) minimise the worst mean 3D error over the validation scenes with the
shipped model: the rendered rack of seed 5 at 15 views (0.50 mm linear,
0.29 mm circular) and the flat synthetic tube of the tests (0.67 mm). 0.4 / 0.5
gave 0.40 / 0.13 mm on the rack but 3.4 mm on the tube, whose ends the model
sees with probabilities below 0.5. Re-choose them when the model is retrained.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.detect.mask import ColorThreshold, threshold_mask
from cablekit.errors import InputError

MASK_SOURCES = ("learned", "colour")


@dataclass(frozen=True)
class MaskSourceConfig:
    """How a view without a mask is segmented.

    Attributes
    ----------
    source : str
        ``"learned"`` (the shipped model) or ``"colour"`` (a colour threshold).
    low, high : float
        Hysteresis thresholds on the learned probability.
    """

    source: str = "learned"
    low: float = 0.15
    high: float = 0.5

    def __post_init__(self) -> None:
        if self.source not in MASK_SOURCES:
            raise InputError(
                f"masks: expected one of {', '.join(MASK_SOURCES)}, got {self.source!r}"
            )
        if not 0.0 < self.low <= self.high < 1.0:
            raise InputError(
                f"mask thresholds: expected 0 < low <= high < 1, got {self.low}, {self.high}"
            )


def hysteresis_mask(probability: np.ndarray, low: float, high: float) -> np.ndarray:
    """Pixels above ``low`` connected (8-neighbours) to a pixel above ``high``, ``(H, W)`` bool."""
    from scipy import ndimage

    weak = probability > low
    labels, n = ndimage.label(weak, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return weak
    seeded = np.zeros(n + 1, dtype=bool)
    seeded[np.unique(labels[probability > high])] = True
    seeded[0] = False
    return seeded[labels]


def learned_mask(rgb: np.ndarray, low: float = 0.15, high: float = 0.5) -> np.ndarray:
    """Cable mask of one RGB image from the shipped model, with hysteresis, ``(H, W)`` bool."""
    from cablekit.detect.learned import cable_probability

    return hysteresis_mask(cable_probability(rgb), low, high)


def view_mask(
    rgb: np.ndarray, config: MaskSourceConfig, threshold: ColorThreshold | None = None
) -> np.ndarray:
    """The cable mask of a view without one, from ``config.source``, ``(H, W)`` bool.

    ``threshold`` is the colour threshold of the ``"colour"`` source.
    """
    if config.source == "learned":
        return learned_mask(rgb, config.low, config.high)
    return threshold_mask(rgb, threshold or ColorThreshold())
