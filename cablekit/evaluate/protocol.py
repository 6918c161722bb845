"""The evaluation protocol of paper 000, Sec. V: validation search, test metrics, tables.

1. :func:`~cablekit.evaluate.search.search_thresholds` on the validation split
   chooses, per method and beta, the thresholds maximising the mean F-beta of
   the union of the two actions (Table III).
2. :func:`evaluate_sequence` applies every chosen threshold set to one test
   sequence and records the confusion counts of the union and of the
   intersection (one sequence at a time, so a large test split never has to
   be in memory).
3. :func:`table_iv` averages the per-sequence metrics (Table IV);
   :func:`table_iii` lists the chosen thresholds; :func:`table_vi` the mean
   runtime per image of each stage (Table VI).

With the online order (:mod:`cablekit.interactive.online`) every method is also
its own row online: searched, evaluated and tabled beside its offline row
(``order``), and :func:`latency_after_target` gives what each order costs
after the target image arrives.

Table VIII (votes of several grasps of one cable) is
:mod:`cablekit.evaluate.multigrasp`, shared with ``cablekit explore``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from cablekit.evaluate.metrics import (
    Confusion,
    SegmentationMetrics,
    confusion,
    intersection_mask,
    mean_metrics,
    metrics_from_confusion,
    union_mask,
)
from cablekit.evaluate.scores import (
    ALL_METHODS,
    METHOD_LABELS,
    METHODS,
    SequenceScores,
    method_masks,
)
from cablekit.evaluate.search import ThresholdChoice
from cablekit.interactive.config import TABLE_III

#: The order whose rows the paper's numbers are for (and the only one without ``order``).
OFFLINE = "offline"

#: Ways of combining the per-action masks of one sequence.
COMBINES = ("union", "intersection")

#: Table IV of paper 000 (test split, real data): (method, beta, combine) -> (R, P, F_beta, IoU).
PAPER_TABLE_IV: dict[tuple[str, float, str], tuple[float, float, float, float]] = {
    ("mseg", 1.0, "union"): (0.6831, 0.4296, 0.4796, 0.3369),
    ("flowstd", 1.0, "union"): (0.7224, 0.4033, 0.4697, 0.3284),
    ("mcor", 1.0, "union"): (0.6197, 0.5472, 0.5521, 0.4031),
    ("mseg", 0.5, "union"): (0.5825, 0.4803, 0.4702, 0.3323),
    ("flowstd", 0.5, "union"): (0.6749, 0.4310, 0.4383, 0.3282),
    ("mcor", 0.5, "union"): (0.5446, 0.6615, 0.6127, 0.4218),
    ("mseg", 0.4, "union"): (0.5825, 0.4803, 0.4721, 0.3323),
    ("flowstd", 0.4, "union"): (0.6598, 0.4372, 0.4388, 0.3266),
    ("mcor", 0.4, "union"): (0.4941, 0.7743, 0.6888, 0.4292),
    ("mseg", 0.3, "union"): (0.5825, 0.4803, 0.4747, 0.3323),
    ("flowstd", 0.3, "union"): (0.6515, 0.4399, 0.4395, 0.3252),
    ("mcor", 0.3, "union"): (0.3577, 0.9002, 0.7584, 0.3441),
    ("mseg", 0.4, "intersection"): (0.2176, 0.4291, 0.2680, 0.1275),
    ("flowstd", 0.4, "intersection"): (0.2634, 0.4016, 0.2829, 0.1455),
    ("mcor", 0.4, "intersection"): (0.1613, 0.9412, 0.4787, 0.1592),
    ("mseg", 0.3, "intersection"): (0.2176, 0.4291, 0.2913, 0.1275),
    ("flowstd", 0.3, "intersection"): (0.2543, 0.3990, 0.2961, 0.1408),
    ("mcor", 0.3, "intersection"): (0.0533, 0.9751, 0.2966, 0.0533),
}

#: Table III of paper 000: beta -> {threshold: value} (the ablation's std threshold is not given).
PAPER_TABLE_III: dict[float, dict[str, float]] = {
    beta: dict(zip(("tau_s", "c0_min", "r2_min"), row, strict=True))
    for beta, row in TABLE_III.items()
}


@dataclass
class SequenceEvaluation:
    """Confusion counts of one sequence for every (method, beta, combine).

    Attributes
    ----------
    name : str
    confusions : dict (method, beta, combine) -> Confusion
    """

    name: str
    confusions: dict[tuple[str, float, str], Confusion] = field(default_factory=dict)

    def metrics(self, key: tuple[str, float, str]) -> SegmentationMetrics:
        return metrics_from_confusion(self.confusions[key], key[1])


def evaluate_sequence(
    scores: SequenceScores, choices: dict[tuple[str, float], ThresholdChoice]
) -> SequenceEvaluation:
    """Confusions of the union and intersection of one sequence at every chosen threshold set."""
    out = SequenceEvaluation(scores.name)
    for (method, beta), choice in choices.items():
        masks = method_masks(scores, method, choice.thresholds)
        gt = scores.ground_truth
        out.confusions[(method, beta, "union")] = confusion(union_mask(masks), gt)
        out.confusions[(method, beta, "intersection")] = confusion(intersection_mask(masks), gt)
    return out


@dataclass(frozen=True)
class TableIVRow:
    """One row of the Table IV analogue: mean test metrics of one method, beta and combination,
    segmented in one ``order`` ("offline", the paper's, or "online")."""

    method: str
    beta: float
    combine: str
    metrics: SegmentationMetrics
    n_sequences: int
    n_empty: int
    order: str = OFFLINE

    @property
    def label(self) -> str:
        online = " (online)" if self.order != OFFLINE else ""
        name = METHOD_LABELS.get(self.method, self.method)
        return f"{name}{online} {'∪' if self.combine == 'union' else '∩'}"

    @property
    def paper(self) -> tuple[float, float, float, float] | None:
        """The paper's (R, P, F_beta, IoU) of this row (it measured the offline order only)."""
        if self.order != OFFLINE:
            return None
        return PAPER_TABLE_IV.get((self.method, self.beta, self.combine))

    def as_dict(self, order: bool = False) -> dict:
        """The row as JSON; with ``order``, its ``order`` field after ``method``."""
        paper = self.paper
        return {
            "method": self.method,
            **({"order": self.order} if order else {}),
            "beta": self.beta,
            "combine": self.combine,
            **self.metrics.as_dict(),
            "n_sequences": self.n_sequences,
            "n_empty_predictions": self.n_empty,
            "paper": None
            if paper is None
            else dict(zip(("recall", "precision", "f_beta", "iou"), paper, strict=True)),
        }


def table_iv(
    evaluations: list[SequenceEvaluation],
    betas: Iterable[float],
    methods: Iterable[str] = METHODS,
    online: list[SequenceEvaluation] | None = None,
) -> list[TableIVRow]:
    """Table IV analogue: mean over sequences, ordered like the paper (union per beta, then
    intersection per beta; methods MSeg, ablation, MCor within each beta).

    ``evaluations`` are of the offline order; with ``online`` (the evaluations of the
    online order, with the online thresholds) each row is followed by its online row."""
    rows = []
    methods = [m for m in ALL_METHODS if m in tuple(methods)]
    orders = {OFFLINE: evaluations, **({"online": online} if online is not None else {})}
    for combine in COMBINES:
        for beta in betas:
            for method in methods:
                key = (method, float(beta), combine)
                for order, evs in orders.items():
                    cs = [e.confusions[key] for e in evs if key in e.confusions]
                    if not cs:
                        continue
                    empty = sum(c.predicted == 0 for c in cs)
                    metrics = mean_metrics(cs, float(beta))
                    rows.append(TableIVRow(*key, metrics, len(cs), empty, order))
    return rows


def table_iii(
    choices: dict[tuple[str, float], ThresholdChoice], order: str | None = None
) -> list[dict]:
    """Table III analogue: per beta, the chosen thresholds of each method and the paper's values.

    With ``order`` ("offline" or "online": the order ``choices`` were searched in) each row
    has an ``order`` field after ``beta``; the paper's values are given for the offline order."""
    betas = sorted({beta for _, beta in choices}, reverse=True)
    rows = []
    for beta in betas:
        row: dict = {"beta": beta, **({"order": order} if order is not None else {})}
        for method in ALL_METHODS:
            choice = choices.get((method, beta))
            if choice is None:
                continue
            prefix = f"{method}_" if method not in METHODS else ""
            row.update({f"{prefix}{k}": v for k, v in choice.thresholds.items()})
            row[f"{method}_validation_f_beta"] = choice.validation.f_beta
        paper = PAPER_TABLE_III.get(beta) if order in (None, OFFLINE) else None
        row["paper"] = None if paper is None else dict(paper)
        rows.append(row)
    return rows


@dataclass(frozen=True)
class StageRuntime:
    """Mean seconds per processed image of one stage over all sequences (Table VI)."""

    stage: str
    seconds_per_image: float
    total_seconds: float
    images: int


def table_vi(timings: list[dict]) -> list[StageRuntime]:
    """Table VI analogue from per-sequence timing dicts.

    Parameters
    ----------
    timings : list of dict
        Per sequence, ``{"frames": int, "flow_s": float, "correlation_s": float,
        "wall_s": float, "read_s": float}`` (the ``timings`` of a segmentation
        result.json). Total seconds over total images, per stage; "pipeline" is
        the wall time of the two concurrent stages.
    """
    images = int(sum(int(t.get("frames", 0)) for t in timings))
    stages = (
        ("stage 1: optical flow", "flow_s"),
        ("stage 2: motion correlation", "correlation_s"),
        ("reading images", "read_s"),
        ("pipeline, two parallel stages (wall)", "wall_s"),
    )
    out = []
    for label, key in stages:
        total = float(sum(float(t.get(key, 0.0)) for t in timings))
        out.append(StageRuntime(label, total / images if images else 0.0, total, images))
    return out


@dataclass(frozen=True)
class LatencyRow:
    """Seconds per sequence of one step after the target image arrives, in one ``order``
    ("offline", "online", or "both" for a step either order takes)."""

    order: str
    step: str
    mean_seconds: float
    max_seconds: float
    sequences: int


def latency_after_target(
    offline: list[dict],
    online: list[dict],
    online_steps: list[dict],
    prior_seconds: list[float] | None = None,
) -> list[LatencyRow]:
    """What the result costs after the target image, offline and online (beside Table VI).

    Parameters
    ----------
    offline, online : list of dict
        Per sequence, the ``timings`` of each order's results (``latency_s``: from the
        target image to the result; offline every flow follows the target).
    online_steps : list of dict
        Per sequence, the online results' :meth:`~cablekit.interactive.online.OnlineTimings.to_dict`
        (``target_flow_s``: the ``T -> R`` flows, one per action; ``mapping_s``: the gathers).
    prior_seconds : list of float, optional
        Per sequence, the seconds of the cable prior of the target image (either order
        computes it after the target); none without a prior.

    Returns
    -------
    list of LatencyRow
    """
    steps = [
        (OFFLINE, "result after the target image (every flow follows it)", offline, "latency_s"),
        ("online", "target -> reference flows, one per action", online_steps, "target_flow_s"),
        ("online", "gather into the target frame", online_steps, "mapping_s"),
        ("online", "result after the target image", online, "latency_s"),
    ]
    rows = []
    for order, step, dicts, key in steps:
        values = [float(d.get(key) or 0.0) for d in dicts]
        if values:
            rows.append(
                LatencyRow(order, step, sum(values) / len(values), max(values), len(values))
            )
    if prior_seconds:
        p = [float(v) for v in prior_seconds]
        rows.append(
            LatencyRow("both", "cable prior of the target image", sum(p) / len(p), max(p), len(p))
        )
    return rows
