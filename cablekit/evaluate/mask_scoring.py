"""Score the learned cable mask on simulated sequences: ``mask_scores.csv`` (issue 11).

``cablekit evaluate --score-mask`` runs, on the target (last) image of every
annotated sequence, the shipped learned model (probability > 0.5) and the
classical baselines (scikit-image Sato and Frangi ridge filters,
:mod:`cablekit.detect.learned.ridge`), and scores each mask against the union
of the simulator's instance masks of that image,
``<sequence>/ground_truth/instance_mask_CC.png`` (every visible cable, not
only the grasped one): IoU, precision, recall and the mean boundary distance
in px (:func:`cablekit.detect.learned.mask_scores`).

The ridge thresholds are chosen on the validation split (the pooled IoU of
its target images, over the fixed grid :data:`THRESHOLD_GRID`) and applied to
the test split, as the rest of the protocol does; the learned model's
threshold is fixed at 0.5. Sequences without instance masks (real
recordings) are listed as not scored. Every sequence is a picklable
:class:`MaskTask` run through the evaluation's executor; nothing is cached
(one image per sequence), and the segmentation cache is not touched.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from cablekit.detect.learned.scores import MaskScores, mask_scores, pooled_iou
from cablekit.errors import FormatError, InputError
from cablekit.evaluate.jobs import Executor, serial_map
from cablekit.io.tables import remove_own_csv

#: Mask methods scored, in table order, and their labels.
MASK_METHODS = ("learned", "sato", "frangi")
MASK_LABELS = {"learned": "learned (ONNX)", "sato": "Sato ridge", "frangi": "Frangi ridge"}
#: The learned model's probability threshold (``cable_mask``'s default).
LEARNED_THRESHOLD = 0.5
#: Candidate ridge thresholds: 40 per decade from 1e-5 to ~3 (Sato / Frangi responses of
#: [0, 1] images stay below 1).
THRESHOLD_GRID = np.logspace(-5.0, 0.5, 221)
#: Where a simulated sequence keeps its target image's instance masks.
TRUTH_DIR = "ground_truth"
TRUTH_GLOB = "instance_mask_*.png"
#: The file of per-sequence scores in the evaluation's output folder.
MASK_SCORES_FILE = "mask_scores.csv"
#: Its columns.
CSV_COLUMNS = (
    "sequence", "split", "method", "threshold", "iou", "precision", "recall",
    "boundary_distance_px", "intersection", "union",
)  # fmt: skip


def instance_union(sequence_dir: Path, shape: tuple[int, int]) -> np.ndarray | None:
    """Union of a sequence's instance masks, ``(H, W)`` bool; None when it has none.

    Raises
    ------
    FormatError
        An instance mask is unreadable or not of size ``shape`` (H, W).
    """
    files = sorted((Path(sequence_dir) / TRUTH_DIR).glob(TRUTH_GLOB))
    if not files:
        return None
    union = np.zeros(shape, bool)
    from cablekit.io.images import read_image

    for f in files:
        image = read_image(f, cv2.IMREAD_GRAYSCALE)
        if image.shape != tuple(shape):
            raise FormatError(
                f"{f}: expected the target image's size {shape[1]}x{shape[0]}, "
                f"got {image.shape[1]}x{image.shape[0]}"
            )
        union |= image > 0
    return union


def has_instance_masks(sequence_dir: Path) -> bool:
    """Whether ``sequence_dir/ground_truth/`` holds any ``instance_mask_*.png``."""
    return any((Path(sequence_dir) / TRUTH_DIR).glob(TRUTH_GLOB))


def method_response(method: str, rgb: np.ndarray) -> np.ndarray:
    """The ``(H, W)`` float32 score map a method thresholds: cable probability or ridge response."""
    if method == "learned":
        from cablekit.detect.learned import cable_probability

        return cable_probability(rgb)
    if method in ("sato", "frangi"):
        from cablekit.detect.learned.ridge import RidgeConfig, ridge_response

        return ridge_response(rgb, RidgeConfig(method=method))
    raise InputError(f"mask method: expected one of {', '.join(MASK_METHODS)}, got {method!r}")


def threshold_counts(response: np.ndarray, truth: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """True and false positives of ``response > t`` for every ``t`` of ``grid``: ``(2, G)`` int64.

    Row 0 counts truth pixels above the threshold, row 1 the others; summed over
    images they give the pooled IoU of every threshold (:func:`best_threshold`).
    """
    out = np.empty((2, len(grid)), np.int64)
    for row, values in enumerate((response[truth], response[~truth])):
        ranks = np.searchsorted(np.sort(values), grid, side="right")
        out[row] = values.size - ranks
    return out


def best_threshold(counts: np.ndarray, n_truth: int, grid: np.ndarray) -> float:
    """The threshold of ``grid`` with the highest pooled IoU ``TP / (|T| + FP)``.

    ``counts`` is the sum of :func:`threshold_counts` over images, ``n_truth`` their
    number of truth pixels. Ties go to the lowest threshold.
    """
    tp, fp = counts
    denominator = n_truth + fp
    iou = np.where(denominator > 0, tp / np.maximum(denominator, 1), 0.0)
    return float(grid[int(np.argmax(iou))])


@dataclass(frozen=True)
class MaskTask:
    """Score the masks of one sequence's target image (picklable, for worker processes).

    Attributes
    ----------
    sequence_dir : Path
    split : str
        "validation" or "test".
    thresholds : dict
        Method -> threshold. A method without one (a ridge filter on validation)
        returns its :func:`threshold_counts` instead of scores.
    methods : tuple of str
    """

    sequence_dir: Path
    split: str
    thresholds: dict[str, float]
    methods: tuple[str, ...] = MASK_METHODS


@dataclass
class SequenceMaskResult:
    """What :func:`score_sequence_masks` found for one sequence."""

    name: str
    split: str
    scores: dict[str, MaskScores] = field(default_factory=dict)
    predicted: dict[str, int] = field(default_factory=dict)
    counts: dict[str, np.ndarray] = field(default_factory=dict)
    n_truth: int = 0
    skipped: str = ""


def score_sequence_masks(task: MaskTask) -> SequenceMaskResult:
    """Run every method on the target image of ``task.sequence_dir`` and score it.

    A sequence without instance masks is returned with ``skipped`` set.
    Errors name the sequence.
    """
    from cablekit.io import read_sequence

    name = Path(task.sequence_dir).name
    result = SequenceMaskResult(name, task.split)
    if not has_instance_masks(task.sequence_dir):
        result.skipped = f"no simulator instance masks ({TRUTH_DIR}/{TRUTH_GLOB})"
        return result
    try:
        rgb = read_sequence(task.sequence_dir).target_frame().rgb
        truth = instance_union(task.sequence_dir, rgb.shape[:2])
        assert truth is not None
        result.n_truth = int(np.count_nonzero(truth))
        for method in task.methods:
            response = method_response(method, rgb)
            if method in task.thresholds:
                mask = response > task.thresholds[method]
                result.scores[method] = mask_scores(mask, truth)
                result.predicted[method] = int(np.count_nonzero(mask))
            else:
                result.counts[method] = threshold_counts(response, truth, THRESHOLD_GRID)
    except (InputError, FormatError) as exc:
        if name in str(exc):
            raise
        raise type(exc)(f"sequence {name}: {exc}") from None
    return result


@dataclass
class MaskScoreReport:
    """The mask scores of an evaluation: per sequence and method, thresholds, skipped sequences."""

    results: list[SequenceMaskResult]
    thresholds: dict[str, float]
    skipped: list[tuple[str, str]]
    methods: tuple[str, ...] = MASK_METHODS

    def scored(self, split: str) -> list[SequenceMaskResult]:
        return [r for r in self.results if r.split == split and not r.skipped]


def run_mask_scoring(
    dataset,
    validation: list[str],
    test: list[str],
    run: Executor = serial_map,
    progress: Callable[[int], None] | None = None,
    methods: tuple[str, ...] = MASK_METHODS,
) -> MaskScoreReport:
    """Choose the ridge thresholds on ``validation``, then score every method on ``test``.

    Parameters
    ----------
    dataset : CMCorDataset
    validation, test : list of str
        Sequence names of the two splits.
    run : callable
        ``run(fn, tasks, progress) -> results`` (the evaluation's executor).
    progress : callable, optional
        Called with 1 per sequence done.
    methods : tuple of str
        Subset of :data:`MASK_METHODS`.

    Raises
    ------
    InputError
        No test sequence has instance masks (nothing to score).
    """
    check_mask_scoring(dataset, test)
    fixed = {"learned": LEARNED_THRESHOLD} if "learned" in methods else {}
    val_tasks = [
        MaskTask(dataset.sequence_dir(n), "validation", fixed, methods) for n in validation
    ]
    val_results = run(score_sequence_masks, val_tasks, progress)
    thresholds = dict(fixed)
    n_truth = sum(r.n_truth for r in val_results)
    for method in methods:
        counts = [r.counts[method] for r in val_results if method in r.counts]
        if counts:
            thresholds[method] = best_threshold(sum(counts), n_truth, THRESHOLD_GRID)
    test_tasks = [
        MaskTask(
            dataset.sequence_dir(n),
            "test",
            thresholds,
            tuple(m for m in methods if m in thresholds),
        )
        for n in test
    ]
    test_results = run(score_sequence_masks, test_tasks, progress)
    results = list(val_results) + list(test_results)
    skipped = [(r.name, r.skipped) for r in results if r.skipped]
    return MaskScoreReport(results, thresholds, skipped, tuple(methods))


def check_mask_scoring(dataset, test: list[str]) -> None:
    """Fail before any work when no test sequence has instance masks (see :func:`run_mask_scoring`)."""
    if not any(has_instance_masks(dataset.sequence_dir(n)) for n in test):
        raise InputError(
            f"--score-mask: no test sequence of {dataset.root} has simulator instance masks "
            f"({TRUTH_DIR}/{TRUTH_GLOB}); only simulated sequences can be scored"
        )


def mask_score_rows(report: MaskScoreReport) -> list[dict]:
    """``mask_scores.csv``: one row per scored sequence and method (validation and test)."""
    rows = []
    for r in report.results:
        for method, s in r.scores.items():
            rows.append(
                {
                    "sequence": r.name,
                    "split": r.split,
                    "method": method,
                    "threshold": report.thresholds[method],
                    "iou": s.iou,
                    "precision": s.precision,
                    "recall": s.recall,
                    "boundary_distance_px": s.boundary_distance_px,
                    "intersection": s.intersection,
                    "union": s.union,
                }
            )
    return rows


def pooled_summary(results: list[SequenceMaskResult], method: str) -> dict[str, float]:
    """One method over many sequences: pooled IoU, precision and recall (summed pixel
    counts), mean IoU and the mean of the finite boundary distances (px)."""
    scores = [r.scores[method] for r in results]
    inter = sum(s.intersection for s in scores)
    npred = sum(r.predicted[method] for r in results)
    ntruth = sum(r.n_truth for r in results)
    finite = [s.boundary_distance_px for s in scores if math.isfinite(s.boundary_distance_px)]
    return {
        "pooled_iou": pooled_iou(scores),
        "pooled_precision": inter / npred if npred else 1.0,
        "pooled_recall": inter / ntruth if ntruth else 1.0,
        "mean_iou": float(np.mean([s.iou for s in scores])),
        "mean_boundary_distance_px": float(np.mean(finite)) if finite else float("nan"),
        "sequences": len(scores),
    }


def pooled_rows(report: MaskScoreReport, split: str = "test") -> list[dict]:
    """One pooled row per method over the scored sequences of ``split``."""
    rows = []
    for method in MASK_METHODS:
        results = [r for r in report.scored(split) if method in r.scores]
        if results:
            summary = pooled_summary(results, method)
            rows.append({"method": method, "threshold": report.thresholds[method], **summary})
    return rows


def _px(value: float) -> str:
    return f"{value:.2f}" if math.isfinite(value) else "–"


def mask_scores_markdown(report: MaskScoreReport) -> str:
    """The report's section: pooled test scores of every method, and what was not scored."""
    from cablekit.evaluate.report import markdown_table

    rows = pooled_rows(report, "test")
    n_val = len(report.scored("validation"))
    lines = [
        f"## Cable masks (test target images, {len(report.scored('test'))} sequences; scored "
        "against the union of the simulator's instance masks; ridge thresholds chosen on "
        f"{n_val} validation sequences)",
        "",
        markdown_table(
            ["Method", "threshold", "pooled IoU", "mean IoU", "precision", "recall", "boundary px"],
            [
                [
                    MASK_LABELS[r["method"]],
                    f"{r['threshold']:.4g}",
                    f"{r['pooled_iou']:.3f}",
                    f"{r['mean_iou']:.3f}",
                    f"{r['pooled_precision']:.3f}",
                    f"{r['pooled_recall']:.3f}",
                    _px(r["mean_boundary_distance_px"]),
                ]
                for r in rows
            ],
        ),
    ]
    missing = [MASK_LABELS[m] for m in report.methods if m not in report.thresholds]
    if missing:
        lines += [
            "",
            f"Not scored: {', '.join(missing)} (no validation sequence with instance "
            "masks to choose the threshold on)",
        ]
    if report.skipped:
        names = ", ".join(n for n, _ in report.skipped)
        lines += ["", f"Not scored ({report.skipped[0][1]}): {names}"]
    return "\n".join(lines)


def score_masks(dataset, validation: list[str], test: list[str], options, executor=None):
    """:func:`run_mask_scoring` on the evaluation's executor, with a progress bar.

    ``options`` is the :class:`~cablekit.evaluate.EvaluationOptions` (jobs, Ray
    address, progress); ``executor`` as in :func:`cablekit.evaluate.run_evaluation`.
    """
    from tqdm import tqdm

    from cablekit.evaluate.jobs import local_executor

    run = executor if executor is not None else local_executor(options.jobs, options.ray)
    with tqdm(
        total=len(validation) + len(test),
        unit="seq",
        desc="score masks",
        disable=not options.progress,
        dynamic_ncols=True,
    ) as bar:
        return run_mask_scoring(dataset, validation, test, run, bar.update)


def mask_scores_json(report: MaskScoreReport) -> dict:
    """The ``mask_scores`` entry of ``results.json``: thresholds, pooled test rows, skipped."""
    return {
        "thresholds": report.thresholds,
        "test": pooled_rows(report, "test"),
        "validation": pooled_rows(report, "validation"),
        "not_scored": [{"sequence": n, "reason": why} for n, why in report.skipped],
    }


def remove_stale_mask_scores(path: Path) -> None:
    """Delete ``path`` (an earlier run's ``mask_scores.csv``) only when it has our header."""
    remove_own_csv(path, CSV_COLUMNS)
