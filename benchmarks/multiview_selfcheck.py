"""Does the self-check flag every missed target? A confusion table over synthetic tube captures.

Renders :mod:`cablekit.multiview.synthetic` captures of every curve family
(and the S-bend with an occluding cable, ``crossing``) for the given seeds,
trajectories and view counts, reconstructs each with the full method and
counts, per case, whether the target was met (<= 1 mm mean and >= 95 %
within 2 mm; <= 3 mm with 2 views) against whether the self-check flagged it
(confidence ``low``, with a warning). Prints one JSON line per case, then the
confusion table. With ``--cache DIR`` every case's self-check inputs are kept
(cameras, 2D curves, mask medial axes, bridged gaps, the 3D spline, the truth) so that
``--recheck`` re-scores them with the current self-check without
reconstructing again (for calibrating its thresholds on tuning seeds).

Run: ``.venv/bin/python benchmarks/multiview_selfcheck.py --seeds 400,401 --cache /tmp/sc``
(tuning seeds; then ``--recheck`` re-scores), fresh seeds (e.g. 700,701) for the verdict.
``--radius-mm`` and ``--supersample`` vary the capture (a thinner or thicker tube, aliased
masks); ``--no-outline-fit`` detects the 2D curves without :mod:`cablekit.detect.silhouette`.
``--quick`` runs one case (the S-bend, seed 300, linear, 3 views) in seconds.
"""

from __future__ import annotations

import argparse
import json
import pickle
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from cablekit.detect.model import CableModelConfig
from cablekit.detect.silhouette import OutlineFitConfig
from cablekit.detect.spline import BSplineCurve
from cablekit.errors import CablekitError
from cablekit.multiview.metrics import shape_error
from cablekit.multiview.pipeline import ReconstructionConfig, detect_views, reconstruct
from cablekit.multiview.selfcheck import mask_medial_axis, self_check
from cablekit.multiview.study import meets_target
from cablekit.multiview.synthetic import (
    TubeCaptureConfig,
    occluder_curve,
    trajectory_poses,
    tube_capture,
    tube_curve,
)

FAMILIES = ("s_bend", "baseline", "loop3d", "wave", "crossing")


def run_case(
    family: str,
    seed: int,
    traj: str,
    n: int,
    cfg: TubeCaptureConfig | None = None,
    method: ReconstructionConfig | None = None,
) -> dict:
    """Reconstruct one capture; the row and the self-check's inputs."""
    kind = "s_bend" if family == "crossing" else family
    rng = np.random.default_rng(seed)
    curve = tube_curve(kind, rng)
    occ = occluder_curve(curve, rng) if family == "crossing" else None
    cfg = cfg or TubeCaptureConfig()
    cap = tube_capture(curve, trajectory_poses(traj, n, cfg), cfg, occ)
    case = {"family": family, "seed": seed, "trajectory": traj, "views": n, "truth": curve}
    t0 = time.perf_counter()
    try:
        models = detect_views([None] * n, cap.masks, method)
        res = reconstruct(cap.cameras, models, config=method, masks=cap.masks)
    except CablekitError as exc:
        case["error"] = str(exc)
        return case
    case["seconds"] = time.perf_counter() - t0
    est = res.estimate
    oriented = res.used_views[est.views_oriented]
    case.update(
        spline=est.spline.to_dict(),
        cameras=[cap.cameras[i] for i in oriented],
        index=oriented.tolist(),
        curves=[models[i].curve.sample(400) for i in oriented],
        axes=[mask_medial_axis(cap.masks[i]) for i in oriented],
        gaps=[(models[i].gaps, models[i].width) for i in oriented],
    )
    return case


def score(case: dict) -> dict:
    """The row of one case with the current self-check."""
    row = {k: case[k] for k in ("family", "seed", "trajectory", "views")}
    if "error" in case:
        row.update(error=case["error"], meets_target=False, confidence="low", flagged=True)
        return row
    spline = BSplineCurve.from_dict(case["spline"])
    check = self_check(
        case["cameras"],
        case["index"],
        spline,
        case["curves"],
        axes=case["axes"],
        gaps=case.get("gaps"),
    )
    err = shape_error(spline, case["truth"], tolerance=0.002)
    mean_mm = 1e3 * err.mean
    row.update(
        mean_mm=round(mean_mm, 3),
        within_2mm=round(err.coverage, 3),
        meets_target=meets_target(case["views"], mean_mm, err.coverage),
        confidence=check.confidence,
        flagged=check.confidence == "low",
        predicted_mm=round(check.predicted_error_mm, 3),
        loose=round(check.unconstrained_share, 3),
        min_cov=round(min(v.coverage for v in check.views), 3),
        max_chamfer=round(max(v.chamfer_px for v in check.views), 3),
        warnings=check.warnings,
        seconds=round(case.get("seconds", float("nan")), 2),
    )
    return row


def confusion(rows: list[dict]) -> str:
    """Missed / met targets against flagged / not flagged, as a Markdown table."""
    cell = {
        (m, f): sum(1 for r in rows if r["meets_target"] == m and r["flagged"] == f)
        for m in (True, False)
        for f in (True, False)
    }
    return (
        "| | flagged (low) | not flagged |\n| --- | ---: | ---: |\n"
        f"| target missed | {cell[False, True]} | {cell[False, False]} |\n"
        f"| target met | {cell[True, True]} | {cell[True, False]} |\n"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--families", default=",".join(FAMILIES))
    p.add_argument("--seeds", default="300,301")
    p.add_argument("--trajectories", default="linear,circular")
    p.add_argument("--views", default="2,3,5,10,15,20,30,50")
    p.add_argument("--cache", type=Path, default=None, help="keep / reuse the cases here")
    p.add_argument("--recheck", action="store_true", help="only re-score the cached cases")
    p.add_argument("--radius-mm", type=float, default=4.0, help="tube radius (default: 4)")
    p.add_argument("--supersample", type=int, default=4, help="mask supersampling (1 = aliased)")
    p.add_argument(
        "--no-outline-fit", action="store_true", help="2D centre lines without the outline fit"
    )
    p.add_argument("--quick", action="store_true", help="one case: s_bend, seed 300, linear, 3")
    args = p.parse_args()
    if args.quick:
        args.families, args.seeds, args.trajectories, args.views = "s_bend", "300", "linear", "3"
    capture = replace(
        TubeCaptureConfig(), radius=1e-3 * args.radius_mm, supersample=args.supersample
    )
    method = ReconstructionConfig(
        model=CableModelConfig(outline=OutlineFitConfig(enabled=not args.no_outline_fit))
    )
    rows = []
    for family in args.families.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            for traj in args.trajectories.split(","):
                for n in (int(v) for v in args.views.split(",")):
                    path = None
                    if args.cache is not None:
                        path = args.cache / f"{family}_{seed}_{traj}_{n}.pkl"
                    if path is not None and path.is_file():
                        case = pickle.loads(path.read_bytes())
                    elif args.recheck:
                        continue
                    else:
                        case = run_case(family, seed, traj, n, capture, method)
                        if path is not None:
                            path.parent.mkdir(parents=True, exist_ok=True)
                            path.write_bytes(pickle.dumps(case))
                    row = score(case)
                    rows.append(row)
                    print(json.dumps(row), flush=True)
    print(confusion(rows), end="")
    missed = [r for r in rows if not r["meets_target"] and not r["flagged"]]
    for r in missed:
        print(f"UNFLAGGED MISS: {json.dumps(r)}")


if __name__ == "__main__":
    main()
