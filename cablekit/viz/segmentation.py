"""Rerun view of a segmentation result folder (``cablekit segment --out``).

Entities (static)::

    segmentation/overlay                 the image of overlay.png (no title, legend), if any
    segmentation/target                  the target image, when the sequence is given
    segmentation/votes                   V(p), class id = vote count
    segmentation/action_AA/mask          M_a of the stored method
    segmentation/action_AA/c0            |c0| (MCor slope), colour-mapped
    segmentation/action_AA/r2            R^2 of the fit, colour-mapped on [0, 1]
    segmentation/action_AA/flow_std      flow standard deviation (no-gripper ablation)
    segmentation/action_AA/mseg_count    MSeg moving-frame count
    segmentation/summary                 method, flow, thresholds, pixel counts (text)
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from cablekit.interactive.display import picture_image
from cablekit.interactive.result_folder import (
    OVERLAY_FILE,
    read_action_masks,
    read_result_json,
    read_segmentation_result,
)
from cablekit.io.images import read_image_rgb
from cablekit.sequence import Sequence
from cablekit.viz.recording import colormap, rerun


def _upper(values: np.ndarray) -> float:
    finite = np.abs(values[np.isfinite(values)])
    return float(np.percentile(finite, 99)) if finite.size else 1.0


def float_images(action: Any) -> dict[str, np.ndarray]:
    """The colour-mapped float images of one action: |c0|, R^2, flow std, MSeg count."""
    c0 = np.abs(action.c0)
    return {
        "c0": colormap(c0, 0.0, _upper(c0), "magma"),
        "r2": colormap(action.r2, 0.0, 1.0, "viridis"),
        "flow_std": colormap(action.flow_std, 0.0, _upper(action.flow_std), "magma"),
        "mseg_count": colormap(action.mseg_count, 0.0, max(float(action.n_samples), 1.0), "viridis"),
    }


def log_segmentation(rec: Any, directory: Path, sequence: Sequence | None = None) -> None:
    """Log a segmentation result folder (see the module docstring for the entities)."""
    rr = rerun()
    directory = Path(directory)
    doc = read_result_json(directory)
    result = read_segmentation_result(directory)
    masks = read_action_masks(directory)
    overlay = directory / OVERLAY_FILE
    if overlay.is_file():
        image = picture_image(read_image_rgb(overlay), masks[0].shape) if masks else None
        if image is not None:
            rec.log("segmentation/overlay", rr.Image(image), static=True)
    if sequence is not None:
        rec.log("segmentation/target", rr.Image(sequence.target_frame().rgb), static=True)
    votes = np.zeros(masks[0].shape, np.uint16) if masks else None
    for action, mask in zip(result.actions, masks, strict=True):
        base = f"segmentation/action_{action.action:02d}"
        rec.log(f"{base}/mask", rr.SegmentationImage(mask.astype(np.uint8)), static=True)
        for name, image in float_images(action).items():
            rec.log(f"{base}/{name}", rr.Image(image), static=True)
        votes += mask
    if votes is not None:
        rec.log("segmentation/votes", rr.SegmentationImage(votes), static=True)
    summary = {k: doc.get(k) for k in ("sequence", "method", "flow", "depth_mode", "votes")}
    summary["actions"] = [
        {k: a.get(k) for k in ("action", "n_samples", "mask_pixels")} for a in doc["actions"]
    ]
    summary["parameters"] = doc.get("parameters")
    text = "```json\n" + json.dumps(summary, indent=1) + "\n```"
    rec.log("segmentation/summary", rr.TextDocument(text, media_type="text/markdown"), static=True)
