"""Growing kept inside the seeds' cable instance: an experiment, rescored from evaluated results.

For every sequence of a split, the cached result of ``cablekit evaluate`` (or a folder of
``cablekit segment`` results, one per sequence) is scored at the fixed fused defaults
(``SegmentationConfig.fused()``) as it is, and with each action's grown pixels restricted to the
``cablekit instances`` instances of the prior's mask that hold at least :data:`SEED_SHARE` of the
action's seeds (widened by 1.5 seed half-widths: a crossing square may belong to the other cable),
keeping the components that hold a seed. Per sequence F_0.4 and the mean R / P / F_0.4 of the union.

    .venv/bin/python benchmarks/grow_instance.py DATASET RESULTS [--split validation|test]

``RESULTS``: e.g. ``E9393/segmentation/dis-gripper-arm-pc30`` of ``cablekit evaluate D9393 --out
E9393 --arm-masks on``.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import cv2
import numpy as np

#: Share of an action's seeds an instance must hold to be grown on.
SEED_SHARE = 0.2


def on_seed_instances(grown: np.ndarray, seeds: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """``grown`` (H, W) bool kept on the seeds' instances: the components that hold a seed."""
    from cablekit.interactive.grow import prior_half_width, typical_half_width

    if not seeds.any():
        return grown
    counts = np.bincount(labels[seeds], minlength=int(labels.max()) + 1)
    counts[0] = 0
    region = (counts >= max(SEED_SHARE * int(seeds.sum()), 1))[labels]
    radius = max(int(np.ceil(1.5 * typical_half_width(prior_half_width(labels > 0), seeds))), 1)
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    allowed = (grown & cv2.dilate(region.astype(np.uint8), disc).astype(bool)) | seeds
    n, comp = cv2.connectedComponents(allowed.astype(np.uint8), connectivity=8)
    keep = np.zeros(n, bool)
    keep[comp[seeds]] = True
    keep[0] = False
    return keep[comp]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path, metavar="DATASET", help="a CMCor dataset")
    parser.add_argument(
        "results", type=Path, metavar="RESULTS", help="one result folder per sequence"
    )
    parser.add_argument("--split", default="validation", choices=("validation", "test"))
    args = parser.parse_args()

    from cablekit.detect import instances
    from cablekit.detect.prior import model_prior
    from cablekit.evaluate.metrics import confusion, mean_metrics
    from cablekit.interactive import SegmentationConfig
    from cablekit.interactive.result_folder import read_segmentation_result
    from cablekit.io import CMCorDataset

    warnings.simplefilter("ignore")
    ds = CMCorDataset(args.dataset)
    fused = SegmentationConfig.fused()
    seeds_only = SegmentationConfig.fused(grow_c0_min=None, grow_occluded=None)
    confusions: dict[bool, list] = {False: [], True: []}
    for name in ds.split_names(args.split):
        result = read_segmentation_result(args.results / name)
        result.target_image = ds.read(name).target_frame().rgb
        if result.prior is None:  # an evaluation cache stores no prior
            result.prior = model_prior(result.target_image)
        result.config = fused
        truth = ds.annotation(name).mask
        grown = result.masks("mcor_prior", fused)
        seeds = result.masks("mcor_prior", seeds_only)
        gate = result.prior > np.float32(fused.prior_min)
        labels = instances(gate, result.target_image).labels.astype(np.int32)
        restricted = np.stack(
            [on_seed_instances(g, s & g, labels) for g, s in zip(grown, seeds, strict=True)]
        )
        line = []
        for key, masks in ((False, grown), (True, restricted)):
            confusions[key].append(confusion(np.any(masks, 0), truth))
            line.append(f"{mean_metrics([confusions[key][-1]], 0.4).f_beta:.3f}")
        print(f"{name}: as the defaults {line[0]}, on the seeds' instances {line[1]}", flush=True)
    print("| growing | R | P | F_0.4 |\n|---|---|---|---|")
    for key, label in ((False, "as the defaults"), (True, "on the seeds' instances")):
        m = mean_metrics(confusions[key], 0.4)
        print(f"| {label} | {m.recall:.3f} | {m.precision:.3f} | {m.f_beta:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
