"""Threshold search on the validation split (Table III of paper 000).

For each beta, the thresholds of each method are the grid point that
maximises the mean over validation sequences of F-beta of the **union** of the
per-action masks (Sec. V: "The predicted segmentation of each sequence was the
union of the segmentations from both actions").

The search never builds a mask per grid point. Per sequence and action, each
pixel's score is turned into a bin index b = the number of grid thresholds it
exceeds (``searchsorted``), so "pixel passes threshold t_i" is "b > i":

- one threshold (MSeg tau_s, ablation std_min): the union passes t_i iff
  max_a b_a > i, the intersection iff min_a b_a > i; a histogram of the bins
  and a reversed cumulative sum give the true- and false-positive counts at
  every grid point at once;
- two thresholds (MCor c0_min, R2_min): a pixel of action a passes (x_i, y_j)
  iff bx_a > i and by_a > j. The union of the actions' masks is not a 2D
  cumulative histogram of the per-pixel maxima (a pixel may pass through c0 of
  one action and R^2 of the other), but inclusion-exclusion is exact:
  |U_a M_a| = sum over non-empty action subsets S of (-1)^(|S|+1) |n_{a in S} M_a|,
  and the intersection over S passes iff (min_S bx, min_S by) > (i, j), a 2D
  reversed cumulative histogram. Two actions need three histograms.

Only pixels that pass the loosest grid point enter the histograms, so a search
over a 301 x 201 MCor grid on eight 1280x720 sequences takes about a second.
Ties (equal mean F-beta) go to the first grid point in order: the lowest
thresholds.

The prior methods (``mcor_prior``, ``mseg_prior``) add the prior's threshold
``prior_min`` as one more searched dimension. The prior is the same for every
action, so ``n_{a in S} (M_a n G) = (n_{a in S} M_a) n G`` and the same
inclusion-exclusion is exact with one more histogram axis (:func:`counts_nd`).
Their c0 / R^2 grids are coarser (steps of 0.01) to keep the 3D counts small;
the prior's grid is 0 to 0.95 in steps of 0.05 (reported in Table III).

Objective (``objective``): ``"mean"`` is the paper's mean over validation
sequences of F-beta; ``"pooled"`` is F-beta of the confusion counts summed
over every validation pixel, which a single small or empty sequence cannot
dominate (more robust with few validation sequences).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from cablekit.errors import InputError
from cablekit.evaluate.metrics import PAPER_BETAS, SegmentationMetrics, recall_precision_f_iou
from cablekit.evaluate.scores import ALL_METHODS, METHOD_THRESHOLDS, METHODS, SequenceScores
from cablekit.interactive.result import threshold_in_dtype


def _grid(stop: float, step: float) -> np.ndarray:
    """Thresholds 0, step, ..., stop (inclusive), rounded to 4 decimals."""
    return np.round(np.arange(0.0, stop + 1e-9, step), 4)


def _default_tau_s() -> np.ndarray:
    return _grid(1.0, 0.005)


def _default_c0() -> np.ndarray:
    return _grid(1.5, 0.005)


def _default_r2() -> np.ndarray:
    return _grid(1.0, 0.005)


def _default_prior() -> np.ndarray:
    return _grid(0.95, 0.05)


def _coarse_c0() -> np.ndarray:
    return _grid(1.5, 0.01)


def _coarse_r2() -> np.ndarray:
    return _grid(1.0, 0.01)


#: Search objectives of :func:`best_thresholds`.
OBJECTIVES = ("mean", "pooled")


@dataclass(frozen=True)
class SearchGrids:
    """Grids of candidate thresholds (increasing).

    Attributes
    ----------
    tau_s : (n,) float
        MSeg relative count thresholds, default 0 to 1 in steps of 0.005.
    c0_min : (nx,) float
        MCor interactivity thresholds, default 0 to 1.5 in steps of 0.005.
    r2_min : (ny,) float
        MCor coefficient-of-determination thresholds, default 0 to 1 in steps of 0.005.
    std_min : (n,) float or None
        Ablation thresholds on std(d_phi); None: 401 values from 0 to the 99.9th
        percentile of the validation images' finite positive values.
    prior_min : (n,) float
        Cable-prior gates of the prior methods, default 0 to 0.95 in steps of 0.05.
    prior_c0_min, prior_r2_min : (n,) float
        The c0_min and R2_min grids of ``mcor_prior`` (default steps of 0.01).
    """

    tau_s: np.ndarray = field(default_factory=_default_tau_s)
    c0_min: np.ndarray = field(default_factory=_default_c0)
    r2_min: np.ndarray = field(default_factory=_default_r2)
    std_min: np.ndarray | None = None
    prior_min: np.ndarray = field(default_factory=_default_prior)
    prior_c0_min: np.ndarray = field(default_factory=_coarse_c0)
    prior_r2_min: np.ndarray = field(default_factory=_coarse_r2)


@dataclass(frozen=True)
class ThresholdChoice:
    """The thresholds a search chose for one method and beta, with their validation metrics."""

    method: str
    beta: float
    thresholds: dict[str, float]
    validation: SegmentationMetrics


# --- counting passes ------------------------------------------------------------------------


def pass_bins(values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Number of grid thresholds each value strictly exceeds (NaN exceeds none).

    ``value > grid[i]`` iff ``i < pass_bins(value, grid)``.

    Parameters
    ----------
    values : (...) float
    grid : (n,) increasing float

    Returns
    -------
    (...) int64 in 0..n
    """
    g = threshold_in_dtype(grid, values)
    v = np.asarray(values)
    if np.issubdtype(v.dtype, np.integer):
        v = v.astype(g.dtype)
    bins = np.searchsorted(g, v, side="left")
    if np.issubdtype(v.dtype, np.floating):
        bins[np.isnan(v)] = 0
    return bins


