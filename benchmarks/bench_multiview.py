"""Benchmark: 3D shape from 15 views (640x480, 50 samples), joint refinement vs today's pipeline.

A tube capture of :mod:`cablekit.multiview.synthetic` (S-bend, radius 4 mm,
f = 600 px, 0.3 m, linear trajectory along the cable). The 2D cable models are
detected once; then, in this run, the triangulation-only pipeline
(``ShapeConfig(refine=False)``: epipolar matching, rejection, Eq. 6 spline) and
the full method (orientation, depth sweep, joint refinement, self-check) are
timed on the same models, and their 3D errors are printed.
Target: <= 1 s for the full method.

The reconstruction has no same-run reference that bounds it, so its target is an
absolute budget (``<= 1 s``, the ratio 1 s / measured; the CPU time is printed
too, less moved by other load). ``--quick``: 5 views, 20 samples, one round.

Run: ``.venv/bin/python benchmarks/bench_multiview.py [--quick] [--json FILE]``
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np
from machine import Headline, add_arguments, machine_line, report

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
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args()
    machine = machine_line()
    print(machine)
    n_views, n_samples, rounds = (5, 20, 1) if args.quick else (N_VIEWS, N_SAMPLES, 3)
    cfg = TubeCaptureConfig()
    curve = tube_curve("s_bend", np.random.default_rng(1234))
    cap = tube_capture(curve, trajectory_poses("linear", n_views, cfg), cfg)
    t0 = time.perf_counter()
    models = detect_views([None] * n_views, cap.masks)
    t_detect = time.perf_counter() - t0
    full = ReconstructionConfig()
    full = replace(full, shape=replace(full.shape, n_samples=n_samples))
    today = replace(full, shape=replace(full.shape, refine=False))
    t_today, c_today, r_today = best_time(
        lambda: reconstruct(cap.cameras, models, config=today), rounds
    )
    t_full, c_full, r_full = best_time(
        lambda: reconstruct(cap.cameras, models, config=full, masks=cap.masks), rounds
    )
    e_today = shape_error(r_today.estimate.spline, curve, tolerance=0.002)
    e_full = shape_error(r_full.estimate.spline, curve, tolerance=0.002)
    print(f"{n_views} views 640x480, {n_samples} samples (2D detection once: {t_detect:.2f} s)")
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
    headline = Headline(
        "multi-view",
        f"3D shape from {n_views} views (640x480, {n_samples} samples), joint refinement + "
        "self-check",
        f"{t_full:.2f} s (CPU {c_full:.2f} s; triangulation only {t_today:.2f} s); 3D mean "
        f"{1e3 * e_full.mean:.3f} mm",
        1.0 / t_full,
        "under the 1 s budget",
        "<= 1 s (an absolute budget: ratio >= 1x)",
        1.0,
    )
    report([headline], args, machine)


if __name__ == "__main__":
    main()
