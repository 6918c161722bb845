"""The learned cable mask on real photos: IoU on labelled photos, false positives on photos without cable.

**Labelled photos** (``--photos DIR``, default ``../shared/data/real_photos_validation``
beside the repository: 30 real harness photos with hand-made masks, for choosing and
reporting, never for training; skipped when absent): per photo the IoU of every model at
threshold 0.5, their mean and pooled IoU, and where the first model is wrong
(:mod:`cablekit.evaluate.photo_errors`: recall by cable width and colour, false positives
by background). With ``--out`` the worst five photos of the first model go to
``worst.png`` (photo beside its errors: green found, red false, blue missed;
``docs/mask_validation_worst.png``).

**Photos without cable**:

cablekit has no labelled real photos of cables, but scikit-image ships 17 real
photos inside its package (nothing is downloaded). Only the motorcycle garage shows
cables (a few thin ones, well under 1 % of its pixels), so nearly every pixel the
model calls cable (probability > 0.5, the default working width) is a false
positive, and the ideal share is about 0. Some hold thin or tube-like structures
that a cable detector may be forgiven for (whiskers, a gantry's lattice, blood
vessels, pen strokes); the table lists each photo. The photos are split: model
choices use the validation half, and the test half is only reported.

``--quick`` scores one validation and one test photo without cable and three labelled photos.

    .venv/bin/python benchmarks/bench_mask_photos.py [--model A.onnx B.onnx] [--photos DIR]
        [--out DIR] [--quick] [--json FILE]

``--out`` (a new or empty folder) gets, per photo, the photo beside ``cablekit mask --overlay``'s picture of it,
and ``sheet.png``: :data:`SHEET` of them for the first model, two per row (``docs/mask_real_photos.png``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import skimage.data
from machine import Headline, add_arguments, machine_line, report

from cablekit.detect.learned import CableMaskModel, mask_overlay, mask_scores, pooled_iou
from cablekit.detect.learned.model import MODEL_FILE
from cablekit.evaluate.photo_errors import ErrorCounts, error_tables, read_labelled_photos

#: scikit-image's bundled real photos (colour first): what in them looks most like a cable, and
#: the split. Choices between models are made on the validation photos only; the test photos
#: are reported and used for no choice.
PHOTOS = {
    "astronaut": ("a person in a space suit, a flag, a model rocket", "validation"),
    "chelsea": ("a cat's face (whiskers)", "validation"),
    "coffee": ("a cup on a saucer, a spoon, wood", "validation"),
    "rocket": ("a rocket on its pad, lattice towers", "test"),
    "hubble_deep_field": ("galaxies on black", "test"),
    "stereo_motorcycle": ("a motorcycle in a cluttered garage (a few real cables)", "test"),
    "immunohistochemistry": ("stained tissue", "validation"),
    "retina": ("a retina (blood vessels)", "test"),
    "brick": ("a brick wall", "validation"),
    "grass": ("grass (thin blades)", "test"),
    "gravel": ("gravel", "validation"),
    "camera": ("a man with a camera on a tripod", "test"),
    "coins": ("coins", "test"),
    "moon": ("the moon's surface", "validation"),
    "page": ("a printed page", "test"),
    "clock": ("a blurred clock on a plain wall", "validation"),
    "text": ("handwriting and ruled lines on paper", "test"),
}


#: The photos of the sheet.
SHEET = ("astronaut", "coffee", "rocket", "stereo_motorcycle", "camera", "hubble_deep_field")


def photo(name: str) -> np.ndarray:
    """``(H, W, 3)`` uint8 RGB of a scikit-image sample photo (grey ones repeated)."""
    image = getattr(skimage.data, name)()
    if isinstance(image, tuple):  # a stereo pair and its disparity: the left view
        image = image[0]
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    return np.ascontiguousarray(image[..., :3])


def side_by_side(image: np.ndarray, called: np.ndarray) -> np.ndarray:
    """The photo beside ``cablekit mask --overlay``'s picture of the called pixels, BGR."""
    return cv2.cvtColor(
        np.concatenate([image, mask_overlay(image, called)], axis=1), cv2.COLOR_RGB2BGR
    )


def sheet(pictures: list[np.ndarray], height: int = 220, columns: int = 2) -> np.ndarray:
    """Pictures scaled to ``height`` px, ``columns`` per row, rows padded black to one width."""
    scaled = [
        cv2.resize(
            p, (round(p.shape[1] * height / p.shape[0]), height), interpolation=cv2.INTER_AREA
        )
        for p in pictures
    ]
    rows = [np.concatenate(scaled[i : i + columns], axis=1) for i in range(0, len(scaled), columns)]
    width = max(r.shape[1] for r in rows)
    return np.concatenate([np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in rows])


