"""Benchmark: nearest-point triangulation (Eq. 4-5 of the multi-view paper), batched vs loop.

100 cable samples seen from 20 views along the paper's linear trajectory
(640x480 camera, 10 cm). The reference is Eq. 4-5 written ray by ray in Python
(``nearest_point_loop`` of tests/multiview_oracle.py, the straightforward form);
the batched solve is :func:`cablekit.multiview.triangulate.nearest_points`,
parallel-ray check included.
Target (DESIGN.md): <= 0.4 ms and >= 100x the loop, measured in this run.

``--quick`` times fewer calls (the same inputs).

Run: ``.venv/bin/python benchmarks/bench_triangulate.py [--quick] [--json FILE]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from machine import Headline, add_arguments, machine_line, report
from multiview_oracle import nearest_point_loop

from cablekit.camera import Camera
from cablekit.multiview.trajectory import LinearTrajectory, look_at
from cablekit.multiview.triangulate import nearest_points, view_rays

N_SAMPLES, N_VIEWS = 100, 20


def best_time(fn, repeats: int, rounds: int = 5) -> float:
    """Best mean seconds per call over ``rounds`` rounds of ``repeats`` calls."""
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeats)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args()
    machine = machine_line()
    print(machine)
    rng = np.random.default_rng(0)
    cam = Camera.from_intrinsics(600.0, 600.0, 319.5, 239.5, 640, 480)
    poses = LinearTrajectory(look_at([0, 0, 0.6], [0, 0, 0.3], [0, 1, 0])).poses(N_VIEWS)
    cams = [cam.with_pose(T) for T in poses]
    s = np.linspace(-0.1, 0.1, N_SAMPLES)
    points = np.column_stack([s, 0.01 * np.sin(15 * s), 0.3 - 0.04 * (1 - (s / 0.1) ** 2)])
    pixels = np.stack([c.project(points)[0] for c in cams]) + rng.normal(
        0, 0.3, (N_VIEWS, N_SAMPLES, 2)
    )
    origins, directions = view_rays(cams, pixels)

    batched = nearest_points(origins, directions)
    loop = nearest_point_loop(origins, directions)
    agree = float(np.abs(batched - loop).max())

    loops, calls = (1, 1) if args.quick else (3, 3)
    t_loop = best_time(lambda: nearest_point_loop(origins, directions), loops, calls)
    t_batch = best_time(
        lambda: nearest_points(origins, directions), *((20, 1) if args.quick else (300, 5))
    )
    rays = N_SAMPLES * N_VIEWS
    print(f"triangulation, {N_SAMPLES} samples x {N_VIEWS} views ({rays} rays), one core")
    print(
        f"  per-ray Python loop (Eq. 4-5): {t_loop * 1e3:8.3f} ms  ({t_loop / rays * 1e6:.1f} us/ray)"
    )
    print(f"  batched solve:                 {t_batch * 1e3:8.3f} ms  (target <= 0.4 ms)")
    print(f"  speed-up:                      {t_loop / t_batch:8.1f} x  (target >= 100 x)")
    print(f"  max |batched - loop|:          {agree:.2e} m")
    err = np.linalg.norm(batched - points, axis=1)
    print(
        f"  3D error with 0.3 px noise:    mean {err.mean() * 1e3:.3f} mm, max {err.max() * 1e3:.3f} mm"
    )
    headline = Headline(
        "multi-view",
        f"triangulation (Eq. 4-5), {N_SAMPLES} samples x {N_VIEWS} views, one core",
        f"{t_batch * 1e3:.3f} ms (loop {t_loop * 1e3:.1f} ms)",
        t_loop / t_batch,
        "faster than the per-ray Python loop",
        ">= 100x the loop (DESIGN.md: <= 0.4 ms where the loop takes ~40 ms)",
        100.0,
    )
    report([headline], args, machine)


if __name__ == "__main__":
    main()
