"""2D cable detection and modelling per image (Sec. II of the multi-view paper).

mask (ground truth, colour threshold) -> MaskSLIC superpixels -> region
adjacency graph with centroids -> terminals and ordered walk -> 2D B-spline,
refined onto the middle of the mask. :class:`BSplineCurve` is the curve type
of both the 2D and the 3D cable models.
"""

from cablekit.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "cable_instances": (
            "Cable",
            "CableInstances",
            "Crossing",
            "InstancesConfig",
            "RejectedPiece",
            "instances",
        ),
        "mask": (
            "ColorThreshold",
            "MaskCleanup",
            "clean_mask",
            "threshold_mask",
        ),
        "model": (
            "CableModel2D",
            "CableModelConfig",
            "cable_model_2d",
        ),
        "spline": (
            "BSplineCurve",
            "fit_bspline",
        ),
        "superpixels": (
            "RegionAdjacencyGraph",
            "SuperpixelConfig",
            "mask_superpixels",
            "region_adjacency_graph",
        ),
        "walk": (
            "ordered_walk",
            "terminals",
        ),
    },
)