def error_picture(
    image: np.ndarray, called: np.ndarray, truth: np.ndarray, label: str
) -> np.ndarray:
    """The photo beside its errors (green found, red false, blue missed), BGR, labelled."""
    errors = image.copy()
    errors[called & truth] = (0, 200, 0)
    errors[called & ~truth] = (230, 0, 0)
    errors[~called & truth] = (0, 90, 255)
    picture = cv2.cvtColor(np.concatenate([image, errors], axis=1), cv2.COLOR_RGB2BGR)
    cv2.putText(picture, label, (8, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2)
    return picture


def labelled_table(models, names, folder: Path, out: Path | None, quick: bool) -> list[float]:
    """Print the labelled photos' IoU table and the first model's error breakdown; returns
    each model's mean IoU."""
    photos = read_labelled_photos(folder)[: 3 if quick else None]
    print(f"\n{len(photos)} labelled real photos ({folder}), threshold 0.5\n")
    print("| photo | " + " | ".join(names) + " |")
    print("| --- |" + " --- |" * len(models))
    scores: list[list] = []  # per photo, per model
    counts = ErrorCounts.empty()
    firsts = []
    for p in photos:
        called = [model.probability(p.rgb) > 0.5 for model in models]
        scores.append([mask_scores(c, p.truth) for c in called])
        counts.add(p, called[0])
        firsts.append((scores[-1][0].iou, p, called[0]))
        print(f"| {p.name} | " + " | ".join(f"{s.iou:.3f}" for s in scores[-1]) + " |", flush=True)
    means = np.mean([[s.iou for s in row] for row in scores], axis=0)
    print("| **mean** |" + "".join(f" **{m:.3f}** |" for m in means))
    pooled = [pooled_iou([row[k] for row in scores]) for k in range(len(models))]
    print("| pooled |" + "".join(f" {v:.3f} |" for v in pooled))
    print(f"\nWhere {names[0]} is wrong:\n")
    print(error_tables(counts))
    if out is not None:
        worst = sorted(firsts, key=lambda t: t[0])[:5]
        pictures = [error_picture(p.rgb, c, p.truth, f"{p.name}: IoU {v:.2f}") for v, p, c in worst]
        cv2.imwrite(
            str(out / "worst.png"), sheet(pictures, 256, 1), [cv2.IMWRITE_PNG_COMPRESSION, 9]
        )
    return [float(m) for m in means]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, nargs="+", default=[MODEL_FILE], help="ONNX models")
    parser.add_argument("--out", type=Path, default=None, help="folder for overlay pictures")
    parser.add_argument(
        "--photos",
        type=Path,
        default=Path(__file__).resolve().parents[2] / "shared/data/real_photos_validation",
        help="labelled real photos (images/, masks/); default: the shared validation photos",
    )
    add_arguments(parser)
    args = parser.parse_args()
    machine = machine_line()
    print(machine)
    photos = {k: PHOTOS[k] for k in ("astronaut", "rocket")} if args.quick else PHOTOS
    models = [CableMaskModel(path=m) for m in args.model]
    names = [m.parent.name + "/" + m.name if m != MODEL_FILE else "shipped" for m in args.model]
    if args.out is not None:
        if args.out.exists() and any(args.out.iterdir()):
            parser.error(f"--out {args.out}: expected a new or empty folder")
        args.out.mkdir(parents=True, exist_ok=True)
    print("| photo | size | " + " | ".join(names) + " |")
    print("| --- | --- |" + " --- |" * len(models))
    shares, splits, pictures = [], [], []
    for name, (what, split) in photos.items():
        image = photo(name)
        called = [model.probability(image) > 0.5 for model in models]
        shares.append([float(c.mean()) for c in called])
        splits.append(split)
        cells = " | ".join(f"{s:.3f}" for s in shares[-1])
        size = f"{image.shape[1]}x{image.shape[0]}"
        print(f"| {name}: {what} ({split}) | {size} | {cells} |", flush=True)
        if args.out is not None:
            if name in SHEET:
                pictures.append(side_by_side(image, called[0]))
            for tag, c in zip(names, called, strict=True):
                picture = side_by_side(image, c)
                cv2.imwrite(str(args.out / f"{name}_{tag.replace('/', '_')}.png"), picture)
    if args.out is not None:
        cv2.imwrite(str(args.out / "sheet.png"), sheet(pictures), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    means = {}
    for split in ("validation", "test"):
        rows = [row for row, s in zip(shares, splits, strict=True) if s == split]
        means[split] = mean = np.mean(rows, axis=0)
        print(f"| mean, {len(rows)} {split} photos | |" + "".join(f" **{m:.3f}** |" for m in mean))
    headlines = []
    if (args.photos / "images").is_dir():
        labelled = labelled_table(models, names, args.photos, args.out, args.quick)
        headlines.append(
            Headline(
                "mask",
                f"learned mask ({names[0]}) on labelled real harness photos ({args.photos.name}): "
                "mean IoU at 0.5",
                f"{labelled[0]:.3f}",
                labelled[0] / 0.75,
                "the target IoU 0.75",
                "mean IoU >= 0.75",
                1.0,
            )
        )
    else:
        print(f"\n{args.photos}: no labelled photos there; that table is skipped")
    headline = Headline(
        "mask",
        f"learned mask ({names[0]}) on {len(photos)} real photos with (almost) no cable: share "
        "of pixels called cable (false positives)",
        f"validation {means['validation'][0]:.3f}, test {means['test'][0]:.3f}",
        None,
        "",
        "none set (photos without cable)",
    )
    report([*headlines, headline], args, machine)


if __name__ == "__main__":
    main()
