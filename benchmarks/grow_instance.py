"""Growing with and without the instance bound, rescored from evaluated results.

For every sequence of a split, the cached result of ``cablekit evaluate`` (or a folder of
``cablekit segment`` results, one per sequence) is scored at the fixed fused defaults
(``SegmentationConfig.fused()``), once as it is and once with ``GrowBounds.instance`` set:
per sequence F_0.4 and the mean R / P / F_0.4 of the union.

    .venv/bin/python benchmarks/grow_instance.py DATASET RESULTS [--split validation|test]

``RESULTS``: e.g. ``E9393/segmentation/dis-gripper-arm-pc30`` of ``cablekit evaluate D9393 --out
E9393 --arm-masks on``.
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings
from pathlib import Path

import numpy as np


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path, metavar="DATASET", help="a CMCor dataset")
    parser.add_argument(
        "results", type=Path, metavar="RESULTS", help="one result folder per sequence"
    )
    parser.add_argument("--split", default="validation", choices=("validation", "test"))
    args = parser.parse_args()

    import cablekit.interactive.result as result_module
    from cablekit.detect.prior import model_prior
    from cablekit.evaluate.metrics import confusion, mean_metrics
    from cablekit.interactive import SegmentationConfig
    from cablekit.interactive.grow import growth_from
    from cablekit.interactive.result_folder import read_segmentation_result
    from cablekit.io import CMCorDataset

    warnings.simplefilter("ignore")
    ds = CMCorDataset(args.dataset)
    fused = SegmentationConfig.fused()
    confusions: dict[bool, list] = {False: [], True: []}
    for name in ds.split_names(args.split):
        result = read_segmentation_result(args.results / name)
        result.target_image = ds.read(name).target_frame().rgb
        if result.prior is None:  # an evaluation cache stores no prior
            result.prior = model_prior(result.target_image)
        result.config = fused
        truth = ds.annotation(name).mask
        line = []
        for instance in (False, True):

            def bounds(config, instance=instance):
                grow = growth_from(config.to_dict())
                return None if grow is None else dataclasses.replace(grow, instance=instance)

            result_module.grow_bounds = bounds
            mask = np.any(result.masks("mcor_prior", fused), 0)
            confusions[instance].append(confusion(mask, truth))
            line.append(f"{mean_metrics([confusions[instance][-1]], 0.4).f_beta:.3f}")
        print(f"{name}: without {line[0]}, with {line[1]}", flush=True)
    print("| growing | R | P | F_0.4 |\n|---|---|---|---|")
    for instance in (False, True):
        m = mean_metrics(confusions[instance], 0.4)
        label = "on the seeds' instance" if instance else "as the defaults"
        print(f"| {label} | {m.recall:.3f} | {m.precision:.3f} | {m.f_beta:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
