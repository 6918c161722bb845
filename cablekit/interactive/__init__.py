"""Interactive cable segmentation: MSeg, MCor, the no-gripper ablation, votes, streaming.

The MCor paper (Holesovsky et al., RA-L 2025), Sec. III-A/B, Tables II, III, VI:

* :class:`SegmentationConfig` - every threshold (Table II, Table III rows via ``from_beta``);
* :class:`ActionAccumulator` - exact per-pixel moments of one action (Eq. 1-4), with
  optional per-sample validity (:func:`arm_invalid_mask`: samples where the robot arm
  covers a pixel are excluded; ``SegmentationConfig.use_arm_masks``);
* :class:`ActionResult` - c0, c1, R^2, flow-std and MSeg count images of one action;
  :func:`mcor_mask`, :func:`mseg_mask`, :func:`flowstd_mask` threshold them cheaply;
* :func:`vote_image`, :func:`union`, :func:`intersection`, :class:`VoteAccumulator`;
* :class:`SegmentationSession` - the two-stage streaming pipeline (flow || correlation);
  :func:`segment_sequence` runs it on a whole :class:`~cablekit.sequence.Sequence`;
* :class:`OnlineSegmentationSession` - the same, each frame flowed as it arrives against its
  action's first image, the target mapped in afterwards (:mod:`~cablekit.interactive.online`);
  :func:`replay_sequence` feeds it a recorded sequence at its recorded times
  (:mod:`~cablekit.interactive.replay`).
"""

from cablekit.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "accumulator": (
            "ActionAccumulator",
            "arm_invalid_mask",
            "moving_pixels",
        ),
        "config": (
            "DIS_MCOR_THRESHOLDS",
            "FUSED_THRESHOLDS",
            "METHODS",
            "PAPER_METHODS",
            "PHOTOMETRIC_MAX",
            "PRIOR_METHODS",
            "SEGMENT_DEFAULT",
            "TABLE_III",
            "SegmentationConfig",
        ),
        "depth": (
            "DEPTH_MODES",
            "MetricDepth",
            "metric_depth_for",
        ),
        "moments": (
            "ActionMoments",
            "SampleSums",
            "finalize_moments",
            "linear_fit",
            "principal_flow_direction",
            "project_moments",
        ),
        "online": (
            "OnlineSegmentationSession",
            "OnlineTimings",
            "StageOneProgress",
            "segment_sequence_online",
        ),
        "pipeline": (
            "SegmentationSession",
            "SessionOptions",
            "segment_sequence",
        ),
        "replay": (
            "ActionReplay",
            "Delivery",
            "MonotonicClock",
            "ReplayConfig",
            "ReplayReport",
            "replay_sequence",
        ),
        "result": (
            "ActionResult",
            "SegmentationResult",
            "StageTimings",
            "VoteAccumulator",
            "action_mask",
            "flowstd_mask",
            "intersection",
            "mcor_mask",
            "mseg_mask",
            "multi_grasp_votes",
            "union",
            "vote_image",
            "vote_overlay",
        ),
    },
)
