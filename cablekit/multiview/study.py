"""Harder scenes for ``reconstruct study``: synthetic tubes the method was not tuned on.

Each scene is a tube capture (:mod:`cablekit.multiview.synthetic`): an S-bend,
a cable along the linear baseline (epipolar lines along the cable), a 3D loop
that crosses itself in the image, and an S-bend with a second cable crossing
above it (occluding part of it). A row reports the 3D error against the true
centre line, the share of the cable within 2 mm, whether the issue's target is
met (<= 1 mm and >= 95 % within 2 mm; <= 3 mm with 2 views) and what the
self-check said (flagged: confidence low, with a warning), so that a missed
target left unflagged shows.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cablekit.errors import CablekitError, InputError
from cablekit.multiview.metrics import shape_error
from cablekit.multiview.pipeline import ReconstructionConfig, detect_views, reconstruct
from cablekit.multiview.synthetic import (
    TubeCaptureConfig,
    occluder_curve,
    trajectory_poses,
    tube_capture,
    tube_curve,
)

#: scene name -> (curve family, with an occluding cable)
TUBE_SCENES = {
    "s_bend": ("s_bend", False),
    "baseline": ("baseline", False),
    "loop3d": ("loop3d", False),
    "crossing": ("s_bend", True),
}

#: A mask source maps the RGB views to cable masks (None = the rendered masks).
MaskSource = Callable[[list[np.ndarray]], list[np.ndarray]]


def meets_target(views: int, mean_mm: float, within_2mm: float) -> bool:
    """The issue's target: <= 1 mm mean and >= 95 % within 2 mm; <= 3 mm mean with 2 views."""
    if views <= 2:
        return bool(mean_mm <= 3.0)
    return bool(mean_mm <= 1.0 and within_2mm >= 0.95)


def tube_scene_row(
    scene: str,
    trajectory: str,
    views: int,
    seed: int,
    config: ReconstructionConfig | None = None,
    masks: MaskSource | None = None,
) -> dict:
    """Render one tube scene, reconstruct it and score it against its centre line.

    Parameters
    ----------
    scene : str
        One of :data:`TUBE_SCENES`.
    trajectory : str
        ``"linear"`` (baseline along the cable) or ``"circular"``.
    views : int
        Number of views.
    seed : int
        Seed of the curve (and occluder).
    config : ReconstructionConfig, optional
    masks : MaskSource, optional
        Mask model run on the RGB views instead of the rendered masks.

    Returns
    -------
    dict
        ``scene, trajectory, views, mean_3d_mm, within_2mm, meets_target,
        confidence, flagged, warnings`` (``error`` when the reconstruction
        refused the input).
    """
    if scene not in TUBE_SCENES:
        raise InputError(f"scene: expected one of {', '.join(TUBE_SCENES)}, got {scene!r}")
    kind, crossing = TUBE_SCENES[scene]
    rng = np.random.default_rng(seed)
    curve = tube_curve(kind, rng)
    occluder = occluder_curve(curve, rng) if crossing else None
    cap = tube_capture(curve, trajectory_poses(trajectory, views), TubeCaptureConfig(), occluder)
    given = cap.masks if masks is None else masks(cap.images)
    row: dict = {"scene": scene, "trajectory": trajectory, "views": views, "seed": seed}
    try:
        models = detect_views(cap.images, given, config)
        result = reconstruct(cap.cameras, models, None, config, given)
    except CablekitError as exc:
        row.update(
            mean_3d_mm=float("nan"),
            within_2mm=0.0,
            meets_target=False,
            confidence="low",
            flagged=True,
            warnings=[str(exc)],
            error=str(exc),
        )
        return row
    err = shape_error(result.estimate.spline, curve, tolerance=0.002)
    check = result.check
    row.update(
        mean_3d_mm=1e3 * err.mean,
        within_2mm=err.coverage,
        meets_target=meets_target(views, 1e3 * err.mean, err.coverage),
        confidence=check.confidence,
        flagged=check.confidence == "low",
        warnings=list(check.warnings),
    )
    return row
