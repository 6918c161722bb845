"""Figures of the evaluation report: Fig. 4-style panels, the validation F-beta surface.

Functions build :class:`matplotlib.figure.Figure` objects with the Agg canvas
attached, without pyplot (no global state, no display needed); the caller
saves them (``fig.savefig(path)``).
"""

from __future__ import annotations

import itertools

import numpy as np

from cablekit.errors import InputError
from cablekit.evaluate.scores import METHOD_LABELS


def new_figure(width: float, height: float, dpi: int = 100):
    """A matplotlib Figure of ``width x height`` inches with the Agg canvas (no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _dimmed_grey(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) float grey version of an RGB image at half brightness (so that green votes
    stand out even on green cables)."""
    grey = 0.5 * (0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2])
    return np.repeat(grey[..., None], 3, axis=2)


def vote_colours(target_rgb: np.ndarray, votes: np.ndarray, max_votes: int) -> np.ndarray:
    """The target image in dimmed grey, with V(p) > 0 in shades of green (Fig. 4 of paper 000).

    Parameters
    ----------
    target_rgb : (H, W, 3) uint8
    votes : (H, W) int
        Vote image V(p).
    max_votes : int
        Votes drawn in the brightest green (the number of actions).

    Returns
    -------
    (H, W, 3) uint8
    """
    rgb = np.asarray(target_rgb, dtype=np.float32)
    if rgb.shape[:2] != np.shape(votes):
        raise InputError(f"votes: expected shape {rgb.shape[:2]}, got {np.shape(votes)}")
    out = _dimmed_grey(rgb)
    voted = votes > 0
    level = np.clip(votes[voted].astype(np.float32) / max(int(max_votes), 1), 0, 1)[:, None]
    dark = np.array([0.0, 110.0, 0.0])
    bright = np.array([120.0, 255.0, 60.0])
    out[voted] = dark + level * (bright - dark)
    return out.astype(np.uint8)


