"""cablekit.grasp: grasp-segment pose, grasp sampling (Algorithm 1) and multi-grasp analysis.

Paper 000 (MCor), Sec. III, III-C and V-B.
"""

from cablekit.grasp.analysis import (
    CableSpline,
    CableSplineConfig,
    ProposalCategory,
    ProposalCounts,
    cable_spline,
    categorize_proposal,
    count_categories,
    end_error,
    endpoints_match,
    fit_spline_2d,
    instance_labels,
    mask_endpoints,
    ordered_centerline,
    principal_path,
    segment_label,
)
from cablekit.grasp.overlay import draw_multigrasp
from cablekit.grasp.pose import (
    SegmentPose,
    SegmentPoseConfig,
    axis_angle_to_image_plane,
    geometric_median,
    pose_from_points,
    principal_axis,
    segment_points,
    segment_pose,
)
from cablekit.grasp.sampler import (
    GraspProposal,
    GraspSampler,
    GraspSamplerConfig,
    SamplerStats,
    pixels_by_grasp_distance,
    sample_grasps,
    segment_eccentricity,
)

__all__ = [
    "CableSpline",
    "CableSplineConfig",
    "GraspProposal",
    "GraspSampler",
    "GraspSamplerConfig",
    "ProposalCategory",
    "ProposalCounts",
    "SamplerStats",
    "SegmentPose",
    "SegmentPoseConfig",
    "axis_angle_to_image_plane",
    "cable_spline",
    "categorize_proposal",
    "count_categories",
    "draw_multigrasp",
    "end_error",
    "endpoints_match",
    "fit_spline_2d",
    "geometric_median",
    "instance_labels",
    "mask_endpoints",
    "ordered_centerline",
    "pixels_by_grasp_distance",
    "pose_from_points",
    "principal_axis",
    "principal_path",
    "sample_grasps",
    "segment_eccentricity",
    "segment_label",
    "segment_points",
    "segment_pose",
]
