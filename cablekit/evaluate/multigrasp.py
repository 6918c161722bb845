"""Multi-grasp results (Sec. V-B of the MCor paper): Tables VII and VIII, Fig. 5 and Fig. 6.

Pure functions over :class:`MultiGraspCable` (the per-action masks of every
grasp of one explored cable, the ground truth of every grasp's target image,
the categories of the grasp proposals and the cable's true endpoints):

* :func:`table_vii` - proposal categories, hoses vs ropes (Table VII);
* :func:`table_viii` - mean recall, precision, F_0.4, IoU of the multi-grasp
  vote image at action thresholds 1-4, first grasp vs all grasps (Table VIII);
* :func:`grasp_curve` - mean metrics against the number of grasps at action
  threshold 2 (Fig. 5);
* :func:`multigrasp_tables` - the three above at once (the exploration report's);
* Markdown / CSV text and matplotlib figures of all of it.

The cable spline through the voted segments (Fig. 6) is in
:mod:`cablekit.evaluate.multigrasp_spline`.

Which ground truth a vote image is scored against: votes of the first ``g``
grasps are compared with the annotation of grasp ``g``'s target image (the
cables move a little from grasp to grasp; the latest image is the one the
robot would act on). "First grasp" rows use grasp 1's target, "all grasps"
rows the last grasp's.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from cablekit.errors import InputError
from cablekit.evaluate.metrics import (
    Confusion,
    SegmentationMetrics,
    confusion,
    mean_metrics,
)
from cablekit.evaluate.report import markdown_table
from cablekit.grasp import (
    ProposalCategory,
    ProposalCounts,
    count_categories,
)
from cablekit.interactive.result import vote_image

#: Table VII of the MCor paper: proposal counts (correct & reachable, correct & unreachable,
#: wrong cable, background) for hoses and ropes.
PAPER_TABLE_VII = {
    "hose": ProposalCounts(20, 32, 2, 0),
    "rope": ProposalCounts(22, 9, 0, 0),
}

#: Table VIII of the MCor paper: ``(grasps, action threshold) -> (R, P, F_0.4, IoU)``.
PAPER_TABLE_VIII: dict[tuple[str, int], tuple[float, float, float, float]] = {
    ("first", 1): (0.5382, 0.8134, 0.7444, 0.4728),
    ("all", 1): (0.7394, 0.6857, 0.6829, 0.5461),
    ("first", 2): (0.1817, 0.9213, 0.5112, 0.1797),
    ("all", 2): (0.4778, 0.8814, 0.7548, 0.4471),
    ("all", 3): (0.2269, 0.9347, 0.5152, 0.2211),
    ("all", 4): (0.1137, 0.9791, 0.2990, 0.1123),
}

#: Rows of Table VIII, in the paper's order.
TABLE_VIII_ROWS: tuple[tuple[str, int], ...] = tuple(PAPER_TABLE_VIII)



@dataclass
class MultiGraspCable:
    """One explored cable: its grasps' MCor masks and ground truth.

    Attributes
    ----------
    name : str
    kind : str
        ``"hose"`` or ``"rope"`` (the columns of Table VII); ``""`` when unknown.
    action_masks : list of lists of (H, W) bool arrays
        Per grasp, in order, one mask ``M_a`` per action.
    ground_truths : list of (H, W) bool arrays
        Per grasp, the annotation of its target image (visible explored cable).
    categories : list of str
        :class:`~cablekit.grasp.ProposalCategory` values of every proposal.
    true_endpoints : (2, 2) float array or None
        ``(u, v)`` of the cable's two mounted ends in the last target image.
    endpoint_tolerance_px : float
        How near a spline end must come to a true end to match, pixels.
    aligned_votes : list of (H, W) int arrays or None
        Optional vote image after each grasp ``g`` with the earlier grasps'
        masks registered into grasp ``g``'s target image (the cables move a
        little between grasps); :meth:`votes` returns these when given.
    """

    name: str
    kind: str
    action_masks: list[list[np.ndarray]]
    ground_truths: list[np.ndarray]
    categories: list[str] = field(default_factory=list)
    true_endpoints: np.ndarray | None = None
    endpoint_tolerance_px: float = 30.0
    aligned_votes: list[np.ndarray] | None = None

    def __post_init__(self) -> None:
        if not self.action_masks or len(self.action_masks) != len(self.ground_truths):
            raise InputError(
                f"cable {self.name}: expected one ground truth per grasp and >= 1 grasp, got "
                f"{len(self.action_masks)} grasps and {len(self.ground_truths)} ground truths"
            )
        if self.aligned_votes is not None and len(self.aligned_votes) != len(self.action_masks):
            raise InputError(
                f"cable {self.name}: expected one aligned vote image per grasp, got "
                f"{len(self.aligned_votes)}"
            )

    @property
    def n_grasps(self) -> int:
        return len(self.action_masks)

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(np.shape(self.ground_truths[0]))  # type: ignore[return-value]

    def votes(self, grasps: int | None = None) -> np.ndarray:
        """Vote image of the first ``grasps`` grasps (all by default): each action adds 1, (H, W)."""
        g = self.n_grasps if grasps is None else int(grasps)
        if not 1 <= g <= self.n_grasps:
            raise InputError(f"grasps: expected 1..{self.n_grasps}, got {grasps}")
        if self.aligned_votes is not None:
            return np.asarray(self.aligned_votes[g - 1]).astype(np.uint16)
        return vote_image(itertools.chain.from_iterable(self.action_masks[:g]), self.shape)

    def ground_truth(self, grasps: int | None = None) -> np.ndarray:
        """Annotation the votes of the first ``grasps`` grasps are scored against."""
        g = self.n_grasps if grasps is None else int(grasps)
        return np.asarray(self.ground_truths[g - 1], dtype=bool)


# --- Table VII -----------------------------------------------------------------------------


def table_vii(cables: Sequence[MultiGraspCable]) -> dict[str, ProposalCounts]:
    """Proposal categories per cable kind and overall (Table VII): keys ``hose``, ``rope``, ``all``."""
    out = {
        kind: count_categories(c for cab in cables if cab.kind == kind for c in cab.categories)
        for kind in ("hose", "rope")
    }
    out["all"] = out["hose"] + out["rope"]
    return out


def table_vii_markdown(counts: dict[str, ProposalCounts], with_paper: bool = True) -> str:
    """Table VII analogue: count and percent per category, hoses and ropes (paper in parentheses)."""
    header = ["Grasp proposal category", "Hoses", "%", "Ropes", "%"]

    def cells(kind: str, cat: ProposalCategory | None) -> list[str]:
        c = counts[kind]
        n = c.total if cat is None else c.count(cat)
        pct = 100.0 if cat is None else c.percent(cat)
        text = [str(n), f"{pct:.0f}"]
        if with_paper:
            p = PAPER_TABLE_VII[kind]
            pn = p.total if cat is None else p.count(cat)
            pp = 100.0 if cat is None else p.percent(cat)
            text = [f"{n} ({pn})", f"{pct:.0f} ({pp:.0f})"]
        return text

    rows = [["Total grasp proposals", *cells("hose", None), *cells("rope", None)]]
    for cat in ProposalCategory:
        rows.append([cat.value.capitalize(), *cells("hose", cat), *cells("rope", cat)])
    return markdown_table(header, rows)


def table_vii_csv_rows(counts: dict[str, ProposalCounts]) -> list[dict]:
    """One row per kind and category: ``kind, category, count, percent, paper_count, paper_percent``."""
    rows = []
    for kind in ("hose", "rope", "all"):
        c = counts[kind]
        paper = PAPER_TABLE_VII.get(kind)
        for cat in ProposalCategory:
            rows.append(
                {
                    "kind": kind,
                    "category": cat.value,
                    "count": c.count(cat),
                    "percent": round(c.percent(cat), 2),
                    "paper_count": "" if paper is None else paper.count(cat),
                    "paper_percent": "" if paper is None else round(paper.percent(cat), 2),
                }
            )
    return rows


# --- Table VIII and Fig. 5 -----------------------------------------------------------------


@dataclass(frozen=True)
class MultiGraspRow:
    """One row of Table VIII: mean metrics over cables of a vote image at an action threshold.

    Attributes
    ----------
    grasps : str
        ``"first"`` (the first grasp's two actions) or ``"all"``.
    threshold : int
        Action threshold: pixels with at least this many votes.
    metrics : SegmentationMetrics
        Means over the cables.
    n_cables : int
    """

    grasps: str
    threshold: int
    metrics: SegmentationMetrics
    n_cables: int

    @property
    def label(self) -> str:
        return f"{'1st grasp' if self.grasps == 'first' else 'All grasps'} @ {self.threshold}"

    @property
    def paper(self) -> tuple[float, float, float, float] | None:
        return PAPER_TABLE_VIII.get((self.grasps, self.threshold))


def warp_mask(mask: np.ndarray, flow: np.ndarray) -> np.ndarray:
    """A mask of image ``k`` moved into the target frame by the flow from the target to ``k``.

    ``out(p) = mask(p + flow(p))`` (nearest pixel; outside the image is False),
    the DESIGN.md flow convention ``I_k(p + flow(p)) ~ I_target(p)``.

    Parameters
    ----------
    mask : (H, W) bool array, in image ``k``.
    flow : (H, W, 2) float array, pixels, in the target frame.
    """
    m = np.asarray(mask, dtype=bool)
    f = np.asarray(flow, dtype=np.float64)
    if f.shape != (*m.shape, 2):
        raise InputError(f"flow: expected shape {(*m.shape, 2)}, got {f.shape}")
    h, w = m.shape
    rows, cols = np.mgrid[0:h, 0:w]
    u = np.rint(cols + f[..., 0]).astype(np.int64)
    v = np.rint(rows + f[..., 1]).astype(np.int64)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    out = np.zeros_like(m)
    out[inside] = m[v[inside], u[inside]]
    return out


def _scored_votes(
    cables: Sequence[MultiGraspCable], grasps: int | None
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per cable, the (H, W) vote image of its first ``grasps`` grasps (None: all) and the
    (H, W) bool ground truth it is scored against.

    A cable with fewer grasps contributes all of its grasps (its exploration
    ended; its segmentation stays).
    """
    if not cables:
        raise InputError("cables: expected at least one explored cable")
    out = []
    for c in cables:
        g = c.n_grasps if grasps is None else min(int(grasps), c.n_grasps)
        out.append((c.votes(g), c.ground_truth(g)))
    return out


def _confusions(scored: list[tuple[np.ndarray, np.ndarray]], threshold: int) -> list[Confusion]:
    """Confusion counts of each ``(votes, ground truth)`` pair at ``votes >= threshold``."""
    return [confusion(votes >= int(threshold), gt) for votes, gt in scored]


def votes_metrics(
    cables: Sequence[MultiGraspCable], grasps: int | None, threshold: int, beta: float = 0.4
) -> SegmentationMetrics:
    """Mean metrics of the vote images of the first ``grasps`` grasps (None: all) at ``threshold``.

    A cable with fewer grasps contributes all of its grasps (its exploration
    ended; its segmentation stays).
    """
    return mean_metrics(_confusions(_scored_votes(cables, grasps), threshold), beta)


def table_viii(
    cables: Sequence[MultiGraspCable],
    beta: float = 0.4,
    rows: Sequence[tuple[str, int]] = TABLE_VIII_ROWS,
) -> list[MultiGraspRow]:
    """Table VIII analogue: first grasp and all grasps at action thresholds (means over cables)."""
    scored: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    out = []
    for grasps, threshold in rows:
        if grasps not in ("first", "all"):
            raise InputError(f"rows: grasps must be 'first' or 'all', got {grasps!r}")
        if grasps not in scored:
            scored[grasps] = _scored_votes(cables, 1 if grasps == "first" else None)
        metrics = mean_metrics(_confusions(scored[grasps], threshold), beta)
        out.append(MultiGraspRow(grasps, threshold, metrics, len(cables)))
    return out


def _paper_cell(value: float, paper: float | None) -> str:
    return f"{value:.4f}" if paper is None else f"{value:.4f} ({paper:.4f})"


def table_viii_markdown(rows: Sequence[MultiGraspRow], with_paper: bool = True) -> str:
    """Table VIII analogue as Markdown (the paper's values in parentheses)."""
    beta = rows[0].metrics.beta if rows else 0.4
    header = ["Grasps @ action thr.", "Recall", "Precision", f"F_{beta:g}", "IoU"]
    body = []
    for r in rows:
        m = r.metrics
        paper = r.paper if with_paper else None
        values = (m.recall, m.precision, m.f_beta, m.iou)
        body.append(
            [r.label]
            + [_paper_cell(v, None if paper is None else paper[i]) for i, v in enumerate(values)]
        )
    return markdown_table(header, body)


def table_viii_csv_rows(rows: Sequence[MultiGraspRow]) -> list[dict]:
    """CSV rows of Table VIII with the paper's values."""
    out = []
    for r in rows:
        paper = r.paper or (None,) * 4
        out.append(
            {
                "grasps": r.grasps,
                "action_threshold": r.threshold,
                "n_cables": r.n_cables,
                "recall": round(r.metrics.recall, 4),
                "precision": round(r.metrics.precision, 4),
                "f_beta": round(r.metrics.f_beta, 4),
                "iou": round(r.metrics.iou, 4),
                "beta": r.metrics.beta,
                "paper_recall": "" if paper[0] is None else paper[0],
                "paper_precision": "" if paper[1] is None else paper[1],
                "paper_f_beta": "" if paper[2] is None else paper[2],
                "paper_iou": "" if paper[3] is None else paper[3],
            }
        )
    return out


@dataclass(frozen=True)
class GraspCurvePoint:
    """Fig. 5: mean metrics after ``grasps`` grasps at one action threshold.

    Attributes
    ----------
    grasps : int
    n_reached : int
        Cables explored with at least ``grasps`` grasps.
    carried : SegmentationMetrics
        Mean over all cables; a cable with fewer grasps keeps its last result.
    reached : SegmentationMetrics or None
        Mean over the ``n_reached`` cables only.
    """

    grasps: int
    n_reached: int
    carried: SegmentationMetrics
    reached: SegmentationMetrics | None


def grasp_curve(
    cables: Sequence[MultiGraspCable], threshold: int = 2, beta: float = 0.4
) -> list[GraspCurvePoint]:
    """Mean metrics against the number of grasps (Fig. 5 of the MCor paper: threshold 2)."""
    if not cables:
        raise InputError("cables: expected at least one explored cable")
    top = max(c.n_grasps for c in cables)
    out = []
    for g in range(1, top + 1):
        conf = _confusions(_scored_votes(cables, g), threshold)
        # a cable reaching g grasps is scored on the same votes in both means
        reached = [k for c, k in zip(cables, conf, strict=True) if c.n_grasps >= g]
        out.append(
            GraspCurvePoint(
                g,
                len(reached),
                mean_metrics(conf, beta),
                mean_metrics(reached, beta) if reached else None,
            )
        )
    return out


def grasp_curve_markdown(points: Sequence[GraspCurvePoint]) -> str:
    """Fig. 5 data as a Markdown table."""
    beta = points[0].carried.beta if points else 0.4
    header = [
        "Grasps",
        "Cables reaching it",
        "Recall",
        "Precision",
        f"F_{beta:g}",
        "IoU",
        f"F_{beta:g} (reaching cables only)",
    ]
    rows = []
    for p in points:
        m = p.carried
        rows.append(
            [
                str(p.grasps),
                str(p.n_reached),
                f"{m.recall:.4f}",
                f"{m.precision:.4f}",
                f"{m.f_beta:.4f}",
                f"{m.iou:.4f}",
                "–" if p.reached is None else f"{p.reached.f_beta:.4f}",
            ]
        )
    return markdown_table(header, rows)


def grasp_curve_csv_rows(points: Sequence[GraspCurvePoint]) -> list[dict]:
    rows = []
    for p in points:
        row = {"grasps": p.grasps, "n_reached": p.n_reached}
        row.update({k: round(v, 4) for k, v in p.carried.as_dict().items()})
        row["f_beta_reached"] = "" if p.reached is None else round(p.reached.f_beta, 4)
        rows.append(row)
    return rows


def metrics_json(m: SegmentationMetrics) -> dict[str, float]:
    """A metrics record for JSON summaries, every value rounded to 4 decimals."""
    return {k: round(float(v), 4) for k, v in m.as_dict().items()}


def table_viii_json_rows(rows: Sequence[MultiGraspRow]) -> list[dict]:
    """Table VIII rows for JSON summaries: ``grasps``, ``threshold`` and the rounded metrics."""
    return [{"grasps": r.grasps, "threshold": r.threshold, **metrics_json(r.metrics)} for r in rows]


def grasp_curve_json_rows(points: Sequence[GraspCurvePoint]) -> list[dict]:
    """Fig. 5 points for JSON summaries: ``grasps``, ``n_reached`` and the rounded metrics."""
    return [
        {"grasps": p.grasps, "n_reached": p.n_reached, **metrics_json(p.carried)} for p in points
    ]


@dataclass(frozen=True)
class MultiGraspTables:
    """Tables VII, VIII and the Fig. 5 curve of a set of explored cables."""

    table_vii: dict[str, ProposalCounts]
    table_viii: list[MultiGraspRow]
    curve: list[GraspCurvePoint]


def multigrasp_tables(
    cables: Sequence[MultiGraspCable], beta: float = 0.4, curve_threshold: int = 2
) -> MultiGraspTables:
    """Table VII (:func:`table_vii`), Table VIII (:func:`table_viii`) and Fig. 5
    (:func:`grasp_curve` at ``curve_threshold``) of ``cables`` at ``beta``."""
    return MultiGraspTables(
        table_vii(cables),
        table_viii(cables, beta),
        grasp_curve(cables, curve_threshold, beta),
    )


def grasp_curve_figure(points: Sequence[GraspCurvePoint], threshold: int = 2):
    """Fig. 5 analogue: mean recall, precision, F-beta and IoU against the number of grasps.

    Returns a :class:`matplotlib.figure.Figure` (Agg canvas attached); the
    paper's all-grasps values at threshold 2 are drawn as dotted lines.
    """
    from cablekit.evaluate.figures import new_figure

    fig = new_figure(5.0, 3.4)
    ax = fig.add_subplot(1, 1, 1)
    g = [p.grasps for p in points]
    beta = points[0].carried.beta if points else 0.4
    for key, label, colour in (
        ("recall", "Recall", "tab:blue"),
        ("precision", "Precision", "tab:orange"),
        ("f_beta", f"F$_{{{beta:g}}}$", "tab:green"),
        ("iou", "IoU", "tab:red"),
    ):
        ax.plot(g, [getattr(p.carried, key) for p in points], "o-", color=colour, label=label)
    paper = PAPER_TABLE_VIII.get(("all", threshold))
    if paper is not None:
        for value, colour in zip(
            paper, ("tab:blue", "tab:orange", "tab:green", "tab:red"), strict=True
        ):
            ax.axhline(value, color=colour, linestyle=":", linewidth=0.8)
    ax.set_xlabel("number of grasps")
    ax.set_ylabel(f"mean over cables (action thr. {threshold})")
    ax.set_xticks(g)
    ax.set_ylim(0.0, 1.0)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Multi-grasp MCor (dotted: paper, all grasps)", fontsize=9)
    fig.tight_layout()
    return fig
