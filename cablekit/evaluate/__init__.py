"""Evaluation of interactive segmentation: the protocol of paper 000, Sec. V.

- :mod:`~cablekit.evaluate.metrics`: recall, precision, F-beta, IoU per sequence and their
  means; union / intersection of the actions; vote thresholds (undefined values: see there);
- :mod:`~cablekit.evaluate.scores`: the per-action float images of a sequence and the masks
  of MSeg, MCor and the no-gripper ablation;
- :mod:`~cablekit.evaluate.search`: exact, fast threshold search on the validation split
  (Table III);
- :mod:`~cablekit.evaluate.protocol`: test evaluation, Tables III, IV and VI analogues;
- :mod:`~cablekit.evaluate.report`, :mod:`~cablekit.evaluate.figures`: report text and figures.
"""

from cablekit.evaluate.metrics import (
    PAPER_BETAS,
    Confusion,
    SegmentationMetrics,
    confusion,
    intersection_mask,
    mean_metrics,
    metrics_from_confusion,
    recall_precision_f_iou,
    segmentation_metrics,
    union_mask,
    vote_threshold_confusions,
)
from cablekit.evaluate.protocol import (
    PAPER_TABLE_III,
    PAPER_TABLE_IV,
    SequenceEvaluation,
    StageRuntime,
    TableIVRow,
    evaluate_sequence,
    table_iii,
    table_iv,
    table_vi,
)
from cablekit.evaluate.scores import METHODS, SequenceScores, method_masks
from cablekit.evaluate.search import (
    GridCounts,
    SearchGrids,
    ThresholdChoice,
    grid_counts,
    search_thresholds,
    search_with_counts,
)

__all__ = [
    "METHODS",
    "PAPER_BETAS",
    "PAPER_TABLE_III",
    "PAPER_TABLE_IV",
    "Confusion",
    "GridCounts",
    "SearchGrids",
    "SegmentationMetrics",
    "SequenceEvaluation",
    "SequenceScores",
    "StageRuntime",
    "TableIVRow",
    "ThresholdChoice",
    "confusion",
    "evaluate_sequence",
    "grid_counts",
    "intersection_mask",
    "mean_metrics",
    "method_masks",
    "metrics_from_confusion",
    "recall_precision_f_iou",
    "search_thresholds",
    "search_with_counts",
    "segmentation_metrics",
    "table_iii",
    "table_iv",
    "table_vi",
    "union_mask",
    "vote_threshold_confusions",
]
