"""The JSON report of a reconstruction (``reconstruction.json``) and the settings it names."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cablekit.multiview.metrics import shape_error
from cablekit.multiview.pipeline import Reconstruction, ReconstructionConfig
from cablekit.multiview.shape import CORRESPONDENCES


def settings_dict(config: ReconstructionConfig) -> dict:
    """The ``settings`` entry of ``reconstruction.json`` and ``study.json``."""
    return {
        "samples": config.shape.n_samples,
        "control_points": config.shape.n_control,
        "reject_px": config.shape.reject_px,
        "refine": config.shape.refine,
        "masks": config.masks.source,
    }


def other_method(config: ReconstructionConfig) -> ReconstructionConfig:
    """The same settings with the other correspondence (to report both)."""
    name = next(c for c in CORRESPONDENCES if c != config.shape.correspondence)
    return replace(config, shape=replace(config.shape, correspondence=name))


def reconstruction_report(result: Reconstruction, ground_truth: np.ndarray | None) -> dict:
    """JSON-ready description of a reconstruction: self-check, reprojection, views, grasp.

    Parameters
    ----------
    result : Reconstruction
    ground_truth : (M, 3) float array or None
        True centre line (metres); adds ``ground_truth`` (3D error, mm).
    """
    est = result.estimate
    oriented = (
        np.ones(len(result.used_views), bool) if est.views_oriented is None else est.views_oriented
    )
    out = {
        "correspondence": est.correspondence,
        "refined_from": est.refined_from,
        "self_check": result.check.to_dict() if result.check is not None else None,
        "views_not_oriented": result.used_views[~oriented].tolist(),
        "reprojection": est.summary.to_dict(),
        "views_used": result.used_views.tolist(),
        "views_rejected": result.used_views[~est.views_kept].tolist(),
        "observations_used": int(est.used.sum()),
        "observations_found": int(np.isfinite(est.observations).all(axis=2).sum()),
        "grasp": est.grasp.to_dict(),
        "spline_length_m": est.spline.length(),
        "held_out": [
            {
                "view": int(i),
                "mean_px": float(np.nanmean(e)) if np.isfinite(e).any() else None,
                "max_px": float(np.nanmax(e)) if np.isfinite(e).any() else None,
            }
            for i, e in zip(result.held_out_views, result.held_out_errors, strict=True)
        ],
    }
    if ground_truth is not None:
        out["ground_truth"] = shape_error(est.spline, ground_truth).to_dict()
    return out
