"""The learned cable mask against scikit-image ridge filters, measured in one run.

Speed: milliseconds per 640 x 480 image on one core (onnxruntime intra-op
threads 1; target <= 30 ms) for the shipped model and for Sato / Frangi ridge
filters. Accuracy: IoU (pooled over pixels, and the mean per image) and the
mean boundary distance in px on held-out simulated images whose seeds were
never used in training, at 640 x 360 and 1280 x 720. The ridge thresholds are
chosen on a separate validation set (seed 999), then applied to the test sets.
Missing sets are generated into ``--out`` first.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_mask.py --out bench_mask [--repeats 20]

It also prints the rendering rate of ``cablekit simulate masks`` at 512 x 512
with one and two processes (target >= 10 images/s on two cores) and the CPU
time per image of each generator stage (``bench_mask_render.py`` alone
measures just that). The learned model is scored twice: with
scale-aware inference (images shrunk to the working width, 448 px by
default) and at full resolution, so the gain of the working width is
measured in the same run.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import cv2
import numpy as np
from bench_mask_render import render_rate, render_stages

from cablekit.detect.learned import CableMaskModel, InferenceConfig, mask_scores, pooled_iou
from cablekit.detect.learned.ridge import RidgeConfig, ridge_response
from cablekit.sim.masks import INDEX_FILE, MaskDatasetConfig, read_mask_dataset, write_mask_dataset

#: (name, seed, count, width, height) of the sets; seeds 999-1001 are never used in training.
SETS = (
    ("validation_640x360", 999, 16, 640, 360),
    ("test_640x360", 1000, 40, 640, 360),
    ("test_1280x720", 1001, 24, 1280, 720),
)


def dataset(out: Path, name: str, seed: int, count: int, width: int, height: int):
    root = out / name
    if not (root / INDEX_FILE).is_file():
        print(f"generating {name} (seed {seed}, {count} images)...", flush=True)
        write_mask_dataset(
            root, MaskDatasetConfig(count=count, width=width, height=height, seed=seed)
        )
    return read_mask_dataset(root)


def time_ms(fn, image: np.ndarray, repeats: int) -> float:
    fn(image)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn(image)
        times.append(time.perf_counter() - t)
    return 1000.0 * float(np.median(times))


def summarise(scores) -> tuple[float, float, float]:
    dist = [s.boundary_distance_px for s in scores if math.isfinite(s.boundary_distance_px)]
    return pooled_iou(scores), float(np.mean([s.iou for s in scores])), float(np.mean(dist))


def best_threshold(responses, truths) -> float:
    """The ridge threshold with the highest pooled IoU on the validation images."""
    top = max(float(np.percentile(r, 99.9)) for r in responses)
    best, best_iou = top / 2, -1.0
    for t in np.linspace(top / 100, top, 60):
        iou = pooled_iou([mask_scores(r > t, m) for r, m in zip(responses, truths, strict=True)])
        if iou > best_iou:
            best, best_iou = float(t), iou
    return best


def _count(ds, limit: int) -> int:
    return min(ds.count, limit) if limit > 0 else ds.count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("bench_mask"), help="folder of the sets")
    parser.add_argument("--repeats", type=int, default=20, help="timed runs per method")
    parser.add_argument("--model", type=Path, default=None, help="ONNX model (default: shipped)")
    parser.add_argument("--limit", type=int, default=0, help="use only the first N images per set")
    parser.add_argument(
        "--render-count", type=int, default=96, help="images for the rendering rate (0 = skip)"
    )
    parser.add_argument(
        "--skip-ridge", action="store_true", help="leave the (slow) ridge-filter rows out"
    )
    args = parser.parse_args()
    if args.render_count > 0:
        config = MaskDatasetConfig(count=args.render_count, width=512, height=512, seed=12345)
        for jobs in (1, 2):
            rate, cpu = render_rate(args.out, config, jobs)
            print(
                f"simulate masks, 512x512, {args.render_count} images: {rate:.2f} images/s "
                f"with {jobs} process(es), {cpu:.0f} CPU ms per image "
                f"(at most {2000 / cpu:.1f} images/s on two free cores)"
            )
        stages = render_stages(dataclasses.replace(config, count=min(args.render_count, 16)))
        print(
            "generator stages, CPU ms per 512x512 image: "
            + ", ".join(f"{k} {v:.1f}" for k, v in stages.items())
        )
    sets = {name: dataset(args.out, name, *rest) for name, *rest in SETS}
    model = CableMaskModel(args.model, InferenceConfig(threads=1))
    full = CableMaskModel(args.model, InferenceConfig(threads=1, working_width=None))
    ridges = {} if args.skip_ridge else {m: RidgeConfig(method=m) for m in ("sato", "frangi")}

    rgb, _ = sets["test_640x360"].load(0)
    image = cv2.resize(rgb, (640, 480), interpolation=cv2.INTER_LINEAR)
    cv2.setNumThreads(1)
    speed = {
        "learned (ONNX)": time_ms(model.probability, image, args.repeats),
        "learned, full resolution": time_ms(full.probability, image, args.repeats),
    }
    for m, cfg in ridges.items():
        speed[f"{m} ridge"] = time_ms(
            lambda x, c=cfg: ridge_response(x, c), image, max(args.repeats // 5, 2)
        )

    val = sets["validation_640x360"]
    val_images = [val.load(i) for i in range(_count(val, args.limit))]
    thresholds = {
        m: best_threshold(
            [ridge_response(x, cfg) for x, _ in val_images], [t for _, t in val_images]
        )
        for m, cfg in ridges.items()
    }
    learned_threshold = 0.5
    val_scores = [mask_scores(model.probability(x) > learned_threshold, t) for x, t in val_images]
    print(
        f"validation (seed 999, {len(val_images)} images): learned pooled IoU {pooled_iou(val_scores):.3f}; "
        + ", ".join(f"{m} threshold {t:.4g}" for m, t in thresholds.items())
    )

    print()
    print("| method | ms / 640x480, 1 core | set | pooled IoU | mean IoU | boundary px |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name in ("test_640x360", "test_1280x720"):
        ds = sets[name]
        images = [ds.load(i) for i in range(_count(ds, args.limit))]
        rows = {
            "learned (ONNX)": [
                mask_scores(model.probability(x) > learned_threshold, t) for x, t in images
            ],
            "learned, full resolution": [
                mask_scores(full.probability(x) > learned_threshold, t) for x, t in images
            ],
        }
        for m, cfg in ridges.items():
            rows[f"{m} ridge"] = [
                mask_scores(ridge_response(x, cfg) > thresholds[m], t) for x, t in images
            ]
        for method, scores in rows.items():
            p, mean, dist = summarise(scores)
            print(
                f"| {method} | {speed[method]:.1f} | {name} ({len(images)}, seed {ds.seed}) | "
                f"{p:.3f} | {mean:.3f} | {dist:.2f} |"
            )
    line = f"\nlearned model: {speed['learned (ONNX)']:.1f} ms per 640x480 image on one core"
    line += " (target <= 30 ms)"
    if "sato ridge" in speed:
        ratio = speed["sato ridge"] / speed["learned (ONNX)"]
        line += f", {ratio:.1f}x faster than the Sato ridge filter"
    print(line)


if __name__ == "__main__":
    main()
