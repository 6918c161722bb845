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
from cablekit.multiview.choices import MASK_SOURCES

#: Widest cable a view's mask may show, as a fraction of the image's shorter side.
MAX_WIDTH_FRACTION = 0.25
#: Longest cable a view's mask may show, in cable widths (its area over its width squared).
MAX_LENGTH_WIDTHS = 3000.0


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


def cable_mask_problem(mask: np.ndarray) -> str | None:
    """Why ``mask`` cannot be one cable's mask, or None; bounds the 2D model's work.

    The 2D model's cost grows with the cable's width (cross-sections) and with
    its length in widths (superpixels), so a mask that covers most of the image,
    a blob wider than :data:`MAX_WIDTH_FRACTION` of the image's shorter side or
    a speckle longer than :data:`MAX_LENGTH_WIDTHS` widths is refused instead of
    taking minutes and gigabytes.

    Parameters
    ----------
    mask : (H, W) bool array
    """
    from cablekit.detect.mask import largest_component
    from cablekit.detect.superpixels import cable_width

    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return None  # the 2D model reports an empty mask itself
    cover = float(mask.mean())
    if cover > 0.5:
        return f"it covers {cover:.0%} of the image, a cable mask covers a thin band"
    largest = largest_component(mask)
    width = cable_width(largest)
    widest = MAX_WIDTH_FRACTION * min(mask.shape)
    if width > widest:
        return f"its largest region is {width:.0f} px wide, wider than a cable ({widest:.0f} px)"
    length = largest.sum() / width**2
    if length > MAX_LENGTH_WIDTHS:
        return (
            f"its largest region is {length:.0f} widths long ({width:.0f} px wide): "
            "speckle, not a cable"
        )
    return None
