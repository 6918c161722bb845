"""Benchmark: 3D shape from 15 views (640x480, 50 samples), joint refinement vs today's pipeline.

A tube capture of :mod:`cablekit.multiview.synthetic` (S-bend, radius 4 mm,
f = 600 px, 0.3 m, linear trajectory along the cable). The 2D cable models are
detected once; then, in this run, the triangulation-only pipeline
(``ShapeConfig(refine=False)``: epipolar matching, rejection, Eq. 6 spline) and
the full method (orientation, depth sweep, joint refinement, self-check) are
timed on the same models, and their 3D errors are printed.
Target (issue 13): <= 1 s for the full method.

Run: ``.venv/bin/python benchmarks/bench_multiview.py``
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from cablekit.multiview.metrics import shape_error
from cablekit.multiview.pipeline import ReconstructionConfig, detect_views, reconstruct
from cablekit.multiview.synthetic import (
    TubeCaptureConfig,
    trajectory_poses,
    tube_capture,
    tube_curve,
)

N_VIEWS, N_SAMPLES = 15, 50


def best_time(fn, rounds: int = 3) -> tuple[float, float, object]:
    """Best wall-clock and best process CPU seconds of ``rounds`` calls, and the last result.

    The CPU time (all threads of this process) is printed too because on a
    shared machine the wall-clock time includes waiting for a core.
    """
    best, best_cpu, out = np.inf, np.inf, None
    for _ in range(rounds):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return best, best_cpu, out


def main() -> None:
    cfg = TubeCaptureConfig()
    curve = tube_curve("s_bend", np.random.default_rng(1234))
    cap = tube_capture(curve, trajectory_poses("linear", N_VIEWS, cfg), cfg)
    t0 = time.perf_counter()
    models = detect_views([None] * N_VIEWS, cap.masks)
    t_detect = time.perf_counter() - t0
    full = ReconstructionConfig()
    full = replace(full, shape=replace(full.shape, n_samples=N_SAMPLES))
    today = replace(full, shape=replace(full.shape, refine=False))
    t_today, c_today, r_today = best_time(lambda: reconstruct(cap.cameras, models, config=today))
    t_full, c_full, r_full = best_time(
        lambda: reconstruct(cap.cameras, models, config=full, masks=cap.masks)
    )
    e_today = shape_error(r_today.estimate.spline, curve, tolerance=0.002)
    e_full = shape_error(r_full.estimate.spline, curve, tolerance=0.002)
    print(f"{N_VIEWS} views 640x480, {N_SAMPLES} samples (2D detection once: {t_detect:.2f} s)")
    print(
        f"  today (triangulation only):  {t_today * 1e3:7.1f} ms (CPU {c_today * 1e3:6.1f} ms)  3D mean "
        f"{1e3 * e_today.mean:.3f} mm, within 2 mm {e_today.coverage:.2f}"
    )
    print(
        f"  joint refinement + check:    {t_full * 1e3:7.1f} ms (CPU {c_full * 1e3:6.1f} ms)  3D mean "
        f"{1e3 * e_full.mean:.3f} mm, within 2 mm {e_full.coverage:.2f}, "
        f"confidence {r_full.check.confidence}"
    )
    print(
        f"  ratio joint / today: {t_full / t_today:.1f}x (CPU {c_full / c_today:.1f}x); "
        f"target <= 1 s: {'met' if t_full <= 1.0 else 'MISSED'} (wall), "
        f"{'met' if c_full <= 1.0 else 'MISSED'} (CPU)"
    )


if __name__ == "__main__":
    main()
