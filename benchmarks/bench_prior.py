"""Benchmark: the cost of the cable prior's gate and of seed growing, per action.

The prior runs once per target image and growing once per action, so their cost
is added once to a segmentation, not per frame. This prints, for a synthetic
action of several sizes (a 5 px cable network on a 2-action result), the
milliseconds of: the plain MCor mask, the prior-gated mask (hard and soft), the
gated mask with seed growing along coherent motion, and with the fused defaults'
growing (:data:`cablekit.interactive.config.FUSED_THRESHOLDS`: also into the
pixels an arm rectangle hid, under the colour check, with the target image's
CIELAB conversion), measured in this run, beside the per-frame
budget of the 15 frames/s pipeline (66.7 ms) for comparison. The learned model's
own inference time is bench_mask.py's.

``--quick``: one 320x180 action, one timed call per cell.

Run: ``.venv/bin/python benchmarks/bench_prior.py [--quick] [--json FILE]``
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np
from machine import FRAME_INTERVAL_MS, Headline, add_arguments, machine_line, report

from cablekit.interactive.config import SegmentationConfig
from cablekit.interactive.grow import GrowBounds
from cablekit.interactive.result import grow_bounds, mcor_masks, mcor_prior_masks

SIZES = ((640, 360), (640, 480), (1280, 720))


def best_time(fn, repeats: int = 5, rounds: int = 3) -> float:
    """Best mean seconds per call over ``rounds`` rounds of ``repeats`` calls."""
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best


def scene(size: tuple[int, int], rng: np.random.Generator):
    """Cables as random polylines 5 px wide in random colours on a noisy grey image;
    c0 / R^2 high on one, noise elsewhere, undefined under an arm rectangle."""
    w, h = size
    prior = np.zeros((h, w), np.uint8)
    image = rng.normal(128, 8, (h, w, 3)).clip(0, 255).astype(np.uint8)
    for _ in range(12):
        pts = np.cumsum(rng.normal(0, w / 12, (8, 2)), axis=0) + np.array([w / 2, h / 2])
        pts = [pts.astype(np.int32)]
        cv2.polylines(prior, pts, False, 1, 5)
        cv2.polylines(image, pts, False, [int(v) for v in rng.integers(0, 256, 3)], 5)
    grasped = np.zeros((h, w), np.uint8)
    cv2.line(grasped, (w // 8, h // 2), (7 * w // 8, h // 3), 1, 5)
    cv2.line(image, (w // 8, h // 2), (7 * w // 8, h // 3), (230, 120, 30), 5)
    prior = np.maximum(prior, grasped).astype(np.float32)
    c0 = rng.uniform(0, 0.3, (2, h, w)).astype(np.float32)
    r2 = rng.uniform(0, 1, (2, h, w)).astype(np.float32)
    c0[:, grasped > 0] = rng.uniform(0.2, 1.0, (2, int(grasped.sum())))
    c0[:, : h // 2, : w // 3] = np.nan  # the arm hid this corner in every sample
    return c0, r2, prior, image


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args()
    machine = machine_line()
    print(machine)
    sizes, timing = (((320, 180),), {"repeats": 1, "rounds": 1}) if args.quick else (SIZES, {})
    rng = np.random.default_rng(0)
    bounds = GrowBounds(0.1, 0.4, 0.5, 1.6)
    fused = SegmentationConfig.fused()
    fused_bounds = grow_bounds(fused)
    t3 = (0.18, 0.86, 0.5)
    f3 = (fused.c0_min, fused.r2_min, fused.prior_min)
    print(
        "ms per 2-action result | MCor mask | + prior (hard) | + prior (soft) | + growing "
        "| + fused growing"
    )
    for size in sizes:
        c0, r2, prior, image = scene(size, rng)
        plain = best_time(lambda c0=c0, r2=r2: mcor_masks(c0, r2, 0.18, 0.86), **timing)
        hard = best_time(lambda c0=c0, r2=r2, p=prior: mcor_prior_masks(c0, r2, p, t3), **timing)
        soft = best_time(
            lambda c0=c0, r2=r2, p=prior: mcor_prior_masks(c0, r2, p, t3, True), **timing
        )
        grow = best_time(
            lambda c0=c0, r2=r2, p=prior: mcor_prior_masks(c0, r2, p, t3, False, bounds), **timing
        )
        full = best_time(
            lambda c0=c0, r2=r2, p=prior, im=image: mcor_prior_masks(
                c0, r2, p, f3, False, fused_bounds, im
            ),
            **timing,
        )
        print(
            f"{size[0]}x{size[1]:<4}           | {1e3 * plain:8.2f} | {1e3 * hard:14.2f} | "
            f"{1e3 * soft:14.2f} | {1e3 * grow:9.2f} | {1e3 * full:15.2f}"
        )
    print("(once per result; the pipeline's per-frame budget at 15 frames/s is 66.7 ms)")
    ms = 1e3 * full
    headline = Headline(
        "pipeline, ROI",
        f"prior-gated mask with the fused defaults' growing, once per 2-action result, "
        f"{sizes[-1][0]}x{sizes[-1][1]}",
        f"{ms:.1f} ms once per result",
        FRAME_INTERVAL_MS / ms,
        f"the camera's frame interval ({FRAME_INTERVAL_MS:.1f} ms)",
    )
    report([headline], args, machine)


if __name__ == "__main__":
    main()
