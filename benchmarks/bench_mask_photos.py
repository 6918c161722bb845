"""The learned cable mask on real photos that show (almost) no cable: the share of pixels it calls cable.

cablekit has no labelled real photos of cables, but scikit-image ships 17 real
photos inside its package (nothing is downloaded). Only the motorcycle garage shows
cables (a few thin ones, well under 1 % of its pixels), so nearly every pixel the
model calls cable (probability > 0.5, the default working width) is a false
positive, and the ideal share is about 0. Some hold thin or tube-like structures
that a cable detector may be forgiven for (whiskers, a gantry's lattice, blood
vessels, pen strokes); the table lists each photo. The photos are split: model
choices use the validation half, and the test half is only reported.

``--quick`` scores one validation and one test photo.

    .venv/bin/python benchmarks/bench_mask_photos.py [--model A.onnx B.onnx] [--out DIR]
        [--quick] [--json FILE]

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

from cablekit.detect.learned import CableMaskModel, mask_overlay
from cablekit.detect.learned.model import MODEL_FILE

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, nargs="+", default=[MODEL_FILE], help="ONNX models")
    parser.add_argument("--out", type=Path, default=None, help="folder for overlay pictures")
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
    headline = Headline(
        "mask",
        f"learned mask ({names[0]}) on {len(photos)} real photos with (almost) no cable: share "
        "of pixels called cable (false positives)",
        f"validation {means['validation'][0]:.3f}, test {means['test'][0]:.3f}",
        None,
        "",
        "none set (no labelled real photos: DESIGN.md's IoU >= 0.75 cannot be scored here)",
    )
    report([headline], args, machine)


if __name__ == "__main__":
    main()
