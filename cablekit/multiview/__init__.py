"""Multi-view 3D cable shape from a wrist camera (Sec. III of the multi-view paper).

Trajectories (linear, circular; SLERP), rays and batched nearest-point
triangulation (Eq. 2-5), the 3D B-spline (Eq. 6), reprojection error
(Eq. 7-9), correspondence (the paper's same parameters, or epipolar matching
with 2 px rejection), the grasp at ``u = 0.5``, and :func:`reconstruct`, which
runs them all on the 2D cable models of :mod:`cablekit.detect`.
"""

from cablekit.multiview.correspondence import (
    EpipolarConfig,
    View,
    epipolar_correspondences,
    same_parameter_correspondences,
)
from cablekit.multiview.grasp import SplineGrasp, grasp_from_spline
from cablekit.multiview.metrics import ShapeError, shape_error
from cablekit.multiview.pipeline import (
    Reconstruction,
    ReconstructionConfig,
    detect_views,
    reconstruct,
)
from cablekit.multiview.reprojection import (
    ReprojectionSummary,
    project_points,
    reprojection_errors,
    summarize_errors,
)
from cablekit.multiview.shape import ShapeConfig, ShapeEstimate, estimate_shape
from cablekit.multiview.trajectory import (
    CircularTrajectory,
    LinearTrajectory,
    interpolate_poses,
    look_at,
    slerp,
)
from cablekit.multiview.triangulate import nearest_points, view_rays

__all__ = [
    "CircularTrajectory",
    "EpipolarConfig",
    "LinearTrajectory",
    "Reconstruction",
    "ReconstructionConfig",
    "ReprojectionSummary",
    "ShapeConfig",
    "ShapeError",
    "ShapeEstimate",
    "SplineGrasp",
    "View",
    "detect_views",
    "epipolar_correspondences",
    "estimate_shape",
    "grasp_from_spline",
    "interpolate_poses",
    "look_at",
    "nearest_points",
    "project_points",
    "reconstruct",
    "reprojection_errors",
    "same_parameter_correspondences",
    "shape_error",
    "slerp",
    "summarize_errors",
    "view_rays",
]
