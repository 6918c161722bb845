"""The learned cable mask on real photos that show no cable: the share of pixels it calls cable.

cablekit has no labelled real photos of cables, but scikit-image ships a dozen real
photos inside its package (nothing is downloaded). None of them shows a cable, so
every pixel the model calls cable (probability > 0.5, the default working width)
is a false positive, and the ideal share is 0. Some hold thin or tube-like
structures that a cable detector may be forgiven for (whiskers, a gantry's
lattice, blood vessels, text strokes); the table lists each photo.

    .venv/bin/python benchmarks/bench_mask_photos.py [--model A.onnx B.onnx] [--out DIR]

``--out`` (a new or empty folder) gets, per photo, the photo beside ``cablekit mask --overlay``'s picture of it,
and ``sheet.png``: :data:`SHEET` of them for the first model, two per row (``docs/mask_real_photos.png``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
import skimage.data

from cablekit.detect.learned import CableMaskModel, mask_overlay
from cablekit.detect.learned.model import MODEL_FILE

#: scikit-image's bundled real photos (colour first), and what in them looks most like a cable.
PHOTOS = {
    "astronaut": "a person in a space suit, a flag, a model rocket",
    "chelsea": "a cat's face (whiskers)",
    "coffee": "a cup on a saucer, a spoon, wood",
    "rocket": "a rocket on its pad, lattice towers",
    "hubble_deep_field": "galaxies on black",
    "immunohistochemistry": "stained tissue",
    "retina": "a retina (blood vessels)",
    "brick": "a brick wall",
    "grass": "grass (thin blades)",
    "gravel": "gravel",
    "camera": "a man with a camera on a tripod",
    "coins": "coins",
    "moon": "the moon's surface",
    "page": "a printed page",
}


#: The photos of the sheet.
SHEET = ("astronaut", "coffee", "rocket", "chelsea", "camera", "hubble_deep_field")


def photo(name: str) -> np.ndarray:
    """``(H, W, 3)`` uint8 RGB of a scikit-image sample photo (grey ones repeated)."""
    image = getattr(skimage.data, name)()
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
    args = parser.parse_args()
    models = [CableMaskModel(path=m) for m in args.model]
    names = [m.parent.name + "/" + m.name if m != MODEL_FILE else "shipped" for m in args.model]
    if args.out is not None:
        if args.out.exists() and any(args.out.iterdir()):
            parser.error(f"--out {args.out}: expected a new or empty folder")
        args.out.mkdir(parents=True, exist_ok=True)
    print("| photo | size | " + " | ".join(names) + " |")
    print("| --- | --- |" + " --- |" * len(models))
    shares, pictures = [], []
    for name, what in PHOTOS.items():
        image = photo(name)
        called = [model.probability(image) > 0.5 for model in models]
        shares.append([float(c.mean()) for c in called])
        cells = " | ".join(f"{s:.3f}" for s in shares[-1])
        print(f"| {name}: {what} | {image.shape[1]}x{image.shape[0]} | {cells} |", flush=True)
        if args.out is not None:
            if name in SHEET:
                pictures.append(side_by_side(image, called[0]))
            for tag, c in zip(names, called, strict=True):
                picture = side_by_side(image, c)
                cv2.imwrite(str(args.out / f"{name}_{tag.replace('/', '_')}.png"), picture)
    if args.out is not None:
        cv2.imwrite(str(args.out / "sheet.png"), sheet(pictures), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    mean = np.mean(shares, axis=0)
    print("| mean over photos | |" + "".join(f" **{m:.3f}** |" for m in mean))


if __name__ == "__main__":
    main()
