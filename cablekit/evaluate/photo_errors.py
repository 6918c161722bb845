"""Where a cable mask is wrong on labelled real photos: by cable width, cable colour, background.

A folder of labelled photos holds ``images/`` and ``masks/`` (same stems, any
extension; > 127 = cable), as ``../shared/data/real_photos_validation`` does.
Three breakdowns point at the next change to the model or its data:

* **width**: each labelled pixel takes the width of the cable it is on, twice
  the distance to the background at the nearest skeleton pixel; the recall per
  width bin says whether thin wires or wide hoses are missed;
* **colour**: each labelled pixel's colour class (dark, white or grey, red or
  orange, yellow, green, blue, other; HSV of the photo) and its recall;
* **background**: each pixel more than :data:`NEAR_PX` from every labelled cable
  is *smooth* (out of focus or a plain surface: the local mean of the absolute
  Laplacian below :data:`SMOOTH_LAPLACIAN`) or *textured*; the share of each
  kind that is called cable says which backgrounds the false positives are on.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from cablekit.errors import InputError

#: Width bins (px, upper bounds; the last is open).
WIDTH_BINS = (4.0, 8.0, 16.0)
#: Colour classes of :func:`colour_classes`, in order.
COLOURS = ("dark", "white/grey", "red/orange", "yellow", "green", "blue", "other")
#: Pixels farther than this (px) from every labelled cable are background.
NEAR_PX = 3.0
#: Below this local mean |Laplacian| (8-bit grey levels) a background pixel is smooth.
SMOOTH_LAPLACIAN = 10.0
PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png")


@dataclass
class LabelledPhoto:
    """One labelled photo: ``rgb`` (H, W, 3) uint8 and ``truth`` (H, W) bool."""

    name: str
    rgb: np.ndarray
    truth: np.ndarray


def read_labelled_photos(folder: Path) -> list[LabelledPhoto]:
    """The photos of ``folder/images`` with their masks from ``folder/masks`` (sorted by name).

    Raises
    ------
    InputError
        When a folder is missing, a photo has no mask, or a file cannot be decoded.
    """
    folder = Path(folder)
    images, masks = folder / "images", folder / "masks"
    if not images.is_dir() or not masks.is_dir():
        raise InputError(f"{folder}: expected images/ and masks/ folders")
    out = []
    for path in sorted(p for p in images.iterdir() if p.suffix.lower() in PHOTO_SUFFIXES):
        match = sorted(masks.glob(path.stem + ".*"))
        if not match:
            raise InputError(f"{path}: no mask {masks / path.stem}.*")
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        grey = cv2.imread(str(match[0]), cv2.IMREAD_GRAYSCALE)
        if bgr is None or grey is None:
            raise InputError(f"{path if bgr is None else match[0]}: cannot decode the image")
        if grey.shape != bgr.shape[:2]:
            raise InputError(f"{match[0]}: mask {grey.shape} does not match the photo")
        out.append(LabelledPhoto(path.stem, np.ascontiguousarray(bgr[:, :, ::-1]), grey > 127))
    if not out:
        raise InputError(f"{images}: no photos")
    return out


def cable_widths(truth: np.ndarray) -> np.ndarray:
    """Width (px) of the cable under each labelled pixel, ``(H, W)`` float32 (0 elsewhere)."""
    from skimage.morphology import skeletonize

    t8 = truth.astype(np.uint8)
    dist = cv2.distanceTransform(np.pad(t8, 1), cv2.DIST_L2, 5)[1:-1, 1:-1]
    skeleton = skeletonize(truth)
    if not skeleton.any():
        return np.zeros(truth.shape, np.float32)
    _, nearest = cv2.distanceTransformWithLabels(
        (~skeleton).astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
    )
    ys, xs = np.nonzero(skeleton)
    width_of_label = np.zeros(nearest.max() + 1, np.float32)
    width_of_label[nearest[ys, xs]] = 2.0 * dist[ys, xs]
    return np.where(truth, width_of_label[nearest], 0.0).astype(np.float32)


def colour_classes(rgb: np.ndarray) -> np.ndarray:
    """Index into :data:`COLOURS` of each pixel, ``(H, W)`` int (HSV of a 3x3 median)."""
    hsv = cv2.cvtColor(cv2.medianBlur(rgb, 3), cv2.COLOR_RGB2HSV).astype(np.int32)
    h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    out = np.full(h.shape, COLOURS.index("other"))
    hue_classes = (
        ((h < 20) | (h >= 160), "red/orange"),
        ((h >= 20) & (h < 35), "yellow"),
        ((h >= 35) & (h < 85), "green"),
        ((h >= 85) & (h < 135), "blue"),
    )
    for cond, name in hue_classes:
        out[cond] = COLOURS.index(name)
    out[s < 50] = COLOURS.index("white/grey")
    out[v < 60] = COLOURS.index("dark")
    return out


def smooth_background(rgb: np.ndarray) -> np.ndarray:
    """Whether each pixel lies on a smooth surface (out of focus or plain), ``(H, W)`` bool."""
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    lap = np.abs(cv2.Laplacian(grey, cv2.CV_32F, ksize=3))
    return cv2.GaussianBlur(lap, (0, 0), 4.0) < SMOOTH_LAPLACIAN


@dataclass
class ErrorCounts:
    """Pixel counts summed over photos: per width bin and colour ``[labelled, found]``, per
    background kind ``[pixels, called cable]`` (``smooth``, ``textured``)."""

    width: np.ndarray
    colour: np.ndarray
    background: np.ndarray

    @classmethod
    def empty(cls) -> ErrorCounts:
        return cls(
            np.zeros((len(WIDTH_BINS) + 1, 2), np.int64),
            np.zeros((len(COLOURS), 2), np.int64),
            np.zeros((2, 2), np.int64),
        )

    def add(self, photo: LabelledPhoto, called: np.ndarray) -> None:
        """Count one photo's ``called`` ``(H, W)`` bool mask."""
        truth = photo.truth
        bins = np.digitize(cable_widths(truth)[truth], WIDTH_BINS, right=True)
        found = called[truth]
        self.width += _counts(bins, found, len(WIDTH_BINS) + 1)
        self.colour += _counts(colour_classes(photo.rgb)[truth], found, len(COLOURS))
        far = cv2.distanceTransform((~truth).astype(np.uint8), cv2.DIST_L2, 5) > NEAR_PX
        kind = np.where(smooth_background(photo.rgb), 0, 1)[far]
        self.background += _counts(kind, called[far], 2)


