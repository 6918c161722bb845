"""``cablekit reconstruct INPUT_DIR``: reconstruct a multi-view capture and write its folder.

:func:`reconstruct_capture` fills in the masks of views without one (the
learned model by default, or the colour threshold of ``cameras.json``),
reconstructs with the chosen correspondence and with the other one, and
builds the report; :func:`write_reconstruction` writes ``reconstruction.json``,
``spline.json``, ``centerline.ply`` and the figures under a temporary name.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from cablekit.detect.mask import ColorThreshold
from cablekit.errors import CablekitError, InputError
from cablekit.io import output_folder, write_json
from cablekit.io.multiview import RESULT_FILE, MultiviewCapture, write_ply_polyline
from cablekit.multiview.pipeline import (
    Reconstruction,
    ReconstructionConfig,
    detect_views,
    fill_masks,
    reconstruct,
)
from cablekit.multiview.report import other_method, reconstruction_report, settings_dict


@dataclass(frozen=True)
class CaptureReconstruction:
    """What :func:`reconstruct_capture` found.

    Attributes
    ----------
    result : Reconstruction
        With the chosen correspondence.
    alternative : Reconstruction or None
        With the other one (None when it failed).
    report : dict
        The content of ``reconstruction.json``.
    """

    result: Reconstruction
    alternative: Reconstruction | None
    report: dict


def capture_config(capture: MultiviewCapture, config: ReconstructionConfig) -> ReconstructionConfig:
    """The settings with the capture's colour threshold; colour masks need ``cable_color``."""
    if capture.cable_color is not None:
        config = replace(
            config, threshold=ColorThreshold(capture.cable_color, capture.color_tolerance)
        )
    needs = any(m is None for m in capture.masks)
    if needs and config.masks.source == "colour" and capture.cable_color is None:
        raise InputError("--masks colour: views without a mask need 'cable_color' in cameras.json")
    return config


def reconstruct_capture(
    capture: MultiviewCapture, config: ReconstructionConfig, source: str = ""
) -> CaptureReconstruction:
    """Reconstruct a capture with both correspondences and build its report.

    Parameters
    ----------
    capture : MultiviewCapture
    config : ReconstructionConfig
    source : str
        Where the capture came from (the report's ``input``).
    """
    config = capture_config(capture, config)
    masks = fill_masks(capture.images, capture.masks, config)
    models = detect_views([None] * len(masks), masks, config)
    result = reconstruct(capture.cameras, models, capture.held_out, config, masks)
    other = other_method(config)
    try:
        alternative = reconstruct(capture.cameras, models, capture.held_out, other, masks)
        alt = reconstruction_report(alternative, capture.ground_truth)
    except CablekitError as exc:
        alternative = None
        alt = {"correspondence": other.shape.correspondence, "error": str(exc)}
    report = {
        "input": source,
        "settings": settings_dict(config),
        "masks_computed": [int(i) for i, m in enumerate(capture.masks) if m is None],
        "views_reduced_from": {str(i): list(size) for i, size in capture.reduced.items()},
        **reconstruction_report(result, capture.ground_truth),
        "alternative": alt,
    }
    return CaptureReconstruction(result, alternative, report)


def figure_view(capture: MultiviewCapture) -> int:
    """The view drawn in the reprojection figure: the first held-out one, else the last."""
    held = np.flatnonzero(capture.held_out)
    return int(held[0]) if held.size else len(capture.cameras) - 1


def write_reconstruction(
    out: Path, capture: MultiviewCapture, found: CaptureReconstruction, figures: bool
) -> None:
    """The reconstruction folder ``out`` (replacing an earlier one of cablekit's only)."""
    from cablekit.evaluate.multiview_figures import plot_reprojection, plot_shape

    result = found.result
    with output_folder(out, "reconstruction") as tmp:
        write_json(tmp / "spline.json", result.estimate.spline.to_dict())
        write_ply_polyline(tmp / "centerline.ply", result.estimate.spline.sample(200))
        if figures:
            plot_shape(tmp / "shape.png", result, capture.ground_truth)
            view = figure_view(capture)
            methods = {
                r.estimate.correspondence: r for r in (result, found.alternative) if r is not None
            }
            plot_reprojection(
                tmp / "reprojection.png",
                capture.images[view],
                capture.cameras[view],
                result,
                methods,
                view,
            )
        write_json(tmp / RESULT_FILE, found.report)
