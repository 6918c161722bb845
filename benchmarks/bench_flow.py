"""Optical flow speed and accuracy: ms per frame and end-point error for each estimator.

For every available estimator and setting (DIS ultrafast / fast / medium with
finest scale 0 or the preset's own, DIS with patch stride 6 or 1.5x
up-scaling, Farneback, and the OpenCV-contrib methods when ``cv2.optflow`` is
importable) this prints

- the mean end-point error on synthetic textured scenes with 14 px cables
  (640x480, displacement <= 7 px): "warp" moves the whole picture by a smooth
  field, "cables" moves only the cables over a static board; EPE over the
  cable pixels,
- the median time per frame at 640x480 and 1280x720 with 1 and 2 OpenCV
  threads (``cv2.setNumThreads``).

Run: ``.venv/bin/python benchmarks/bench_flow.py [--repeats 5] [--scenes 3]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import cv2
import numpy as np

from cablekit.flow import endpoint_error, make_flow_estimator, opencv_threads
from cablekit.flow.synthetic import CableSceneConfig, FlowPair, cable_flow_pair

SIZES = ((640, 480), (1280, 720))
THREADS = (1, 2)


def settings() -> list[tuple[str, str, dict]]:
    """``(label, method, options)`` of every estimator setting available here."""
    out = []
    for preset in ("ultrafast", "fast", "medium"):
        out.append((f"dis {preset} finest 0", "dis", {"preset": preset}))
        out.append((f"dis {preset} stock", "dis", {"preset": preset, "finest_scale": None}))
    out.append(("dis ultrafast finest 0 stride 6", "dis", {"patch_stride": 6}))
    out.append(("dis ultrafast finest 0 up 1.5", "dis", {"upscale": 1.5}))
    out.append(("farneback", "farneback", {}))
    if hasattr(cv2, "optflow"):
        out += [("tvl1 (contrib)", "tvl1", {}), ("deepflow (contrib)", "deepflow", {})]
        out.append(("rlof (contrib)", "rlof", {}))
    return out


def scenes(count: int, cables_only: bool) -> list[FlowPair]:
    config = CableSceneConfig(size=(640, 480), thickness=14, cables_only=cables_only)
    return [cable_flow_pair(np.random.default_rng(seed), config) for seed in range(count)]


def mean_cable_epe(estimator: Callable, pairs: list[FlowPair]) -> float:
    errors = [
        endpoint_error(estimator(p.target, p.image), p.flow, p.cable_mask).mean() for p in pairs
    ]
    return float(np.mean(errors))


def median_ms(estimator: Callable, pair: FlowPair, threads: int, repeats: int) -> float:
    times = []
    with opencv_threads(threads):
        estimator(pair.target, pair.image)  # warm-up
        for _ in range(repeats):
            start = time.perf_counter()
            estimator(pair.target, pair.image)
            times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per cell (median)")
    parser.add_argument("--scenes", type=int, default=3, help="synthetic scenes for the EPE")
    args = parser.parse_args()

    warp_pairs = scenes(args.scenes, cables_only=False)
    moving_pairs = scenes(args.scenes, cables_only=True)
    timing_pairs = {
        size: cable_flow_pair(np.random.default_rng(100), CableSceneConfig(size=size))
        for size in SIZES
    }
    header = ["setting", "EPE warp", "EPE cables"] + [
        f"{w}x{h} {t}T ms" for (w, h) in SIZES for t in THREADS
    ]
    print(f"OpenCV {cv2.__version__}, default threads {cv2.getNumThreads()}")
    print(f"EPE: mean px over cable pixels, {args.scenes} scenes 640x480, 14 px cables, <= 7 px")
    print(f"time: median of {args.repeats} runs per frame")
    print(" | ".join(f"{h:>16}" if i else f"{h:<32}" for i, h in enumerate(header)))
    rows = {}
    for label, method, options in settings():
        estimator = make_flow_estimator(method, **options)
        row = [mean_cable_epe(estimator, warp_pairs), mean_cable_epe(estimator, moving_pairs)]
        for size in SIZES:
            for threads in THREADS:
                row.append(median_ms(estimator, timing_pairs[size], threads, args.repeats))
        rows[label] = row
        print(" | ".join([f"{label:<32}"] + [f"{v:>16.3f}" for v in row[:2]]
                         + [f"{v:>16.1f}" for v in row[2:]]), flush=True)  # fmt: skip

    default, stock = rows["dis ultrafast finest 0"], rows["dis ultrafast stock"]
    print()
    print(
        "default (dis ultrafast, finest scale 0) vs stock ultrafast: EPE ratio "
        f"warp {default[0] / stock[0]:.2f}, cables {default[1] / stock[1]:.2f}; "
        f"time ratio 640x480 1T {default[2] / stock[2]:.1f}x"
    )
    print(
        f"default at 640x480: {default[2]:.1f} ms on 1 thread, {default[3]:.1f} ms on 2 "
        f"({default[2] / default[3]:.2f}x); at 1280x720: {default[4]:.1f} / {default[5]:.1f} ms"
    )


if __name__ == "__main__":
    main()
