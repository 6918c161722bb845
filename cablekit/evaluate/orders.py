"""One order of an evaluation run: segment, load, search, evaluate (paper 000, Sec. V).

:func:`evaluate_order` is the part of :func:`~cablekit.evaluate.run_evaluation`
done once per order of :meth:`~cablekit.evaluate.options.EvaluationOptions.orders`:
"offline" (every flow from the target image, the paper's) and, with
``online``, "online" (:mod:`cablekit.interactive.online`: each frame flowed as
it arrives). An order

1. segments every annotated sequence without a current cache entry of that
   order (:func:`~cablekit.evaluate.jobs.segment_missing`; the orders are cached
   apart, :func:`~cablekit.evaluate.cache.options_cache_dir`);
2. loads the validation scores and searches the thresholds on them (Table III;
   growing's bounds with ``grow``): an online method is a row of its own, with
   its own thresholds;
3. evaluates the test split one sequence at a time (Table IV's confusions).

The cable prior of a target image does not depend on the order: :class:`TargetPriors`
computes it once per sequence and, with both orders, holds it for the second one.
A ``visit`` callback sees every sequence's scores once the thresholds are known
(the runner draws the offline order's panels and keeps its Table V and VIII inputs).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.evaluate.cache import options_cache_dir
from cablekit.evaluate.jobs import Executor, segment_missing
from cablekit.evaluate.options import ORDERS, EvaluationOptions

#: ``visit(split, scores, choices)``: called with "validation" or "test", a sequence's
#: :class:`~cablekit.evaluate.scores.SequenceScores` and the order's chosen thresholds.
Visit = Callable[[str, object, dict], None]


def sequence_prior(
    dataset, name: str, options: EvaluationOptions
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The cable prior of a sequence's target image under ``options.prior`` and that
    RGB image (growing's colour check needs it); (None, None) without a prior.

    The learned model runs once per target image; "truth" reads the simulator's
    cable masks; a folder holds ``<sequence>.png|.npy``.
    """
    prior, rgb, _ = _timed_prior(dataset, name, options)
    return prior, rgb


def _timed_prior(dataset, name: str, options: EvaluationOptions):
    """:func:`sequence_prior` and the seconds of the prior itself (not of reading the image)."""
    from cablekit.detect.prior import cable_prior

    if options.prior == "none":
        return None, None, 0.0
    sequence_dir = dataset.sequence_dir(name)
    rgb = dataset.read(name).target_frame().rgb
    t0 = time.perf_counter()
    try:
        prior = cable_prior(options.prior, rgb, sequence_dir, name)
    except InputError as exc:
        if name in str(exc):
            raise
        raise InputError(f"sequence {name}: {exc}") from None
    return prior, rgb, time.perf_counter() - t0


class TargetPriors:
    """The cable prior of each sequence's target image (:func:`sequence_prior`), computed
    once per sequence.

    Parameters
    ----------
    dataset : CMCorDataset
    options : EvaluationOptions
        ``prior`` names the source.
    keep : bool
        Hold each prior (and its target image) for a later order; otherwise nothing is
        held and a second request computes it again.

    Attributes
    ----------
    seconds : dict of str to float
        Per sequence, the seconds the prior took (its first computation).
    """

    def __init__(self, dataset, options: EvaluationOptions, keep: bool = False) -> None:
        self.dataset = dataset
        self.options = options
        self.keep = keep
        self.seconds: dict[str, float] = {}
        self._held: dict[str, tuple] = {}

    def __call__(self, name: str) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The prior of ``name``'s target image and that image (None, None without a prior)."""
        if name in self._held:
            return self._held[name]
        prior, rgb, seconds = _timed_prior(self.dataset, name, self.options)
        self.seconds.setdefault(name, seconds)
        if self.keep:
            self._held[name] = (prior, rgb)
        return prior, rgb


