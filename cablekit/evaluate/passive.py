"""Table V of paper 000: MCor beside passive instance segmentation (``table_v.csv``).

The paper prompts passive methods (SAM 2, FASTDLO, mBEST, RT-DLO) with the 2D
grasp point of each test sequence's target image and scores the cable
instance nearest to it like MCor: recall, precision, F_β and IoU against the
annotation of the grasped cable, the mean over test sequences. cablekit's
passive method is :func:`cablekit.detect.instances` on an all-cable mask, with
two masks:

- ``learned``: the learned cable mask of the target image (``cablekit mask``'s
  model, probability > 0.5, :func:`cablekit.detect.learned.cable_mask`);
- ``truth``: the union of the simulator's instance masks
  (``ground_truth/instance_mask_*.png``): a perfect all-cable mask, so the row is
  the upper bound of the passive approach with this instance step.

The grasp point is the centre of the sequence's grasped segment
(``grasped_cable_00000000.png``; the gripper returns to it at the end of every
action, and the evaluation's panels mark it the same way). The chosen instance
is the one with a pixel nearest to it, within :data:`MAX_DISTANCE_FRACTION` of
the image diagonal; with none that close the prediction is empty (it scores 0).
A passive method gives one mask per image, so its union and intersection rows
would be the same: Table V has one row per passive method ("one mask").

MCor's rows (union and intersection, with and without the prior) are the
Table IV rows at the same β, over the same test sequences. Nothing is cached:
the learned mask and the instance step take a few tens of milliseconds per
target image. A sequence without a grasped segment, or (for ``truth``) without
instance masks, is listed as not scored.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.evaluate.metrics import (
    Confusion,
    SegmentationMetrics,
    confusion,
    mean_metrics,
    metrics_from_confusion,
)
from cablekit.evaluate.scores import METHOD_LABELS
from cablekit.io.tables import remove_own_csv

#: Masks the passive rows take instances from, in table order.
PASSIVE_SOURCES = ("learned", "truth")
#: Method names of the passive rows (``table_v.csv``'s ``method``) and their labels.
PASSIVE_METHODS = {"learned": "passive_learned", "truth": "passive_truth"}
PASSIVE_LABELS = {
    "passive_learned": "Learned mask → instance nearest the grasp",
    "passive_truth": "Simulator's cable masks → instance nearest the grasp (upper bound)",
}
#: Table IV methods shown beside the passive rows.
MCOR_METHODS = ("mcor", "mcor_prior")
#: No instance pixel within this fraction of the image diagonal of the grasp point:
#: empty prediction (about 15 px at 640x360, 29 px at 1280x720).
MAX_DISTANCE_FRACTION = 0.02
#: The file of Table V in the evaluation's output folder, and its columns.
TABLE_V_FILE = "table_v.csv"
CSV_COLUMNS = (
    "method", "label", "combine", "beta", "recall", "precision", "f_beta", "iou",
    "n_sequences", "n_empty_predictions",
)  # fmt: skip
#: Table V of paper 000 (real test set): label -> (R, P, F_0.4, IoU).
PAPER_TABLE_V: dict[str, tuple[float, float, float, float]] = {
    "SAM 2 Image (L)": (0.7370, 0.5222, 0.4986, 0.3599),
    "FASTDLO": (0.2767, 0.6924, 0.3685, 0.2236),
    "mBEST": (0.2722, 0.4711, 0.3496, 0.2097),
    "RT-DLO": (0.1800, 0.4275, 0.1916, 0.1305),
    "MCor ∪": (0.4941, 0.7743, 0.6888, 0.4292),
    "MCor ∩": (0.1613, 0.9412, 0.4787, 0.1592),
}
_SHORT = {"passive_learned": "learned mask", "passive_truth": "simulator's cable masks"}
_COMBINE_TEXT = {
    "single": "one mask (∪ = ∩)",
    "union": "union of the actions",
    "intersection": "intersection",
}


def max_distance_px(shape: tuple[int, int]) -> float:
    """The largest grasp-to-instance distance, pixels, of an ``(H, W)`` image."""
    return MAX_DISTANCE_FRACTION * math.hypot(shape[0], shape[1])


def nearest_instance(
    labels: np.ndarray, point_uv: tuple[float, float], max_distance: float
) -> tuple[int, float]:
    """The instance with a pixel nearest to a point, and that distance.

    Parameters
    ----------
    labels : (H, W) int array
        Instance labels, 0 = none (:attr:`cablekit.detect.CableInstances.labels`).
    point_uv : (u, v)
        The point, pixels (column, row); pixel ``[r, c]`` is centred at ``(c, r)``.
    max_distance : float
        Pixels; farther instances are not taken.

    Returns
    -------
    label : int
        0 when no instance pixel lies within ``max_distance``; ties go to the lowest label.
    distance : float
        Pixels (inf when ``label`` is 0).
    """
    labels = np.asarray(labels)
    if labels.ndim != 2:
        raise InputError(f"labels: expected an (H, W) array, got shape {labels.shape}")
    u, v = (float(x) for x in point_uv)
    if not (math.isfinite(u) and math.isfinite(v)) or not max_distance >= 0:
        raise InputError(f"point_uv, max_distance: expected finite values, got {point_uv}")
    h, w = labels.shape
    r0, r1 = max(0, math.floor(v - max_distance)), min(h, math.ceil(v + max_distance) + 1)
    c0, c1 = max(0, math.floor(u - max_distance)), min(w, math.ceil(u + max_distance) + 1)
    if r0 >= r1 or c0 >= c1:
        return 0, math.inf
    window = labels[r0:r1, c0:c1]
    rr, cc = np.nonzero(window)
    if rr.size == 0:
        return 0, math.inf
    distance = np.hypot(cc + c0 - u, rr + r0 - v)
    found = window[rr, cc]
    best = np.lexsort((found, distance))[0]
    if distance[best] > max_distance:
        return 0, math.inf
    return int(found[best]), float(distance[best])


@dataclass(frozen=True)
class PassiveChoice:
    """What :func:`passive_segmentation` chose.

    Attributes
    ----------
    mask : (H, W) bool array or None
        The chosen instance (empty when none is near enough; None once scored).
    label : int
        Its label in the instances (0 = none).
    distance_px : float
        Grasp point to the instance's nearest pixel (inf when none).
    n_instances : int
        Instances found in the mask.
    """

    mask: np.ndarray | None
    label: int
    distance_px: float
    n_instances: int


def passive_segmentation(
    cable_mask: np.ndarray,
    point_uv: tuple[float, float],
    image: np.ndarray | None = None,
    max_distance: float | None = None,
) -> PassiveChoice:
    """The cable instance of an all-cable mask nearest to a grasp point.

    Parameters
    ----------
    cable_mask : (H, W) bool array
        Every cable of the image.
    point_uv : (u, v)
        The grasp point, pixels (column, row).
    image : (H, W, 3) uint8 array, optional
        The RGB image (colour helps :func:`~cablekit.detect.instances` at crossings).
    max_distance : float, optional
        Pixels; default :func:`max_distance_px` of the mask's size.

    Returns
    -------
    PassiveChoice
    """
    from cablekit.detect.cable_instances import instances

    found = instances(cable_mask, image)
    limit = max_distance_px(found.labels.shape) if max_distance is None else max_distance
    label, distance = nearest_instance(found.labels, point_uv, limit)
    mask = found.labels == label if label else np.zeros(found.labels.shape, bool)
    return PassiveChoice(mask, label, distance, len(found))


@dataclass
class PassiveSequence:
    """The passive rows' result on one test sequence.

    Attributes
    ----------
    name : str
    confusions : dict
        Passive method (:data:`PASSIVE_METHODS` value) -> :class:`Confusion` of its
        chosen instance against the annotation.
    choices : dict
        Passive method -> its :class:`PassiveChoice`, without the mask (``mask`` None).
    skipped : dict
        Passive method -> why the sequence was not scored.
    """

    name: str
    confusions: dict[str, Confusion] = field(default_factory=dict)
    choices: dict[str, PassiveChoice] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)


def source_mask(source: str, rgb: np.ndarray, sequence_dir: Path) -> np.ndarray | None:
    """The ``(H, W)`` bool all-cable mask of a target image from ``source``; None when the
    sequence has none (``truth`` of a real recording).

    Raises
    ------
    InputError
        An unknown source, or the learned model is not installed.
    FormatError
        An instance mask of another size than the image.
    """
    if source == "learned":
        try:
            from cablekit.detect.learned import cable_mask
        except ImportError:
            raise InputError(
                "Table V: this cablekit has no learned cable model (cablekit.detect.learned); "
                "use --no-table-v"
            ) from None
        return cable_mask(rgb)
    if source == "truth":
        from cablekit.evaluate.mask_scoring import instance_union

        return instance_union(sequence_dir, rgb.shape[:2])
    raise InputError(f"source: expected one of {', '.join(PASSIVE_SOURCES)}, got {source!r}")


def check_table_v(dataset, test: list[str]) -> None:
    """Fail before any work on a test sequence's instance mask that is not a PNG of its
    images' size (read from the PNG headers only).

    Raises
    ------
    FormatError
        Naming the mask, its size and the images' size.
    """
    from cablekit.evaluate.mask_scoring import TRUTH_DIR, TRUTH_GLOB
    from cablekit.io.images import read_png_header

    for name in test:
        sequence_dir = dataset.sequence_dir(name)
        files = sorted((sequence_dir / TRUTH_DIR).glob(TRUTH_GLOB))
        if not files:
            continue
        image = read_png_header(sequence_dir / "rgb_00000000.png")
        for f in files:
            mask = read_png_header(f)
            if (mask.width, mask.height) != (image.width, image.height):
                raise FormatError(
                    f"{f}: instance mask is {mask.width}x{mask.height}, but the images of "
                    f"sequence {name} are {image.width}x{image.height} (Table V; --no-table-v "
                    "leaves it out)"
                )


def score_passive_sequence(
    dataset,
    name: str,
    ground_truth: np.ndarray,
    target_rgb: np.ndarray | None = None,
    sources: tuple[str, ...] = PASSIVE_SOURCES,
) -> PassiveSequence:
    """Score the instance nearest the grasp point of every source on one sequence.

    Parameters
    ----------
    dataset : CMCorDataset
    name : str
        A test sequence.
    ground_truth : (H, W) bool array
        Its annotation (the grasped cable in the target image).
    target_rgb : (H, W, 3) uint8 array, optional
        Its target image (read when not given).
    sources : tuple of str
        Subset of :data:`PASSIVE_SOURCES`.

    Returns
    -------
    PassiveSequence
        Errors name the sequence.
    """
    from cablekit.evaluate.mask_scoring import TRUTH_DIR, TRUTH_GLOB
    from cablekit.evaluate.outputs import grasp_uv

    out = PassiveSequence(name)
    try:
        sequence = dataset.read(name)
        point = grasp_uv(sequence)
        if point is None:
            why = "no grasped segment (grasped_cable_00000000.png) to take the grasp point from"
            out.skipped = {PASSIVE_METHODS[s]: why for s in sources}
            return out
        rgb = sequence.target_frame().rgb if target_rgb is None else target_rgb
        for source in sources:
            method = PASSIVE_METHODS[source]
            mask = source_mask(source, rgb, dataset.sequence_dir(name))
            if mask is None:
                out.skipped[method] = f"no simulator instance masks ({TRUTH_DIR}/{TRUTH_GLOB})"
                continue
            choice = passive_segmentation(mask, point, rgb)
            out.confusions[method] = confusion(choice.mask, ground_truth)
            out.choices[method] = replace(choice, mask=None)
    except (InputError, FormatError) as exc:
        if name in str(exc) or str(exc).startswith("Table V"):
            raise
        raise type(exc)(f"sequence {name}: {exc}") from None
    return out


@dataclass(frozen=True)
class TableVRow:
    """One row of the Table V analogue: mean test metrics of one method.

    ``combine`` is "single" for a passive method (one mask), "union" or "intersection"
    for MCor's rows (taken from Table IV).
    """

    method: str
    combine: str
    metrics: SegmentationMetrics
    n_sequences: int
    n_empty: int

    @property
    def label(self) -> str:
        if self.method in PASSIVE_LABELS:
            return PASSIVE_LABELS[self.method]
        mark = "∪" if self.combine == "union" else "∩"
        return f"{METHOD_LABELS.get(self.method, self.method)} {mark}"

    def as_dict(self) -> dict:
        return {
            "method": self.method,
            "label": self.label,
            "combine": self.combine,
            **self.metrics.as_dict(),
            "n_sequences": self.n_sequences,
            "n_empty_predictions": self.n_empty,
        }


def table_v(sequences: list[PassiveSequence], table_iv_rows: list, beta: float) -> list[TableVRow]:
    """Table V analogue: the passive rows (mean over their scored sequences), then MCor's
    Table IV rows at ``beta`` (union, then intersection; without, then with the prior)."""
    rows = []
    for method in PASSIVE_METHODS.values():
        cs = [s.confusions[method] for s in sequences if method in s.confusions]
        if cs:
            empty = sum(c.predicted == 0 for c in cs)
            rows.append(TableVRow(method, "single", mean_metrics(cs, beta), len(cs), empty))
    for method in MCOR_METHODS:
        for combine in ("union", "intersection"):
            for r in table_iv_rows:
                if (r.method, r.beta, r.combine) == (method, beta, combine):
                    rows.append(TableVRow(method, combine, r.metrics, r.n_sequences, r.n_empty))
    return rows


def table_v_csv_rows(rows: list[TableVRow]) -> list[dict]:
    """``table_v.csv``: one row per Table V line (columns :data:`CSV_COLUMNS`)."""
    out = []
    for r in rows:
        d = r.as_dict()
        out.append({k: d[k] for k in CSV_COLUMNS})
    return out


def not_scored(sequences: list[PassiveSequence]) -> list[tuple[str, str, str]]:
    """``(sequence, method, reason)`` of every passive method a sequence was not scored by."""
    return [(s.name, m, why) for s in sequences for m, why in s.skipped.items()]


def _fmt(value: float) -> str:
    return f"{value:.4f}"


def table_v_markdown(rows: list[TableVRow], sequences: list[PassiveSequence], beta: float) -> str:
    """The report's Table V section: the table, how the passive rows were made, what was not
    scored, and the paper's Table V."""
    from cablekit.evaluate.report import markdown_table

    table = markdown_table(
        ["Method", "masks", "Recall", "Precision", f"F_{beta:g}", "IoU", "empty"],
        [
            [
                r.label,
                _COMBINE_TEXT[r.combine],
                _fmt(r.metrics.recall),
                _fmt(r.metrics.precision),
                _fmt(r.metrics.f_beta),
                _fmt(r.metrics.iou),
                f"{r.n_empty}/{r.n_sequences}",
            ]
            for r in rows
        ],
    )
    lines = [
        f"## Table V analogue (test, {len(sequences)} sequences; passive instance "
        f"segmentation beside MCor, β = {beta:g})",
        "",
        table,
        "",
        "Passive rows: `cablekit.detect.instances` on the learned cable mask (probability > 0.5) "
        "or on the union of the simulator's instance masks; the instance nearest the grasp point "
        "(the centre of `grasped_cable_00000000.png`) in the target image, within "
        f"{100 * MAX_DISTANCE_FRACTION:g} % of the image diagonal (none that close: an empty "
        "mask). A passive method gives one mask, so its union and intersection are the same "
        "row. MCor rows are Table IV's.",
    ]
    missing = not_scored(sequences)
    if missing:
        by_reason: dict[tuple[str, str], list[str]] = {}
        for name, method, why in missing:
            by_reason.setdefault((_SHORT[method], why), []).append(name)
        lines.append("")
        for (short, why), names in by_reason.items():
            where = "any test sequence" if len(names) == len(sequences) else ", ".join(names)
            lines.append(f"Not scored with the {short}: {where}; {why}.")
    paper = markdown_table(
        ["Method", "Recall", "Precision", "F_0.4", "IoU"],
        [[k, *(f"{x:.4f}" for x in v)] for k, v in PAPER_TABLE_V.items()],
    )
    lines += ["", "The paper's Table V (real test set, learned flow):", "", paper]
    return "\n".join(lines)


