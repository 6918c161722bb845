"""Cable scenes with per-cable ground truth, mask defects and the per-cable IoU score.

Used by ``tests/test_instances.py`` and ``benchmarks/bench_instances.py``:

* :func:`draw_cables` rasterises polylines of given widths into a mask and a
  label image (a later cable lies on top: it owns the crossing's pixels);
* :func:`random_scene` draws 1-6 smooth random cables, some looping, some
  running off the image;
* :func:`perturb` adds the defects of a real mask: 1-px holes at crossings,
  specks, 1-px erosion of half the image, small gaps;
* :func:`score` matches predicted and true instances one to one (Hungarian)
  and gives each true cable's IoU.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage
from scipy.optimize import linear_sum_assignment


def draw_cables(
    shape: tuple[int, int], cables: list[tuple[np.ndarray, int]]
) -> tuple[np.ndarray, np.ndarray]:
    """``(mask (H, W) bool, labels (H, W) uint16)`` of polylines ``(points (N, 2) x y, width px)``."""
    labels = np.zeros(shape, dtype=np.uint16)
    for k, (pts, width) in enumerate(cables):
        p = np.round(np.asarray(pts, dtype=np.float64) * 16).astype(np.int32)
        cv2.polylines(labels, [p], False, k + 1, int(width), cv2.LINE_8, shift=4)
    return labels > 0, labels


def random_curve(rng: np.random.Generator, shape: tuple[int, int], width: int) -> np.ndarray:
    """A smooth random centre line ``(N, 2)``, 1 px steps; may loop and leave the image."""
    h, w = shape
    length = rng.uniform(0.5, 1.3) * (h + w)
    s = np.arange(0.0, length, 1.0)
    wave = rng.uniform(80, 300)
    curv = rng.uniform(-1, 1) / wave * np.sin(s / wave + rng.uniform(0, 2 * np.pi))
    curv += rng.uniform(-1, 1) / (3 * wave)
    if rng.random() < 0.35:  # a loop: a turn past a full one, so it crosses itself
        radius = rng.uniform(max(2.5 * width, 20), max(4 * width, 45))
        start = rng.uniform(0.2, 0.6) * length
        turn = 2 * np.pi + rng.uniform(0.5, 1.3)
        inside = (s >= start) & (s < start + turn * radius)
        curv[inside] = rng.choice([-1, 1]) / radius
    heading = rng.uniform(0, 2 * np.pi) + np.cumsum(curv)
    pts = np.column_stack([np.cos(heading), np.sin(heading)]).cumsum(axis=0)
    pts -= pts.mean(axis=0)
    pts += [rng.uniform(0.25, 0.75) * w, rng.uniform(0.25, 0.75) * h]
    return _first_visible_run(pts, shape)


def _first_visible_run(pts: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """The points from just before the curve first enters the image to just after it leaves.

    A curve leaving the image and coming back would be one true cable seen as
    two pieces no method can join.
    """
    h, w = shape
    inside = (pts[:, 0] >= 0) & (pts[:, 0] <= w - 1) & (pts[:, 1] >= 0) & (pts[:, 1] <= h - 1)
    if not inside.any():
        return pts
    first = int(np.argmax(inside))
    out = np.flatnonzero(~inside[first:])
    last = first + int(out[0]) if out.size else len(pts) - 1
    return pts[max(first - 1, 0) : last + 1]


def random_scene(
    rng: np.random.Generator, shape: tuple[int, int], counts: tuple[int, int] = (1, 6)
) -> tuple[np.ndarray, np.ndarray]:
    """``(mask, labels)`` of 1-6 random cables, 3-14 px wide, each with >= 200 px visible."""
    n = int(rng.integers(counts[0], counts[1] + 1))
    cables = []
    while len(cables) < n:
        width = int(rng.integers(3, 15))
        pts = random_curve(rng, shape, width)
        _, lab = draw_cables(shape, [(pts, width)])
        if lab.sum() >= 200:
            cables.append((pts, width))
    return draw_cables(shape, cables)


def crossing_zone(labels: np.ndarray, reach: int = 2) -> np.ndarray:
    """Cable pixels within ``reach`` px of another cable, ``(H, W)`` bool."""
    size = 2 * reach + 1
    top = ndimage.maximum_filter(labels, size=size)
    low = ndimage.minimum_filter(
        np.where(labels > 0, labels, np.iinfo(labels.dtype).max), size=size
    )
    return (labels > 0) & (top != low)


@dataclass(frozen=True)
class Defects:
    """What :func:`perturb` does: hole, speck and gap counts, erosion of the right half."""

    holes: int = 30
    specks: int = 15
    erode_half: bool = True
    gaps: int = 3


HOLES_ONLY = Defects(holes=30, specks=0, erode_half=False, gaps=0)
ALL_DEFECTS = Defects()


def perturb(
    mask: np.ndarray, labels: np.ndarray, rng: np.random.Generator, defects: Defects = ALL_DEFECTS
) -> np.ndarray:
    """A defective copy of ``mask``, ``(H, W)`` bool.

    ``holes`` 1-px holes at crossings (anywhere on the cables without one),
    ``specks`` discs of radius 0.5-2.5 px in the background, 1-px erosion
    (3x3 cross) of the image's right half, and ``gaps`` cuts 2 px wide across
    a cable.
    """
    out = mask.copy()
    h, w = mask.shape
    zone = crossing_zone(labels)
    pool = np.flatnonzero(zone) if zone.any() else np.flatnonzero(mask)
    if defects.holes and pool.size:
        out.ravel()[rng.choice(pool, size=min(defects.holes, pool.size), replace=False)] = False
    for _ in range(defects.specks):
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        if not mask[max(0, y - 4) : y + 5, max(0, x - 4) : x + 5].any():
            out8 = out.view(np.uint8)
            cv2.circle(out8, (x, y), int(rng.integers(0, 3)), 1, -1)
    if defects.erode_half:
        right = out[:, w // 2 :].astype(np.uint8)
        kernel = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
        out[:, w // 2 :] = cv2.erode(right, kernel, borderType=cv2.BORDER_REPLICATE) > 0
    dist = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 5)
    core = np.flatnonzero((dist >= 1.5) & ~zone & (ndimage.maximum_filter(dist, 3) <= dist))
    for idx in rng.choice(core, size=min(defects.gaps, core.size), replace=False):
        y, x = divmod(int(idx), w)
        win = labels[max(0, y - 8) : y + 9, max(0, x - 8) : x + 9] == labels[y, x]
        ys, xs = np.nonzero(win)
        cov = np.cov(np.vstack([xs, ys]))
        _, evecs = np.linalg.eigh(cov)
        normal = evecs[:, 0]
        half = 2.0 * dist[y, x] + 2
        a = np.array([x, y]) - half * normal
        b = np.array([x, y]) + half * normal
        out8 = out.view(np.uint8)
        cv2.line(out8, tuple(int(v) for v in np.round(a)), tuple(int(v) for v in np.round(b)), 0, 2)
    return out


@dataclass(frozen=True)
class Score:
    """Per-cable IoU of one image: ``iou`` per true cable (0 when unmatched), the counts."""

    iou: np.ndarray
    true_count: int
    predicted_count: int

    @property
    def count_right(self) -> bool:
        return self.true_count == self.predicted_count


def score(
    predicted: np.ndarray, truth: np.ndarray, min_area: int = 50, within: np.ndarray | None = None
) -> Score:
    """One-to-one (Hungarian) matching of predicted and true instances by IoU.

    Parameters
    ----------
    predicted, truth : (H, W) int arrays
        Label images, 0 = none.
    min_area : int
        True cables with fewer visible pixels are left out (they poke into the
        image by a few pixels).
    within : (H, W) bool array, optional
        Score only these pixels (e.g. the defective mask given as input).
    """
    pred = predicted.astype(np.int64)
    true = truth.astype(np.int64)
    if within is not None:
        pred = np.where(within, pred, 0)
        true = np.where(within, true, 0)
    area = np.bincount(true.ravel())
    keep = np.flatnonzero(area >= min_area)
    keep = keep[keep > 0]
    remap = np.zeros(area.size, dtype=np.int64)
    remap[keep] = np.arange(1, keep.size + 1)
    true = remap[true]
    n_t, n_p = keep.size, int(pred.max())
    present = np.unique(pred)
    n_pred = int((present > 0).sum())
    if n_t == 0:
        return Score(np.zeros(0), 0, n_pred)
    inter = np.bincount((true * (n_p + 1) + pred).ravel(), minlength=(n_t + 1) * (n_p + 1))
    inter = inter.reshape(n_t + 1, n_p + 1).astype(np.float64)
    t_area, p_area = inter.sum(axis=1), inter.sum(axis=0)
    iou = inter[1:, 1:] / np.maximum(t_area[1:, None] + p_area[None, 1:] - inter[1:, 1:], 1)
    per = np.zeros(n_t)
    if n_p:
        r, c = linear_sum_assignment(-iou)
        per[r] = iou[r, c]
    return Score(per, n_t, n_pred)


def colour_image(labels: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """An RGB photo of a drawn scene, ``(H, W, 3)`` uint8: each cable its own colour.

    A noisy grey background; each cable a random saturated colour with
    per-pixel noise (the label image already shows the upper cable at a
    crossing, so the photo does too).
    """
    h, w = labels.shape
    img = np.clip(rng.normal(rng.uniform(60, 180), 12, (h, w, 3)), 0, 255)
    n = int(labels.max())
    hsv = np.column_stack(
        [rng.permutation(np.linspace(0, 179, max(n, 1), endpoint=False)).astype(int) % 180,
         rng.integers(150, 256, max(n, 1)), rng.integers(120, 256, max(n, 1))]
    ).astype(np.uint8)  # fmt: skip
    colours = cv2.cvtColor(hsv.reshape(-1, 1, 3), cv2.COLOR_HSV2RGB).reshape(-1, 3)
    on = labels > 0
    img[on] = colours[labels[on].astype(int) - 1] + rng.normal(0, 8, (int(on.sum()), 3))
    return np.clip(img, 0, 255).astype(np.uint8)
