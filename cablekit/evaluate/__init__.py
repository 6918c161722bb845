"""Evaluation of interactive segmentation: the protocol of paper 000, Sec. V.

- :mod:`~cablekit.evaluate.metrics`: recall, precision, F-beta, IoU per sequence and their
  means; union / intersection of the actions; vote thresholds (undefined values: see there);
- :mod:`~cablekit.evaluate.scores`: the per-action float images of a sequence and the masks
  of MSeg, MCor and the no-gripper ablation;
- :mod:`~cablekit.evaluate.search`: exact, fast threshold search on the validation split
  (Table III);
- :mod:`~cablekit.evaluate.protocol`: test evaluation, Tables III, IV and VI analogues, and
  the latency after the target image of the offline and online orders;
- :mod:`~cablekit.evaluate.passive`: the Table V analogue, the cable instance nearest the
  grasp point (learned mask, simulator's cable masks) beside MCor;
- :mod:`~cablekit.evaluate.report`, :mod:`~cablekit.evaluate.figures`: report text and figures;
- :mod:`~cablekit.evaluate.multigrasp`: multi-grasp votes, Tables VII and VIII, Fig. 5 and 6;
- the runner, a library API: :func:`run_evaluation` with :class:`EvaluationOptions`
  (:mod:`~cablekit.evaluate.runner`), one order's segment / search / evaluate
  (:mod:`~cablekit.evaluate.orders`: offline and, with ``online``, online), the
  segmentation cache (:mod:`~cablekit.evaluate.cache`), the per-sequence jobs and their
  executor hook (:mod:`~cablekit.evaluate.jobs`), the report files
  (:mod:`~cablekit.evaluate.outputs`).
"""

from cablekit.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "cache": (
            "cache_dir",
            "cache_is_current",
            "evaluation_config",
        ),
        "jobs": (
            "SegmentTask",
            "local_executor",
            "segment_missing",
            "segment_one",
        ),
        "metrics": (
            "PAPER_BETAS",
            "Confusion",
            "SegmentationMetrics",
            "confusion",
            "intersection_mask",
            "mean_metrics",
            "metrics_from_confusion",
            "recall_precision_f_iou",
            "segmentation_metrics",
            "union_mask",
            "vote_threshold_confusions",
        ),
        "options": ("EvaluationOptions",),
        "orders": (
            "OrderResult",
            "TargetPriors",
            "evaluate_order",
        ),
        "passive": (
            "PassiveChoice",
            "TableVRow",
            "nearest_instance",
            "passive_segmentation",
            "table_v",
        ),
        "protocol": (
            "PAPER_TABLE_III",
            "PAPER_TABLE_IV",
            "LatencyRow",
            "SequenceEvaluation",
            "StageRuntime",
            "TableIVRow",
            "evaluate_sequence",
            "latency_after_target",
            "table_iii",
            "table_iv",
            "table_vi",
        ),
        "runner": (
            "EvaluationReport",
            "run_evaluation",
        ),
        "scores": (
            "METHODS",
            "SequenceScores",
            "method_masks",
        ),
        "search": (
            "GridCounts",
            "SearchGrids",
            "ThresholdChoice",
            "grid_counts",
            "search_thresholds",
            "search_with_counts",
        ),
    },
)
