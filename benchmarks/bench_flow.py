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

The headline figure is the default's time per 1280x720 frame on two threads
against the camera's frame interval (15 frames/s). ``--quick``: the default and
the stock ultrafast setting only, one 320x240 scene, one timed run.

Run: ``.venv/bin/python benchmarks/bench_flow.py [--repeats 5] [--scenes 3] [--quick] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import cv2
import numpy as np
from machine import FRAME_INTERVAL_MS, Headline, add_arguments, machine_line, report

from cablekit.flow import endpoint_error, make_flow_estimator, opencv_threads
from cablekit.flow.synthetic import CableSceneConfig, FlowPair, cable_flow_pair

SIZES = ((640, 480), (1280, 720))
THREADS = (1, 2)


def settings(quick: bool = False) -> list[tuple[str, str, dict]]:
    """``(label, method, options)`` of every estimator setting available here (with ``quick``:
    the default and the stock ultrafast preset)."""
    out = []
    for preset in ("ultrafast",) if quick else ("ultrafast", "fast", "medium"):
        out.append((f"dis {preset} finest 0", "dis", {"preset": preset}))
        out.append((f"dis {preset} stock", "dis", {"preset": preset, "finest_scale": None}))
    if quick:
        return out
    out.append(("dis ultrafast finest 0 stride 6", "dis", {"patch_stride": 6}))
    out.append(("dis ultrafast finest 0 up 1.5", "dis", {"upscale": 1.5}))
    out.append(("farneback", "farneback", {}))
    if hasattr(cv2, "optflow"):
        out += [("tvl1 (contrib)", "tvl1", {}), ("deepflow (contrib)", "deepflow", {})]
        out.append(("rlof (contrib)", "rlof", {}))
    else:
        print("note: opencv-contrib not installed (cv2.optflow): tvl1, deepflow, rlof rows skipped")
    return out


def scenes(count: int, cables_only: bool, size=(640, 480)) -> list[FlowPair]:
    config = CableSceneConfig(size=size, thickness=14, cables_only=cables_only)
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
    add_arguments(parser)
    args = parser.parse_args()
    machine = machine_line()
    print(machine)
    sizes, epe_size = SIZES, (640, 480)
    if args.quick:
        sizes, epe_size, args.scenes, args.repeats = ((320, 240),), (320, 240), 1, 1

    warp_pairs = scenes(args.scenes, cables_only=False, size=epe_size)
    moving_pairs = scenes(args.scenes, cables_only=True, size=epe_size)
    timing_pairs = {
        size: cable_flow_pair(np.random.default_rng(100), CableSceneConfig(size=size))
        for size in sizes
    }
    header = ["setting", "EPE warp", "EPE cables"] + [
        f"{w}x{h} {t}T ms" for (w, h) in sizes for t in THREADS
    ]
    print(f"OpenCV {cv2.__version__}, default threads {cv2.getNumThreads()}")
    print(f"EPE: mean px over cable pixels, {args.scenes} scenes {epe_size[0]}x{epe_size[1]}, "
          "14 px cables, <= 7 px")  # fmt: skip
    print(f"time: median of {args.repeats} runs per frame")
    print(" | ".join(f"{h:>16}" if i else f"{h:<32}" for i, h in enumerate(header)))
    rows = {}
    for label, method, options in settings(args.quick):
        estimator = make_flow_estimator(method, **options)
        row = [mean_cable_epe(estimator, warp_pairs), mean_cable_epe(estimator, moving_pairs)]
        for size in sizes:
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
        f"time ratio {sizes[0][0]}x{sizes[0][1]} 1T {default[2] / stock[2]:.1f}x"
    )
    for k, (w, h) in enumerate(sizes):
        one, two = default[2 + 2 * k], default[3 + 2 * k]
        print(f"default at {w}x{h}: {one:.1f} ms on 1 thread, {two:.1f} ms on 2 ({one / two:.2f}x)")
    (w, h), two = sizes[-1], default[-1]
    headlines = [
        Headline(
            "flow", f"DIS default (ultrafast, finest scale 0), {w}x{h} frame, 2 OpenCV threads",
            f"{two:.1f} ms/frame", FRAME_INTERVAL_MS / two,
            f"the camera's frame interval ({FRAME_INTERVAL_MS:.1f} ms)",
        ),
        Headline(
            "flow", f"DIS default against the stock ultrafast preset, end-point error on 14 px "
            f"cables ({epe_size[0]}x{epe_size[1]})", f"EPE {default[1]:.3f} px (stock "
            f"{stock[1]:.3f} px)", stock[1] / default[1], "lower error than the stock preset",
        ),
    ]  # fmt: skip
    report(headlines, args, machine)


if __name__ == "__main__":
    main()
