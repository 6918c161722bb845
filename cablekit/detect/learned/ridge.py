"""Classical baseline for the learned mask: scikit-image ridge filters plus a threshold.

Sato or Frangi tube filters respond to both dark and bright curvilinear
structures (``black_ridges`` both ways, the larger response kept); a pixel is
"cable" where the response exceeds a threshold chosen on validation images.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from skimage import filters

from cablekit.detect.learned.model import as_rgb_float
from cablekit.errors import InputError


@dataclass(frozen=True)
class RidgeConfig:
    """Filter (``sato`` or ``frangi``) and its scales in pixels."""

    method: str = "sato"
    sigmas: tuple[float, ...] = (1.0, 2.0, 4.0)


def ridge_response(rgb: np.ndarray, config: RidgeConfig | None = None) -> np.ndarray:
    """Tube-filter response of the grey image, ``(H, W)`` float32 (dark and bright ridges)."""
    config = config or RidgeConfig()
    if config.method not in ("sato", "frangi"):
        raise InputError(f"ridge method: expected sato or frangi, got {config.method!r}")
    grey = as_rgb_float(rgb).mean(axis=2)
    f = filters.sato if config.method == "sato" else filters.frangi
    kwargs = {"sigmas": config.sigmas, "mode": "reflect"}
    dark = f(grey, black_ridges=True, **kwargs)
    bright = f(grey, black_ridges=False, **kwargs)
    return np.maximum(dark, bright).astype(np.float32)