def table_v_json(rows: list[TableVRow], sequences: list[PassiveSequence], beta: float) -> dict:
    """The ``table_v`` entry of ``results.json``: rows, per-sequence choices, not scored, paper."""
    per_sequence = []
    for s in sequences:
        for method, c in s.confusions.items():
            choice = s.choices[method]
            m = metrics_from_confusion(c, beta)
            per_sequence.append(
                {
                    "sequence": s.name,
                    "method": method,
                    "label": choice.label,
                    "distance_px": None
                    if math.isinf(choice.distance_px)
                    else round(choice.distance_px, 2),
                    "n_instances": choice.n_instances,
                    "tp": c.tp,
                    "fp": c.fp,
                    "fn": c.fn,
                    **{k: v for k, v in m.as_dict().items() if k != "beta"},
                }
            )
    return {
        "beta": beta,
        "max_distance_fraction": MAX_DISTANCE_FRACTION,
        "rows": [r.as_dict() for r in rows],
        "per_sequence": per_sequence,
        "not_scored": [
            {"sequence": n, "method": m, "reason": why} for n, m, why in not_scored(sequences)
        ],
        "paper": [
            dict(zip(("label", "recall", "precision", "f_beta", "iou"), (k, *v), strict=True))
            for k, v in PAPER_TABLE_V.items()
        ],
    }


def remove_stale_table_v(path: Path) -> None:
    """Delete ``path`` (an earlier run's ``table_v.csv``) only when it has our header."""
    remove_own_csv(path, CSV_COLUMNS)
