"""cablekit.grasp: grasp-segment pose, grasp sampling (Algorithm 1) and multi-grasp analysis.

Paper 000 (MCor), Sec. III, III-C and V-B.
"""

from cablekit.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "analysis": (
            "CableSpline",
            "CableSplineConfig",
            "ProposalCategory",
            "ProposalCounts",
            "cable_spline",
            "categorize_proposal",
            "count_categories",
            "end_error",
            "endpoints_match",
            "fit_spline_2d",
            "instance_labels",
            "mask_endpoints",
            "ordered_centerline",
            "principal_path",
            "segment_label",
        ),
        "overlay": ("draw_multigrasp",),
        "pose": (
            "SegmentPose",
            "SegmentPoseConfig",
            "axis_angle_to_image_plane",
            "geometric_median",
            "pose_from_points",
            "principal_axis",
            "segment_points",
            "segment_pose",
        ),
        "sampler": (
            "GraspProposal",
            "GraspSampler",
            "GraspSamplerConfig",
            "SamplerStats",
            "pixels_by_grasp_distance",
            "sample_grasps",
            "segment_eccentricity",
        ),
    },
)
