"""Multi-view 3D cable shape from a wrist camera (Sec. III of the multi-view paper).

Trajectories (linear, circular; SLERP), rays and batched nearest-point
triangulation (Eq. 2-5), the 3D B-spline (Eq. 6), reprojection error
(Eq. 7-9), correspondence (the paper's same parameters, or epipolar matching
with 2 px rejection), the grasp at ``u = 0.5``, and :func:`reconstruct`, which
runs them all on the 2D cable models of :mod:`cablekit.detect`.
"""

from cablekit.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "correspondence": (
            "EpipolarConfig",
            "View",
            "epipolar_correspondences",
            "same_parameter_correspondences",
        ),
        "grasp": (
            "SplineGrasp",
            "grasp_from_spline",
        ),
        "metrics": (
            "ShapeError",
            "shape_error",
        ),
        "pipeline": (
            "Reconstruction",
            "ReconstructionConfig",
            "detect_views",
            "reconstruct",
        ),
        "reprojection": (
            "ReprojectionSummary",
            "project_points",
            "reprojection_errors",
            "summarize_errors",
        ),
        "shape": (
            "ShapeConfig",
            "ShapeEstimate",
            "estimate_shape",
        ),
        "trajectory": (
            "CircularTrajectory",
            "LinearTrajectory",
            "interpolate_poses",
            "look_at",
            "slerp",
        ),
        "triangulate": (
            "nearest_points",
            "view_rays",
        ),
    },
)