def _suffix_counts_1d(bins: np.ndarray, n: int) -> np.ndarray:
    """(n,) counts of bins > i for i = 0..n-1."""
    hist = np.bincount(bins.ravel(), minlength=n + 1)
    return np.cumsum(hist[::-1])[::-1][1:]


def _suffix_counts_2d(bx: np.ndarray, by: np.ndarray, nx: int, ny: int) -> np.ndarray:
    """(nx, ny) counts of (bx > i and by > j)."""
    hist = np.bincount(bx * (ny + 1) + by, minlength=(nx + 1) * (ny + 1)).reshape(nx + 1, ny + 1)
    suffix = hist[::-1, ::-1].cumsum(axis=0).cumsum(axis=1)[::-1, ::-1]
    return suffix[1:, 1:]


def counts_1d(
    bins: np.ndarray, ground_truth: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """True/false-positive counts over a 1D grid, for the union and the intersection.

    Parameters
    ----------
    bins : (A, H, W) int
        :func:`pass_bins` of each action's score image.
    ground_truth : (H, W) bool
    n : int
        Grid length.

    Returns
    -------
    tp_union, fp_union, tp_inter, fp_inter : (n,) int64
    """
    gt = np.asarray(ground_truth, bool)
    union = bins.max(axis=0)
    inter = bins.min(axis=0)
    return (
        _suffix_counts_1d(union[gt], n),
        _suffix_counts_1d(union[~gt], n),
        _suffix_counts_1d(inter[gt], n),
        _suffix_counts_1d(inter[~gt], n),
    )


def counts_2d(
    bx: np.ndarray, by: np.ndarray, ground_truth: np.ndarray, shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """True/false-positive counts over a 2D grid, union (inclusion-exclusion) and intersection.

    Parameters
    ----------
    bx, by : (A, H, W) int
        :func:`pass_bins` of |c0| on the c0_min grid and of R^2 on the R2_min grid.
    ground_truth : (H, W) bool
    shape : (nx, ny)
        Grid lengths.

    Returns
    -------
    tp_union, fp_union, tp_inter, fp_inter : (nx, ny) int64
    """
    nx, ny = shape
    n_actions = bx.shape[0]
    candidate = ((bx > 0) & (by > 0)).any(axis=0)
    gt = np.asarray(ground_truth, bool)[candidate]
    bx = bx[:, candidate]
    by = by[:, candidate]
    tp_u = np.zeros((nx, ny), np.int64)
    fp_u = np.zeros((nx, ny), np.int64)
    tp_i = fp_i = None
    for size in range(1, n_actions + 1):
        sign = 1 if size % 2 else -1
        for subset in itertools.combinations(range(n_actions), size):
            sx = bx[list(subset)].min(axis=0)
            sy = by[list(subset)].min(axis=0)
            tp = _suffix_counts_2d(sx[gt], sy[gt], nx, ny)
            fp = _suffix_counts_2d(sx[~gt], sy[~gt], nx, ny)
            tp_u += sign * tp
            fp_u += sign * fp
            if size == n_actions:
                tp_i, fp_i = tp, fp
    assert tp_i is not None and fp_i is not None
    return tp_u, fp_u, tp_i, fp_i


def _suffix_counts_nd(bins: list[np.ndarray], sizes: tuple[int, ...]) -> np.ndarray:
    """``sizes``-shaped counts of (b_0 > i_0 and b_1 > i_1 and ...), bins (n,) int each."""
    shape = tuple(n + 1 for n in sizes)
    flat = np.ravel_multi_index(tuple(bins), shape)
    hist = np.bincount(flat, minlength=int(np.prod(shape))).reshape(shape)
    for axis in range(len(shape)):
        hist = np.flip(np.cumsum(np.flip(hist, axis), axis=axis), axis)
    return hist[(slice(1, None),) * len(shape)]


def counts_nd(
    action_bins: list[np.ndarray],
    pixel_bins: list[np.ndarray],
    ground_truth: np.ndarray,
    sizes: tuple[int, ...],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Confusion counts over a grid of per-action thresholds and per-pixel gates.

    A pixel of action a passes grid point (i_1, ..., j_1, ...) iff every
    per-action bin exceeds its i and every per-pixel bin its j; the union over
    the actions is counted exactly by inclusion-exclusion (module docstring).

    Parameters
    ----------
    action_bins : list of (A, H, W) int
        :func:`pass_bins` of each per-action score on its grid.
    pixel_bins : list of (H, W) int
        :func:`pass_bins` of each action-independent score (the prior).
    ground_truth : (H, W) bool
    sizes : tuple of int
        Grid lengths, action grids first.

    Returns
    -------
    tp_union, fp_union, tp_inter, fp_inter : (*sizes) int64
    """
    n_actions = action_bins[0].shape[0]
    candidate = np.all([(b > 0) for b in action_bins], axis=0).any(axis=0)
    for b in pixel_bins:
        candidate &= b > 0
    gt = np.asarray(ground_truth, bool)[candidate]
    a_bins = [b[:, candidate] for b in action_bins]
    p_bins = [b[candidate] for b in pixel_bins]
    tp_u = np.zeros(sizes, np.int64)
    fp_u = np.zeros(sizes, np.int64)
    tp_i = fp_i = None
    for size in range(1, n_actions + 1):
        sign = 1 if size % 2 else -1
        for subset in itertools.combinations(range(n_actions), size):
            both = [b[list(subset)].min(axis=0) for b in a_bins] + p_bins
            tp = _suffix_counts_nd([b[gt] for b in both], sizes)
            fp = _suffix_counts_nd([b[~gt] for b in both], sizes)
            tp_u += sign * tp
            fp_u += sign * fp
            if size == n_actions:
                tp_i, fp_i = tp, fp
    assert tp_i is not None and fp_i is not None
    return tp_u, fp_u, tp_i, fp_i


# --- per method -----------------------------------------------------------------------------


@dataclass
class GridCounts:
    """Confusion counts of every validation sequence at every grid point of one method.

    Attributes
    ----------
    method : str
    grids : dict name -> (n_k,) float
        The grid of each threshold, in :data:`~cablekit.evaluate.scores.METHOD_THRESHOLDS` order.
    tp_union, fp_union, tp_inter, fp_inter : (n_sequences, *grid shape) int64
    positives : (n_sequences,) int64
        Ground-truth pixel count of each sequence.
    """

    method: str
    grids: dict[str, np.ndarray]
    tp_union: np.ndarray
    fp_union: np.ndarray
    tp_inter: np.ndarray
    fp_inter: np.ndarray
    positives: np.ndarray

    def metrics(
        self, beta: float, combine: str = "union"
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per-sequence recall, precision, F-beta, IoU at every grid point: (n_seq, *grid)."""
        tp, fp = (
            (self.tp_union, self.fp_union) if combine == "union" else (self.tp_inter, self.fp_inter)
        )
        pos = self.positives.reshape((-1,) + (1,) * (tp.ndim - 1))
        return recall_precision_f_iou(tp, fp, pos - tp, beta)

    def pooled_metrics(
        self, beta: float, combine: str = "union"
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Recall, precision, F-beta, IoU of the counts summed over sequences: (*grid)."""
        tp, fp = (
            (self.tp_union, self.fp_union) if combine == "union" else (self.tp_inter, self.fp_inter)
        )
        tp, fp = tp.sum(axis=0), fp.sum(axis=0)
        return recall_precision_f_iou(tp, fp, int(self.positives.sum()) - tp, beta)


def _sequence_counts(
    scores: SequenceScores, method: str, grids: dict[str, np.ndarray]
) -> tuple[np.ndarray, ...]:
    gt = scores.ground_truth
    if method in ("mcor_prior", "mseg_prior"):
        return _prior_counts(scores, method, grids)
    if method == "mcor":
        bx = pass_bins(np.abs(scores.c0), grids["c0_min"])
        by = pass_bins(scores.r2, grids["r2_min"])
        return counts_2d(bx, by, gt, (len(grids["c0_min"]), len(grids["r2_min"])))
    if method == "mseg":
        tau = grids["tau_s"]
        bins = np.stack(
            [
                pass_bins(scores.mseg_count[a], tau * float(scores.n_samples[a]))
                for a in range(scores.n_actions)
            ]
        )
        return counts_1d(bins, gt, len(tau))
    if method == "flowstd":
        return counts_1d(pass_bins(scores.flow_std, grids["std_min"]), gt, len(grids["std_min"]))
    raise InputError(f"method: expected one of {ALL_METHODS}, got {method!r}")


def _prior_counts(
    scores: SequenceScores, method: str, grids: dict[str, np.ndarray]
) -> tuple[np.ndarray, ...]:
    """:func:`counts_nd` of a prior method: its scores per action, the prior per pixel."""
    from cablekit.interactive.result import soft_scores

    if scores.prior is None:
        raise InputError(f"{scores.name}: method {method} needs a cable prior")
    prior = scores.prior
    bp = pass_bins(prior, grids["prior_min"])
    if method == "mcor_prior":
        c0 = soft_scores(scores.c0, prior) if scores.prior_soft else np.abs(scores.c0)
        bx = pass_bins(c0, grids["c0_min"])
        by = pass_bins(scores.r2, grids["r2_min"])
        sizes = (len(grids["c0_min"]), len(grids["r2_min"]), len(grids["prior_min"]))
        return counts_nd([bx, by], [bp], scores.ground_truth, sizes)
    tau = grids["tau_s"]
    count = soft_scores(scores.mseg_count, prior) if scores.prior_soft else scores.mseg_count
    bins = np.stack(
        [pass_bins(count[a], tau * float(scores.n_samples[a])) for a in range(scores.n_actions)]
    )
    return counts_nd([bins], [bp], scores.ground_truth, (len(tau), len(grids["prior_min"])))


def default_std_grid(sequences: list[SequenceScores], n: int = 401) -> np.ndarray:
    """Ablation grid: n values from 0 to the 99.9th percentile of the finite positive std values."""
    values = np.concatenate([s.flow_std[np.isfinite(s.flow_std)].ravel() for s in sequences])
    values = values[values > 0]
    top = float(np.quantile(values, 0.999)) if values.size else 1.0
    return np.linspace(0.0, top, n)


def method_grids(
    method: str, grids: SearchGrids, sequences: list[SequenceScores]
) -> dict[str, np.ndarray]:
    """The named threshold grids of one method, in :data:`METHOD_THRESHOLDS` order.

    The ablation's ``std_min`` grid defaults to :func:`default_std_grid` of ``sequences``.
    """
    if method not in METHOD_THRESHOLDS:
        raise InputError(f"method: expected one of {ALL_METHODS}, got {method!r}")
    named = {}
    for name in METHOD_THRESHOLDS[method]:
        field_name = f"prior_{name}" if method == "mcor_prior" and name != "prior_min" else name
        grid = getattr(grids, field_name)
        named[name] = np.asarray(default_std_grid(sequences) if grid is None else grid)
    return named


def grid_counts(
    sequences: list[SequenceScores], method: str, grids: SearchGrids | None = None
) -> GridCounts:
    """Confusion counts of ``method`` at every grid point on every sequence."""
    if not sequences:
        raise InputError("sequences: the threshold search needs at least one validation sequence")
    named = method_grids(method, grids or SearchGrids(), sequences)
    for name, g in named.items():
        if g.ndim != 1 or g.size == 0 or np.any(np.diff(g) <= 0):
            raise InputError(f"{name} grid: expected a non-empty increasing 1D array")
    per_seq = [_sequence_counts(s, method, named) for s in sequences]
    stacked = [np.stack(c) for c in zip(*per_seq, strict=True)]
    positives = np.array([int(np.count_nonzero(s.ground_truth)) for s in sequences])
    return GridCounts(method, named, *stacked, positives)


def best_thresholds(counts: GridCounts, beta: float, objective: str = "mean") -> ThresholdChoice:
    """The grid point maximising the union's F-beta (first one on ties).

    ``objective`` "mean" (the paper's): the mean over sequences; "pooled": of the
    counts summed over sequences. The returned validation metrics are the
    per-sequence means at the chosen point either way.
    """
    if objective not in OBJECTIVES:
        raise InputError(f"objective: expected one of {', '.join(OBJECTIVES)}, got {objective!r}")
    recall, precision, f_beta, iou = counts.metrics(beta, "union")
    goal = f_beta.mean(axis=0) if objective == "mean" else counts.pooled_metrics(beta)[2]
    flat = int(np.argmax(goal))
    index = np.unravel_index(flat, goal.shape)
    thresholds = {
        name: float(grid[i]) for (name, grid), i in zip(counts.grids.items(), index, strict=True)
    }
    at = (slice(None), *index)
    validation = SegmentationMetrics(
        float(recall[at].mean()),
        float(precision[at].mean()),
        float(f_beta[at].mean()),
        float(iou[at].mean()),
        float(beta),
    )
    return ThresholdChoice(counts.method, float(beta), thresholds, validation)


def search_thresholds(
    sequences: list[SequenceScores],
    betas: tuple[float, ...] = PAPER_BETAS,
    methods: tuple[str, ...] = METHODS,
    grids: SearchGrids | None = None,
    objective: str = "mean",
) -> dict[tuple[str, float], ThresholdChoice]:
    """Table III: per method and beta, the thresholds maximising mean F-beta of the union.

    Parameters
    ----------
    sequences : list of SequenceScores
        The validation split.
    betas : tuple of float
        F-beta weights (default 1.0, 0.5, 0.4, 0.3 as in the paper).
    methods : tuple of str
        Any of "mseg", "flowstd", "mcor".
    grids : SearchGrids, optional
    objective : str
        "mean" (the paper's) or "pooled" (:func:`best_thresholds`).

    Returns
    -------
    dict (method, beta) -> ThresholdChoice
    """
    return search_with_counts(sequences, betas, methods, grids, objective)[0]


def search_with_counts(
    sequences: list[SequenceScores],
    betas: tuple[float, ...] = PAPER_BETAS,
    methods: tuple[str, ...] = METHODS,
    grids: SearchGrids | None = None,
    objective: str = "mean",
) -> tuple[dict[tuple[str, float], ThresholdChoice], dict[str, GridCounts]]:
    """:func:`search_thresholds` that also returns each method's :class:`GridCounts`
    (e.g. to plot the validation F-beta surface)."""
    out: dict[tuple[str, float], ThresholdChoice] = {}
    all_counts: dict[str, GridCounts] = {}
    for method in methods:
        counts = grid_counts(sequences, method, grids)
        all_counts[method] = counts
        for beta in betas:
            out[(method, float(beta))] = best_thresholds(counts, beta, objective)
    return out, all_counts
