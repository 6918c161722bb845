"""The fused method's regional fallback against MCor and the fused method without it.

Three steps (``docs/results.md``, "Regional fallback"):

* ``drawn``: write a CMCor dataset of drawn sequences (``tests/drawn_scenes.py``: striped,
  bicolour, spiral, banded, dotted cables on textured boards, moved by a drawn robot), one
  per seed, with the target images' annotations;
* ``segment``: segment every annotated sequence of a dataset as ``cablekit segment`` does
  with its defaults (``segment_folder``), one result folder per sequence (kept when it
  exists, so a run can be resumed);
* ``score``: mean recall / precision / F_0.4 of the union of the actions' masks over one
  split, for MCor (``DIS_MCOR_THRESHOLDS``), the fused method without and with the regional
  fallback, and ``cablekit segment``'s default before and after (the same, then the global
  fallback to MCor where the prior keeps under 10 % of MCor's union); every sequence's
  scores with ``--per-sequence``.

Usage::

    python benchmarks/prior_fallback.py drawn --out DRAWN --validation 101-112 --test 201-212
    python benchmarks/prior_fallback.py segment DRAWN --out EV
    python benchmarks/prior_fallback.py score DRAWN EV --split test
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

#: Rows of the score table: label, the variant's key.
ROWS = (
    ("MCor", "mcor"),
    ("fused, no regional fallback", "fused_old"),
    ("fused, regional fallback", "fused_new"),
    ("segment's default before (fused, global fallback)", "default_old"),
    ("segment's default now (fused + regional, global fallback)", "default_new"),
)


def seed_list(text: str) -> list[int]:
    """``"101-112"`` or ``"5,7,9"`` (or a mix) as a list of seeds."""
    seeds: list[int] = []
    for part in filter(None, text.split(",")):
        first, _, last = part.partition("-")
        seeds += list(range(int(first), int(last or first) + 1))
    return seeds


def write_drawn(args: argparse.Namespace) -> None:
    from drawn_scenes import write_drawn_dataset

    t0 = time.perf_counter()
    size = (args.width, args.height)
    written = write_drawn_dataset(args.out, seed_list(args.validation), seed_list(args.test), size)
    print(f"wrote {len(written)} drawn sequences to {args.out} ({time.perf_counter() - t0:.0f} s)")


def segment_dataset(args: argparse.Namespace) -> None:
    from cablekit.io import CMCorDataset
    from cablekit.segment import SegmentOptions, segment_folder, write_folder_segmentation

    ds = CMCorDataset(args.dataset)
    for name in ds.split_names("validation") + ds.split_names("test"):
        out = args.out / name
        if (out / "result.json").is_file():
            continue
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            run = segment_folder(ds.sequence_dir(name), SegmentOptions())
        write_folder_segmentation(out, run)
        print(f"{name}: {run.method}, {time.perf_counter() - t0:.1f} s", flush=True)


def variant_masks(result) -> dict[str, np.ndarray]:
    """The union mask (H, W) bool of every variant of :data:`ROWS` for one stored result."""
    from cablekit.detect.prior import prior_keeps_mcor
    from cablekit.interactive import SegmentationConfig
    from cablekit.interactive.config import DIS_MCOR_THRESHOLDS

    fused = SegmentationConfig.fused()
    old = SegmentationConfig.fused(fallback_kept=None)
    result.config = fused
    masks = {
        "mcor": np.any(result.masks("mcor", fused.with_thresholds(**DIS_MCOR_THRESHOLDS)), 0),
        "fused_old": np.any(result.masks("mcor_prior", old), 0),
        "fused_new": np.any(result.masks("mcor_prior", fused), 0),
    }
    keeps = prior_keeps_mcor(result, fused.with_thresholds(**DIS_MCOR_THRESHOLDS))[0]
    masks["default_old"] = masks["fused_old"] if keeps else masks["mcor"]
    masks["default_new"] = masks["fused_new"] if keeps else masks["mcor"]
    return masks


def score(args: argparse.Namespace) -> None:
    from cablekit.detect.prior import model_prior
    from cablekit.evaluate.metrics import confusion, mean_metrics, metrics_from_confusion
    from cablekit.interactive.result_folder import read_segmentation_result
    from cablekit.io import CMCorDataset

    ds = CMCorDataset(args.dataset)
    confusions: dict[str, list] = {key: [] for _, key in ROWS}
    for name in ds.split_names(args.split):
        result = read_segmentation_result(args.results / name)
        if result.prior is None:  # a cache of `cablekit evaluate`: the prior is not stored
            result.target_image = ds.read(name).target_frame().rgb
            result.prior = model_prior(result.target_image)
        truth = ds.annotation(name).mask
        line = []
        for key, mask in variant_masks(result).items():
            confusions[key].append(confusion(mask, truth))
            m = metrics_from_confusion(confusions[key][-1], 0.4)
            line.append(f"{m.recall:.2f} / {m.precision:.2f} / {m.f_beta:.2f}")
        if args.per_sequence:
            print(f"{name}: " + " | ".join(line))
    n = len(confusions["mcor"])
    print(f"\n{args.dataset} {args.split}, {n} sequences: mean R / P / F_0.4 of the union")
    print("| variant | R | P | F_0.4 |\n|---|---|---|---|")
    for label, key in ROWS:
        m = mean_metrics(confusions[key], 0.4)
        print(f"| {label} | {m.recall:.3f} | {m.precision:.3f} | {m.f_beta:.3f} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="step", required=True)
    p = sub.add_parser("drawn", help="write a dataset of drawn sequences")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--validation", default="", help="seeds, e.g. 101-112")
    p.add_argument("--test", default="", help="seeds, e.g. 201-212")
    p.add_argument("--width", type=int, default=960)
    p.add_argument("--height", type=int, default=540)
    p.set_defaults(func=write_drawn)
    p = sub.add_parser("segment", help="segment every annotated sequence with the defaults")
    p.add_argument("dataset", type=Path, metavar="DATASET")
    p.add_argument("--out", type=Path, required=True, metavar="EV")
    p.set_defaults(func=segment_dataset)
    p = sub.add_parser("score", help="score MCor and the fused variants on one split")
    p.add_argument("dataset", type=Path, metavar="DATASET")
    p.add_argument("results", type=Path, metavar="EV", help="the folder of `segment`")
    p.add_argument("--split", default="test", choices=("validation", "test"))
    p.add_argument("--per-sequence", action="store_true")
    p.set_defaults(func=score)
    args = ap.parse_args()
    args.func(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
