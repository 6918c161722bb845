"""Benchmark: per-cable instances from a mask (:func:`cablekit.detect.cable_instances`).

Test scenes, none of which the parameters were chosen on (those were drawn
scenes of seed 1 and simulated sets of seeds 1001/1002):

* **drawn**: 1-6 smooth random cables, 3-14 px wide, some looping, some
  leaving the image, rasterised at 896x672 (``tests/instances_scenes.py``,
  seed 2); a later cable lies on top and owns the crossing's pixels. A
  photo (each cable its own colour) goes with each, for the colour variant.
* **sim random**: the mask simulator's random scenes restricted to 1-6 cables
  and no foreground objects (rendered, with their photos; seed 2002).
* **sim board**: the interaction simulator's task boards, 1-6 settled cables,
  often entangled (seed 2001; not in ``--quick``: the physics takes ~2 s an image).

Each mask is used clean, with 30 1-px holes at crossings, and with every
defect (the holes, 15 specks, 1-px erosion of the right half, 3 cuts 2 px
wide). Per-cable IoU: predicted and true instances matched one to one
(Hungarian), each true cable of at least 50 px scored (0 when unmatched),
against its full true pixels and, for the defective masks, also within the
defective mask (what an instance method can assign). Count accuracy: the
share of images with as many cables as the truth.

Speed: ``instances(mask)`` on every 896x672 mask above and on drawn masks at
1280x720, one core (OpenCV and BLAS single-threaded), best CPU time of 3 per image;
the verdict is the 50 ms budget over the mean at 896x672 (an absolute budget:
ratio >= 1x). For scale, scikit-image's skeletonisation of the whole image
alone is timed too.

Run: ``MUJOCO_GL=egl .venv/bin/python benchmarks/bench_instances.py [--quick] [--json FILE]``
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from instances_scenes import (
    ALL_DEFECTS,
    HOLES_ONLY,
    colour_image,
    perturb,
    random_scene,
    score,
)
from machine import Headline, add_arguments, machine_line, report

from cablekit.detect.cable_instances import instances

BUDGET_MS = 50.0
TARGET_CLEAN, TARGET_DEFECTS = 0.98, 0.90
VARIANTS = (("clean", None), ("holes", HOLES_ONLY), ("all defects", ALL_DEFECTS))


def drawn_scenes(count: int, size: tuple[int, int], seed: int = 2) -> list[tuple]:
    """``(name, mask, truth, rgb)`` of ``count`` drawn scenes of ``size`` (W, H)."""
    out = []
    for i in range(count):
        rng = np.random.default_rng([seed, i])
        mask, truth = random_scene(rng, (size[1], size[0]))
        out.append((f"drawn {i}", mask, truth, colour_image(truth, rng)))
    return out


def sim_scenes(count: int, scenes: str, seed: int) -> list[tuple]:
    """``(name, mask, truth, rgb)`` of simulated scenes, rendered in memory (896x672)."""
    from cablekit.sim.masks.dataset import (
        MaskDatasetConfig,
        generate_chunk,
        release_shared_renderer,
    )
    from cablekit.sim.masks.layout import LayoutConfig

    layout = LayoutConfig(cable_count=(1, 6), foreground_count=(0, 0))
    config = MaskDatasetConfig(
        count=count, width=896, height=672, seed=seed, chunk=count, scenes=scenes, layout=layout
    )
    try:
        samples = generate_chunk(config, 0)
    finally:
        release_shared_renderer()
    return [(f"{scenes} {i}", s.mask, s.instances, s.rgb) for i, s in samples]


def evaluate(scenes: list[tuple], use_image: bool) -> dict:
    """Per-cable IoUs and count hits of every variant over ``scenes``."""
    res: dict = {name: {"iou": [], "within": [], "count": []} for name, _ in VARIANTS}
    for index, (_, mask, truth, rgb) in enumerate(scenes):
        for k, (name, defects) in enumerate(VARIANTS):
            rng = np.random.default_rng([11, index, k])
            given = mask if defects is None else perturb(mask, truth, rng, defects)
            result = instances(given, rgb if use_image else None)
            s = score(result.labels, truth)
            res[name]["iou"] += list(s.iou)
            res[name]["within"] += list(score(result.labels, truth, within=given).iou)
            res[name]["count"].append(s.count_right)
    return res


def best_ms(mask: np.ndarray, fn, repeats: int = 3) -> float:
    """Best CPU time of ``fn(mask)`` over ``repeats`` calls, ms.

    The process's CPU time, with every library single-threaded: one core's
    work, which the other jobs of a shared machine do not stretch as they
    stretch the wall time.
    """
    best = np.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fn(mask)
        best = min(best, time.process_time() - t0)
    return best * 1e3


def timing(scenes: list[tuple], repeats: int) -> tuple[np.ndarray, np.ndarray]:
    """``(ms of instances(mask), ms of skeletonising the whole mask)`` per scene."""
    from skimage.morphology import skeletonize

    ours = np.array([best_ms(m, instances, repeats) for _, m, _, _ in scenes])
    skel = np.array([best_ms(m, skeletonize, repeats) for _, m, _, _ in scenes])
    return ours, skel


def _row(set_name: str, mode: str, res: dict) -> str:
    cells = []
    for name, _ in VARIANTS:
        r = res[name]
        within = f" ({np.mean(r['within']):.3f})" if name != "clean" else ""
        cells.append(f"{np.mean(r['iou']):.3f}{within} | {np.mean(r['count']):.2f}")
    n = len(res["clean"]["count"])
    cables = len(res["clean"]["iou"])
    return f"| {set_name} ({n} images, {cables} cables) | {mode} | " + " | ".join(cells) + " |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    machine = machine_line()
    print(machine)
    quick = args.quick
    sets = {"drawn": drawn_scenes(4 if quick else 40, (896, 672))}
    sets["sim random"] = sim_scenes(2 if quick else 30, "random", 2002)
    if not quick:
        sets["sim board"] = sim_scenes(20, "board", 2001)
    print("\n== per-cable IoU (within the given mask) | count accuracy, test scenes")
    print("| set | input | clean | count | holes at crossings | count | all defects | count |")
    print("|---|---|---|---|---|---|---|---|")
    pooled: dict = {mode: {n: {"iou": [], "within": [], "count": []} for n, _ in VARIANTS}
                    for mode in ("mask", "mask + image")}  # fmt: skip
    for set_name, scenes in sets.items():
        for mode in pooled:
            res = evaluate(scenes, mode == "mask + image")
            print(_row(set_name, mode, res))
            for n in res:
                for key in res[n]:
                    pooled[mode][n][key] += res[n][key]
    for mode in pooled:
        print(_row("all sets", mode, pooled[mode]))

    big = drawn_scenes(2 if quick else 10, (1280, 720), seed=3)
    repeats = 1 if quick else 3
    times = {name: timing(scenes, repeats) for name, scenes in sets.items()}
    ours = np.concatenate([t[0] for t in times.values()])
    skel = np.concatenate([t[1] for t in times.values()])
    ours_big, skel_big = timing(big, repeats)
    print(f"\n== CPU ms per image, from the mask, one core (best of {repeats} per image)")
    print("| size | set | images | instances mean | max | skeletonise whole mask alone, mean |")
    print("|---|---|---|---|---|---|")
    for name, (o, k) in [*times.items(), ("all", (ours, skel))]:
        print(f"| 896x672 | {name} | {len(o)} | {o.mean():.1f} | {o.max():.1f} | {k.mean():.1f} |")
    print(
        f"| 1280x720 | drawn | {len(ours_big)} | {ours_big.mean():.1f} | {ours_big.max():.1f} | "
        f"{skel_big.mean():.1f} |"
    )

    mask_only = pooled["mask"]
    with_image = pooled["mask + image"]
    clean = float(np.mean(mask_only["clean"]["iou"]))
    clean_img = float(np.mean(with_image["clean"]["iou"]))
    bad = float(np.mean(mask_only["all defects"]["iou"]))
    bad_within = float(np.mean(mask_only["all defects"]["within"]))
    bad_img = float(np.mean(with_image["all defects"]["iou"]))
    count = float(np.mean(mask_only["clean"]["count"]))
    sets_named = ", ".join(sets)
    headlines = [
        Headline(
            "instances",
            "per-cable instances from a mask, 896x672, one core",
            f"{ours.mean():.1f} ms mean, {ours.max():.1f} ms max; 1280x720 {ours_big.mean():.1f} ms "
            f"(skeletonising the whole mask alone: {skel.mean():.1f} ms)",
            BUDGET_MS / ours.mean(),
            "under the 50 ms budget",
            "<= 50 ms where mBEST takes 58-95 ms (an absolute budget: ratio >= 1x)",
            1.0,
        ),
        Headline(
            "instances",
            f"per-cable IoU, clean masks, test scenes ({sets_named})",
            f"{clean:.3f} from the mask ({clean_img:.3f} with the image); "
            f"count right in {count:.0%} of images",
            clean / TARGET_CLEAN,
            "of the 0.98 target",
            ">= 0.98 (ratio >= 1x)",
            1.0,
        ),
        Headline(
            "instances",
            "per-cable IoU, imperfect masks (holes, specks, 1-px erosion of half, gaps)",
            f"{bad:.3f} from the mask ({bad_within:.3f} within the given mask; "
            f"{bad_img:.3f} with the image)",
            bad / TARGET_DEFECTS,
            "of the 0.90 target",
            ">= 0.90 (ratio >= 1x)",
            1.0,
        ),
    ]
    report(headlines, args, machine)


if __name__ == "__main__":
    main()
