"""The learned cable mask against scikit-image ridge filters, measured in one run.

Speed: milliseconds per 640 x 480 image on one core (onnxruntime intra-op
threads 1; target <= 30 ms) for the shipped model and for Sato / Frangi ridge
filters. Accuracy: IoU (pooled over pixels, and the mean per image) and the
mean boundary distance in px on held-out simulated images whose seeds were
never used in training, at 640 x 360 and 1280 x 720. The ridge thresholds are
chosen on a separate validation set (seed 999), then applied to the test sets.
Missing sets are generated into ``--out`` first.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_mask.py [--out bench_out/mask] [--repeats 20]
        [--quick] [--json FILE]

``--quick``: two images per set at 160x90 and 320x180 in a temporary folder (unless
``--out`` is given), speed on a 320x240 image, no rendering rate.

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
import shutil
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from bench_mask_render import render_rate, render_stages
from machine import Headline, add_arguments, machine_line, report

from cablekit.detect.learned import CableMaskModel, InferenceConfig, mask_scores, pooled_iou
from cablekit.detect.learned.ridge import RidgeConfig, ridge_response
from cablekit.sim.masks import INDEX_FILE, MaskDatasetConfig, read_mask_dataset, write_mask_dataset

#: (name, seed, count, width, height) of the sets; seeds 999-1001 are never used in training.
SETS = (
    ("validation_640x360", 999, 16, 640, 360),
    ("test_640x360", 1000, 40, 640, 360),
    ("test_1280x720", 1001, 24, 1280, 720),
)
#: The sets of ``--quick``: the same seeds, two small images each.
QUICK_SETS = (
    ("validation_160x90", 999, 2, 160, 90),
    ("test_160x90", 1000, 2, 160, 90),
    ("test_320x180", 1001, 2, 320, 180),
)
#: DESIGN.md: <= 30 ms per 640x480 image where ridge filters take 680-910 ms.
RIDGE_RATIO_TARGET = 680.0 / 30.0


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


def print_render_rate(out: Path, count: int) -> None:
    """The rendering rate of ``cablekit simulate masks`` at 512 x 512 (``count`` 0: skipped)."""
    if count <= 0:
        return
    config = MaskDatasetConfig(count=count, width=512, height=512, seed=12345)
    for jobs in (1, 2):
        rate, cpu = render_rate(out, config, jobs)
        print(
            f"simulate masks, 512x512, {count} images: {rate:.2f} images/s "
            f"with {jobs} process(es), {cpu:.0f} CPU ms per image "
            f"(at most {2000 / cpu:.1f} images/s on two free cores)"
        )
    stages = render_stages(dataclasses.replace(config, count=min(count, 16)))
    print(
        "generator stages, CPU ms per 512x512 image: "
        + ", ".join(f"{k} {v:.1f}" for k, v in stages.items())
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--out", type=Path, default=None, help="folder of the sets (default: bench_out/mask)"
    )
    parser.add_argument("--repeats", type=int, default=20, help="timed runs per method")
    parser.add_argument("--model", type=Path, default=None, help="ONNX model (default: shipped)")
    parser.add_argument("--limit", type=int, default=0, help="use only the first N images per set")
    parser.add_argument(
        "--render-count", type=int, default=96, help="images for the rendering rate (0 = skip)"
    )
    parser.add_argument(
        "--skip-ridge", action="store_true", help="leave the (slow) ridge-filter rows out"
    )
    add_arguments(parser)
    args = parser.parse_args()
    machine = machine_line()
    print(machine)
    set_specs, speed_size = SETS, (640, 480)
    if args.quick:
        set_specs, speed_size, args.render_count = QUICK_SETS, (320, 240), 0
        args.repeats = min(args.repeats, 2)
        print("(no rendering rate with --quick: bench_mask_render.py --quick runs it)")
    scratch = args.out is None and args.quick
    if args.out is None:
        args.out = (
            Path(tempfile.mkdtemp(prefix="bench_mask_")) if scratch else Path("bench_out/mask")
        )
    print_render_rate(args.out, args.render_count)

    sets = {name: dataset(args.out, name, *rest) for name, *rest in set_specs}
    validation, *tests = sets
    model = CableMaskModel(args.model, InferenceConfig(threads=1))
    full = CableMaskModel(args.model, InferenceConfig(threads=1, working_width=None))
    ridges = {} if args.skip_ridge else {m: RidgeConfig(method=m) for m in ("sato", "frangi")}

    rgb, _ = sets[tests[0]].load(0)
    image = cv2.resize(rgb, speed_size, interpolation=cv2.INTER_LINEAR)
    speed_at = f"{speed_size[0]}x{speed_size[1]}"
    cv2.setNumThreads(1)
    speed = {
        "learned (ONNX)": time_ms(model.probability, image, args.repeats),
        "learned, full resolution": time_ms(full.probability, image, args.repeats),
    }
    for m, cfg in ridges.items():
        speed[f"{m} ridge"] = time_ms(
            lambda x, c=cfg: ridge_response(x, c), image, max(args.repeats // 5, 2)
        )

    val = sets[validation]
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
    print(f"| method | ms / {speed_at}, 1 core | set | pooled IoU | mean IoU | boundary px |")
    print("| --- | --- | --- | --- | --- | --- |")
    learned_iou = {}
    for name in tests:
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
            if method == "learned (ONNX)":
                learned_iou[name] = p
            print(
                f"| {method} | {speed[method]:.1f} | {name} ({len(images)}, seed {ds.seed}) | "
                f"{p:.3f} | {mean:.3f} | {dist:.2f} |"
            )
    learned = speed["learned (ONNX)"]
    line = f"\nlearned model: {learned:.1f} ms per {speed_at} image on one core"
    line += " (target <= 30 ms at 640x480)"
    if "sato ridge" in speed:
        ratio = speed["sato ridge"] / learned
        line += f", {ratio:.1f}x faster than the Sato ridge filter"
    print(line)
    headlines = []
    if ridges:
        faster = min(speed["sato ridge"], speed["frangi ridge"])
        headlines.append(
            Headline(
                "mask",
                f"learned cable probability, one {speed_at} image, one core",
                f"{learned:.1f} ms (Sato {speed['sato ridge']:.0f} ms, Frangi "
                f"{speed['frangi ridge']:.0f} ms); pooled IoU "
                + ", ".join(f"{v:.3f} on {k}" for k, v in learned_iou.items()),
                faster / learned,
                "faster than the faster ridge filter (same run)",
                f">= {RIDGE_RATIO_TARGET:.1f}x (DESIGN.md: <= 30 ms where ridge filters take "
                "680-910 ms)",
                RIDGE_RATIO_TARGET,
            )
        )
    else:
        print("note: --skip-ridge: no same-run reference, no headline figure")
    report(headlines, args, machine)
    if scratch:
        shutil.rmtree(args.out, ignore_errors=True)


if __name__ == "__main__":
    main()