def mask_colours(target_rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The target image in dimmed grey, with the mask in magenta."""
    out = _dimmed_grey(np.asarray(target_rgb, dtype=np.float32))
    out[np.asarray(mask, bool)] = (255.0, 40.0, 220.0)
    return out.astype(np.uint8)


def _zoom_window(
    ground_truth: np.ndarray,
    votes: dict[str, np.ndarray],
    grasp_uv: tuple[float, float] | None,
    margin: float = 0.15,
) -> tuple[slice, slice]:
    """Rows and columns of the box around the ground truth, the votes and the grasp (plus a
    margin), so that a small cable board fills the panel; the whole image when all are empty."""
    h, w = ground_truth.shape
    union = np.asarray(ground_truth, bool).copy()
    for v in votes.values():
        union |= np.asarray(v) > 0
    rr, cc = np.nonzero(union)
    if grasp_uv is not None:
        rr = np.append(rr, round(grasp_uv[1]))
        cc = np.append(cc, round(grasp_uv[0]))
    if rr.size == 0:
        return slice(0, h), slice(0, w)
    r0, r1, c0, c1 = rr.min(), rr.max() + 1, cc.min(), cc.max() + 1
    pad = int(margin * max(r1 - r0, c1 - c0)) + 4
    r0, r1 = max(r0 - pad, 0), min(r1 + pad, h)
    c0, c1 = max(c0 - pad, 0), min(c1 + pad, w)
    return slice(int(r0), int(r1)), slice(int(c0), int(c1))


def sequence_panel(
    target_rgb: np.ndarray,
    ground_truth: np.ndarray,
    votes: dict[str, np.ndarray],
    captions: dict[str, str],
    title: str,
    grasp_uv: tuple[float, float] | None = None,
):
    """A Fig. 4-style row: target image, ground truth, then one vote image per method.

    All panels show the same window: the box around the ground truth, the votes
    and the grasp point, with a margin.

    Parameters
    ----------
    target_rgb : (H, W, 3) uint8
    ground_truth : (H, W) bool
    votes : dict label -> (H, W) int
        Vote images, e.g. {"MSeg": V_mseg, "MCor": V_mcor}, drawn in this order.
    captions : dict label -> str
        Text under each vote image (e.g. the union's precision and recall).
    title : str
    grasp_uv : (u, v) pixel, optional
        The grasp / query point, marked "+" in every panel.

    Returns
    -------
    matplotlib.figure.Figure
    """
    rows, cols = _zoom_window(ground_truth, votes, grasp_uv)
    target_rgb = np.asarray(target_rgb)[rows, cols]
    ground_truth = np.asarray(ground_truth)[rows, cols]
    votes = {k: np.asarray(v)[rows, cols] for k, v in votes.items()}
    if grasp_uv is not None:
        grasp_uv = (grasp_uv[0] - cols.start, grasp_uv[1] - rows.start)
    h, w = ground_truth.shape
    n = 2 + len(votes)
    fig = new_figure(3.2 * n, 3.2 * h / w + 0.7)
    axes = fig.subplots(1, n)
    max_votes = max([int(np.max(v, initial=0)) for v in votes.values()] + [2])
    panels = [
        ("target image", np.asarray(target_rgb), ""),
        ("ground truth", mask_colours(target_rgb, ground_truth), ""),
    ]
    for label, v in votes.items():
        panels.append((label, vote_colours(target_rgb, v, max_votes), captions.get(label, "")))
    for ax, (label, image, caption) in zip(axes, panels, strict=True):
        ax.imshow(image, interpolation="nearest")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel(caption, fontsize=7)
        ax.set_xticks([])
        ax.set_yticks([])
        if grasp_uv is not None:
            ax.plot([grasp_uv[0]], [grasp_uv[1]], marker="+", color="red", ms=10, mew=2)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def beta_labels(
    chosen: dict[float, tuple[float, float]],
    extent: tuple[float, float, float, float],
    step: float = 0.08,
) -> list[tuple[tuple[float, float], str, tuple[float, float]]]:
    """Where :func:`f_beta_surface` writes the beta of each chosen point, so none overlap.

    Betas that chose the same point share one label ("β=0.3, 0.4"). A label sits
    level with its point, beside it on the side facing the middle of the plot (so
    it stays inside the axes); labels on one side that would overlap are pushed
    apart in the order of their points' heights, so their leader lines do not cross.

    Parameters
    ----------
    chosen : dict beta -> (c0_min, R2_min)
    extent : (c0 low, c0 high, R2 low, R2 high)
        The plotted ranges.
    step : float
        Height of one label, a fraction of the axes height.

    Returns
    -------
    list of ((c0, R2), text, (x, y)): each point, its label and the label's centre-left
    (right, for labels left of their point) in axes fractions.
    """
    groups: dict[tuple[float, float], list[float]] = {}
    for beta, point in sorted(chosen.items()):
        groups.setdefault((float(point[0]), float(point[1])), []).append(beta)
    x0, x1, y0, y1 = (float(v) for v in extent)

    def fraction(v: float, lo: float, hi: float) -> float:
        return (v - lo) / (hi - lo) if hi != lo else 0.5

    labels = []
    for point, betas in groups.items():
        fx, fy = fraction(point[0], x0, x1), fraction(point[1], y0, y1)
        x = fx + 0.06 if fx < 0.5 else fx - 0.06
        labels.append([point, "β=" + ", ".join(f"{b:g}" for b in betas), x, fy])
    labels.sort(key=lambda label: (-label[3], -label[2]))  # top to bottom
    for side in (True, False):  # labels right of their points, then left of them
        column = [label for label in labels if (label[2] < 0.5) == side]
        if not column:
            continue
        column[0][3] = min(column[0][3], 1 - step / 2)
        for above, below in itertools.pairwise(column):  # push down ...
            below[3] = min(below[3], above[3] - step)
        column[-1][3] = max(column[-1][3], step / 2)
        for below, above in itertools.pairwise(column[::-1]):  # ... and up from the bottom
            above[3] = max(above[3], below[3] + step)
    return [(point, text, (x, y)) for point, text, x, y in labels]


def f_beta_surface(
    mean_f: np.ndarray,
    c0_grid: np.ndarray,
    r2_grid: np.ndarray,
    chosen: dict[float, tuple[float, float]],
    title: str,
):
    """Heat map of the validation mean F-beta of MCor over (c0_min, R2_min), chosen points marked.

    Parameters
    ----------
    mean_f : (nx, ny) float
        Mean validation F-beta (of one beta) at each grid point.
    c0_grid : (nx,) float
    r2_grid : (ny,) float
    chosen : dict beta -> (c0_min, R2_min)
    title : str
    """
    fig = new_figure(5.5, 4.2)
    ax = fig.subplots()
    im = ax.imshow(
        mean_f.T,
        origin="lower",
        aspect="auto",
        extent=(c0_grid[0], c0_grid[-1], r2_grid[0], r2_grid[-1]),
        cmap="viridis",
    )
    fig.colorbar(im, ax=ax, label="mean F-beta (validation)")
    extent = (c0_grid[0], c0_grid[-1], r2_grid[0], r2_grid[-1])
    for (c0, r2), text, at in beta_labels(chosen, extent):
        # white ring on a black one: visible on the map and, at its edge, on the white page
        ax.plot([c0], [r2], "o", mfc="none", mec="black", mew=3.0, ms=8, clip_on=False)
        ax.plot([c0], [r2], "o", mfc="none", mec="white", mew=1.5, ms=8, clip_on=False)
        ax.annotate(
            text,
            (c0, r2),
            xytext=at,
            textcoords="axes fraction",
            ha="left" if at[0] < 0.5 else "right",
            va="center",
            color="white",
            fontsize=7,
            bbox={"boxstyle": "round,pad=0.2", "fc": "black", "ec": "none", "alpha": 0.6},
            arrowprops={"arrowstyle": "-", "color": "white", "lw": 0.8, "shrinkB": 5},
        )
    ax.set_xlabel("c0_min")
    ax.set_ylabel("R2_min")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def table_iv_bars(rows: list[dict], beta: float, title: str):
    """Grouped bars of recall, precision, F-beta and IoU of each method's union at one beta.

    Parameters
    ----------
    rows : list of dict
        Table IV rows as dicts (``TableIVRow.as_dict()``); the legend names each
        method as the tables do (:data:`~cablekit.evaluate.scores.METHOD_LABELS`).
    beta : float
    title : str
    """
    chosen = [r for r in rows if r["beta"] == beta and r["combine"] == "union"]
    fig = new_figure(6.0, 3.4)
    ax = fig.subplots()
    keys = ("recall", "precision", "f_beta", "iou")
    width = 0.8 / max(len(chosen), 1)
    x = np.arange(len(keys))
    for i, r in enumerate(chosen):
        label = METHOD_LABELS.get(r["method"], r["method"])
        ax.bar(x + i * width, [r[k] for k in keys], width, label=label)
    ax.set_xticks(x + 0.4 - width / 2, ["recall", "precision", f"F{beta:g}", "IoU"])
    ax.set_ylim(0, 1)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig
