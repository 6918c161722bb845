"""Accuracy table on independent tube captures: mean 3D error and share within 2 mm per view count.

Renders :mod:`cablekit.multiview.synthetic` captures (radius 4 mm, 640x480,
f = 600 px, 0.3 m, masks at 4x area-downsampled), detects the 2D curves and
reconstructs with the current method and, with ``--today``, with the
triangulated spline alone (``refine=False``), printing one JSON line per case
(mean / max error in mm, share of the cable within 2 mm, the self-check's
confidence and warnings, seconds). Slow: minutes per curve at 100 views.

``--quick``: the linear trajectory with 3 views only, both methods.

Run: ``.venv/bin/python benchmarks/multiview_table.py --kind s_bend --seed 200 [--quick]``
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from cablekit.errors import CablekitError
from cablekit.multiview.metrics import shape_error
from cablekit.multiview.pipeline import ReconstructionConfig, detect_views, reconstruct
from cablekit.multiview.study import meets_target
from cablekit.multiview.synthetic import (
    CURVES,
    TubeCaptureConfig,
    occluder_curve,
    trajectory_poses,
    tube_capture,
    tube_curve,
)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--kind", choices=CURVES, default="s_bend")
    p.add_argument("--seed", type=int, default=200)
    p.add_argument("--occluder", action="store_true", help="a second cable crossing above")
    p.add_argument("--trajectories", default="linear,circular")
    p.add_argument("--views", default="2,3,5,10,15,20,30,50,100")
    p.add_argument("--today", action="store_true", help="also without the joint refinement")
    p.add_argument("--quick", action="store_true", help="linear, 3 views, both methods")
    args = p.parse_args()
    if args.quick:
        args.trajectories, args.views, args.today = "linear", "3", True
    cfg = TubeCaptureConfig()
    rng = np.random.default_rng(args.seed)
    curve = tube_curve(args.kind, rng)
    occ = occluder_curve(curve, rng) if args.occluder else None
    full = ReconstructionConfig()
    methods = {"joint": full}
    if args.today:
        methods["today"] = replace(full, shape=replace(full.shape, refine=False))
    for traj in args.trajectories.split(","):
        for n in (int(v) for v in args.views.split(",")):
            cap = tube_capture(curve, trajectory_poses(traj, n, cfg), cfg, occ)
            models = detect_views([None] * n, cap.masks)
            for name, config in methods.items():
                row = {
                    "kind": args.kind,
                    "seed": args.seed,
                    "trajectory": traj,
                    "views": n,
                    "method": name,
                }
                t0 = time.perf_counter()
                try:
                    res = reconstruct(cap.cameras, models, config=config, masks=cap.masks)
                except CablekitError as exc:  # a refused case is a row too
                    row["error"] = f"{type(exc).__name__}: {exc}"
                else:
                    err = shape_error(res.estimate.spline, curve, tolerance=0.002)
                    row.update(
                        mean_mm=1e3 * err.mean,
                        max_mm=1e3 * err.maximum,
                        within_2mm=err.coverage,
                        meets_target=meets_target(n, 1e3 * err.mean, err.coverage),
                        confidence=res.check.confidence,
                        warnings=res.check.warnings,
                    )
                row["seconds"] = time.perf_counter() - t0
                print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