def _counts(index: np.ndarray, hit: np.ndarray, n: int) -> np.ndarray:
    """``[[count, hits], ...]`` of each index value ``0 .. n - 1``."""
    return np.stack(
        [np.bincount(index, minlength=n)[:n], np.bincount(index[hit], minlength=n)[:n]], 1
    )


def width_labels() -> list[str]:
    """Names of the width bins, e.g. ``"<= 4 px"`` and ``"> 16 px"``."""
    lo = [f"<= {WIDTH_BINS[0]:g} px"]
    mid = [f"{a:g}-{b:g} px" for a, b in itertools.pairwise(WIDTH_BINS)]
    return lo + mid + [f"> {WIDTH_BINS[-1]:g} px"]


def error_tables(counts: ErrorCounts) -> str:
    """The three breakdowns as Markdown tables."""

    def share(a: int, b: int) -> str:
        return f"{a / b:.3f}" if b else "-"

    total = max(int(counts.width[:, 0].sum()), 1)
    lines = ["| cable width | share of cable pixels | recall |", "| --- | --- | --- |"]
    for name, (n, hit) in zip(width_labels(), counts.width, strict=True):
        lines.append(f"| {name} | {n / total:.3f} | {share(hit, n)} |")
    lines += ["", "| cable colour | share of cable pixels | recall |", "| --- | --- | --- |"]
    for name, (n, hit) in zip(COLOURS, counts.colour, strict=True):
        lines.append(f"| {name} | {n / total:.3f} | {share(hit, n)} |")
    fp = max(int(counts.background[:, 1].sum()), 1)
    lines += [
        "",
        "| background (> 3 px from cable) | share of background | called cable | share of false positives |",
        "| --- | --- | --- | --- |",
    ]
    bg = max(int(counts.background[:, 0].sum()), 1)
    for name, (n, hit) in zip(("smooth", "textured"), counts.background, strict=True):
        lines.append(f"| {name} | {n / bg:.3f} | {share(hit, n)} | {hit / fp:.3f} |")
    return "\n".join(lines)