def load_scores(
    dataset,
    name: str,
    out_dir: Path,
    options: EvaluationOptions,
    online: bool = False,
    priors: Callable | None = None,
):
    """The cached result of one sequence as :class:`~cablekit.evaluate.SequenceScores`.

    Parameters
    ----------
    dataset : CMCorDataset
    name : str
    out_dir : Path
        The evaluation's output folder (the cache is under ``segmentation/``).
    options : EvaluationOptions
    online : bool
        Read the online order's entry; its ``online`` holds the
        :class:`~cablekit.interactive.online.OnlineTimings` of ``result.json``'s
        ``extra.online``.
    priors : callable, optional
        ``priors(name) -> (prior, target image)`` (a :class:`TargetPriors`); default
        :func:`sequence_prior`.

    Returns
    -------
    The scores, the :class:`~cablekit.interactive.SegmentationResult` and the
    annotation's image index.
    """
    from cablekit.evaluate.scores import scores_from_result
    from cablekit.interactive.result_folder import read_result_json, read_segmentation_result

    path = options_cache_dir(out_dir, options, name, online)
    result = read_segmentation_result(path)
    if online:
        extra = read_result_json(path).get("extra") or {}
        result.online = dict(extra.get("online") or {})
    annotation = dataset.annotation(name)
    if annotation is None:
        raise FormatError(f"{dataset.root}: sequence {name} has no annotation")
    result.sequence = name
    prior, image = priors(name) if priors is not None else sequence_prior(dataset, name, options)
    scores = scores_from_result(result, annotation.mask, prior, options.prior_soft, image)
    return scores, result, annotation.index


@dataclass
class OrderResult:
    """What :func:`evaluate_order` found for one order.

    Attributes
    ----------
    order : str
        "offline" or "online".
    ran : int
        Sequences segmented in this run.
    choices : dict
        ``(method, beta) -> ThresholdChoice`` searched on validation (Table III).
    counts : dict
        The search's per-method grid counts (the validation surface figure).
    evaluations : list of SequenceEvaluation
        One per test sequence (Table IV).
    timings : list of dict
        Per sequence (validation, then test), the result's ``timings`` (Table VI).
    online : list of dict
        Per sequence, the online result's ``OnlineTimings`` (empty offline).
    seconds : dict of str to float
        Wall seconds of the steps ("segmentation", "threshold search", the test
        evaluation), keyed with " (online)" for the online order.
    """

    order: str
    ran: int = 0
    choices: dict = field(default_factory=dict)
    counts: dict = field(default_factory=dict)
    evaluations: list = field(default_factory=list)
    timings: list = field(default_factory=list)
    online: list = field(default_factory=list)
    seconds: dict = field(default_factory=dict)


def evaluate_order(
    dataset,
    splits,
    out_dir: Path,
    options: EvaluationOptions,
    order: str = "offline",
    executor: Executor | None = None,
    priors: Callable | None = None,
    visit: Visit | None = None,
) -> OrderResult:
    """Segment, search and evaluate the annotated sequences in one order (module docstring).

    Parameters
    ----------
    dataset : CMCorDataset
    splits : EvaluationSplits
        The checked validation and test sequences (:func:`~cablekit.evaluate.dataset.evaluation_splits`).
    out_dir : Path
        The evaluation's output folder, also the cache.
    options : EvaluationOptions
    order : str
        "offline" or "online".
    executor : callable, optional
        Runs the segmentation jobs (:mod:`cablekit.evaluate.jobs`).
    priors : callable, optional
        ``priors(name) -> (prior, target image)``, shared by the orders (:class:`TargetPriors`).
    visit : callable, optional
        ``visit(split, scores, choices)`` for every validation then test sequence, once the
        thresholds are known.

    Returns
    -------
    OrderResult
    """
    from cablekit.evaluate.grow_search import search_growth
    from cablekit.evaluate.protocol import evaluate_sequence
    from cablekit.evaluate.search import search_with_counts

    if order not in ORDERS:
        raise InputError(f"order: expected one of {', '.join(ORDERS)}, got {order!r}")
    online = order == "online"
    suffix = " (online)" if online else ""
    validation, test = splits.validation, splits.test
    out = OrderResult(order)

    t0 = time.perf_counter()
    out.ran = segment_missing(dataset, validation + test, out_dir, options, executor, online)
    out.seconds["segmentation" + suffix] = time.perf_counter() - t0

    def load(name: str):
        s, result, _ = load_scores(dataset, name, out_dir, options, online, priors)
        out.timings.append(result.timings.to_dict())
        if online:
            out.online.append(result.online or {})
        return s

    t0 = time.perf_counter()
    val_scores = [load(name) for name in validation]
    out.choices, out.counts = search_with_counts(
        val_scores, options.betas, options.evaluated_methods(), objective=options.objective
    )
    if options.grow:
        out.choices = search_growth(val_scores, out.choices, options.objective)
    out.seconds["threshold search" + suffix] = time.perf_counter() - t0

    t0 = time.perf_counter()
    for s in val_scores if visit is not None else []:
        visit("validation", s, out.choices)
    del val_scores
    for name in test:
        s = load(name)
        out.evaluations.append(evaluate_sequence(s, out.choices))
        if visit is not None:
            visit("test", s, out.choices)
    key = "test evaluation and panels" if visit is not None else "test evaluation"
    out.seconds[key + suffix] = time.perf_counter() - t0
    return out
