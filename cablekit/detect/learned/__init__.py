"""Learned cable masks from one image: the shipped ONNX model, run with onnxruntime.

:func:`cable_probability` gives an ``(H, W)`` float32 map in [0, 1] at the
input's size, :func:`cable_mask` thresholds it, :func:`mask_scores` scores a
mask against the truth (IoU, precision, recall, boundary distance in px).
"""

from cablekit.detect.learned.model import (
    MODEL_FILE,
    CableMaskModel,
    InferenceConfig,
    cable_mask,
    cable_probability,
    shipped_model,
)
from cablekit.detect.learned.overlay import mask_overlay
from cablekit.detect.learned.scores import MaskScores, boundary_distance, mask_scores, pooled_iou

__all__ = [
    "MODEL_FILE",
    "CableMaskModel",
    "InferenceConfig",
    "MaskScores",
    "boundary_distance",
    "cable_mask",
    "cable_probability",
    "mask_overlay",
    "mask_scores",
    "pooled_iou",
    "shipped_model",
]
