"""From masks in calibrated views to the 3D cable: detection per view, then the shape.

:func:`detect_views` builds the 2D cable model of every view (Sec. II of the
multi-view paper) and :func:`reconstruct` runs the whole method: detection,
correspondence, triangulation, 3D spline, reprojection and grasp (Sec. III),
plus the check against views held out of the estimate (Fig. 5).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cablekit.camera import Camera
from cablekit.detect.mask import ColorThreshold
from cablekit.detect.model import CableModel2D, CableModelConfig, cable_model_2d
from cablekit.errors import InputError
from cablekit.multiview.correspondence import View
from cablekit.multiview.masks import MaskSourceConfig, cable_mask_problem, view_mask
from cablekit.multiview.reprojection import curve_distances
from cablekit.multiview.selfcheck import SelfCheck, SelfCheckConfig, self_check
from cablekit.multiview.shape import ShapeConfig, ShapeEstimate, estimate_shape


@dataclass(frozen=True)
class ReconstructionConfig:
    """Settings of :func:`reconstruct`.

    Attributes
    ----------
    shape : ShapeConfig
        Correspondence, samples, control points, rejection.
    model : CableModelConfig
        2D cable model per view.
    threshold : ColorThreshold
        Colour threshold for views without a mask (with ``masks.source == "colour"``).
    masks : MaskSourceConfig
        How views without a mask are segmented (default: the learned model).
    check_samples : int
        Points of the 3D spline projected into the held-out views.
    check : SelfCheckConfig
        Thresholds of the self-check.
    """

    shape: ShapeConfig = field(default_factory=ShapeConfig)
    model: CableModelConfig = field(default_factory=CableModelConfig)
    threshold: ColorThreshold = field(default_factory=ColorThreshold)
    masks: MaskSourceConfig = field(default_factory=MaskSourceConfig)
    check_samples: int = 200
    check: SelfCheckConfig = field(default_factory=SelfCheckConfig)


@dataclass(frozen=True)
class Reconstruction:
    """Result of :func:`reconstruct`.

    Attributes
    ----------
    estimate : ShapeEstimate
        The 3D shape from the views used.
    models : list of CableModel2D
        2D model of every view (used and held out), in input order.
    used_views : (n_used,) int array
        Input indices of the views the estimate is built from.
    held_out_views : (n_held,) int array
        Input indices of the views kept for checking.
    held_out_errors : list of (check_samples,) float arrays
        Distance in pixels from the projected 3D spline to the held-out view's 2D curve.
    check : SelfCheck
        Agreement of the 3D curve with the views used (coverage, chamfer, confidence).
    """

    estimate: ShapeEstimate
    models: list[CableModel2D]
    used_views: np.ndarray
    held_out_views: np.ndarray
    held_out_errors: list[np.ndarray]
    check: SelfCheck | None = None


def fill_masks(
    images: list[np.ndarray | None],
    masks: list[np.ndarray | None],
    config: ReconstructionConfig | None = None,
) -> list[np.ndarray]:
    """Every view's cable mask: the given one, else from ``config.masks`` (learned or colour).

    Parameters
    ----------
    images : list of (H, W, 3) uint8 arrays or None
        RGB images (needed where the mask is None).
    masks : list of (H, W) bool arrays or None
    config : ReconstructionConfig, optional
    """
    cfg = config or ReconstructionConfig()
    if len(images) != len(masks):
        raise InputError(
            f"images, masks: expected equal lengths, got {len(images)} and {len(masks)}"
        )
    out = []
    for i, (image, mask) in enumerate(zip(images, masks, strict=True)):
        if mask is None:
            if image is None:
                raise InputError(f"view {i}: needs a mask or an image")
            mask = view_mask(image, cfg.masks, cfg.threshold)
        out.append(np.asarray(mask, dtype=bool))
    return out


def detect_views(
    images: list[np.ndarray | None],
    masks: list[np.ndarray | None],
    config: ReconstructionConfig | None = None,
) -> list[CableModel2D]:
    """2D cable model of every view, from its mask or, lacking one, the learned model / colour.

    Parameters
    ----------
    images : list of (H, W, 3) uint8 arrays or None
        RGB images (needed where the mask is None).
    masks : list of (H, W) bool arrays or None
    config : ReconstructionConfig, optional
    """
    cfg = config or ReconstructionConfig()
    models = []
    for i, mask in enumerate(fill_masks(images, masks, cfg)):
        problem = cable_mask_problem(mask)
        if problem is not None:
            given = masks[i] is not None
            raise InputError(
                f"view {i}: {'mask' if given else cfg.masks.source + ' mask'}: {problem}"
            )
        try:
            models.append(cable_model_2d(mask, cfg.model))
        except InputError as exc:
            raise InputError(f"view {i}: {exc}") from None
    return models


def reconstruct(
    cameras: list[Camera],
    models: list[CableModel2D],
    held_out: np.ndarray | None = None,
    config: ReconstructionConfig | None = None,
    masks: list[np.ndarray | None] | None = None,
) -> Reconstruction:
    """3D cable shape from 2D cable models in calibrated views (Sec. III).

    Parameters
    ----------
    cameras : list of n Camera
        With poses, in trajectory order.
    models : list of n CableModel2D
    held_out : (n,) bool array, optional
        Views not used for the estimate, only to check it.
    config : ReconstructionConfig, optional
    masks : list of n (H, W) bool arrays or None, optional
        The cable masks as given (every component), for the self-check's
        coverage; default: the models' cleaned masks.
    """
    cfg = config or ReconstructionConfig()
    if len(cameras) != len(models):
        raise InputError(
            f"cameras, models: expected equal lengths, got {len(cameras)} and {len(models)}"
        )
    held = np.zeros(len(cameras), dtype=bool) if held_out is None else np.asarray(held_out, bool)
    used = np.flatnonzero(~held)
    views = [View(cameras[i], models[i].curve, models[i].gaps, models[i].width) for i in used]
    estimate = estimate_shape(views, cfg.shape)
    points = estimate.spline.sample(cfg.check_samples)
    checks = [
        curve_distances(cameras[i], points, models[i].curve.sample(2000))
        for i in np.flatnonzero(held)
    ]
    oriented = used if estimate.views_oriented is None else used[estimate.views_oriented]
    given = masks if masks is not None else [m.mask for m in models]
    check = self_check(
        [cameras[i] for i in oriented],
        oriented.tolist(),
        estimate.spline,
        [models[i].curve.sample(400) for i in oriented],
        [given[i] for i in oriented],
        cfg.check,
        gaps=[(models[i].gaps, models[i].width) for i in oriented],
    )
    return Reconstruction(estimate, models, used, np.flatnonzero(held), checks, check)
