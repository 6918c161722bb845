"""2D cable detection and modelling per image (Sec. II of the multi-view paper).

mask (ground truth, colour threshold) -> MaskSLIC superpixels -> region
adjacency graph with centroids -> terminals and ordered walk -> 2D B-spline,
refined onto the middle of the mask. :class:`BSplineCurve` is the curve type
of both the 2D and the 3D cable models.
"""

from cablekit.detect.mask import ColorThreshold, MaskCleanup, clean_mask, threshold_mask
from cablekit.detect.model import CableModel2D, CableModelConfig, cable_model_2d
from cablekit.detect.spline import BSplineCurve, fit_bspline
from cablekit.detect.superpixels import (
    RegionAdjacencyGraph,
    SuperpixelConfig,
    mask_superpixels,
    region_adjacency_graph,
)
from cablekit.detect.walk import ordered_walk, terminals

__all__ = [
    "BSplineCurve",
    "CableModel2D",
    "CableModelConfig",
    "ColorThreshold",
    "MaskCleanup",
    "RegionAdjacencyGraph",
    "SuperpixelConfig",
    "cable_model_2d",
    "clean_mask",
    "fit_bspline",
    "mask_superpixels",
    "ordered_walk",
    "region_adjacency_graph",
    "terminals",
    "threshold_mask",
]
