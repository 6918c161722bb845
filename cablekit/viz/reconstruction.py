"""Rerun view of a reconstruction folder (``cablekit reconstruct INPUT_DIR --out DIR``).

Entities (static; views from the input folder named in ``reconstruction.json``)::

    world/spline                      the 3D B-spline (200 samples)
    world/spline/control_points       its control points
    world/grasp                       grasp point and gripper axes (x red = cable axis,
                                      y green = closing, z blue = approach)
    world/views/view_VV               camera pose + Pinhole of view VV
    world/views/view_VV/image         its image
    world/views/view_VV/reprojection  the 3D spline projected into it, labelled with the
                                      view's mean reprojection error
    world/rays                        rays from every used camera to the spline samples
    summary                           reprojection and grasp figures (text)
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from cablekit.io.multiview import MultiviewCapture, read_multiview
from cablekit.multiview.reconstruction_folder import read_reconstruction_report, read_spline
from cablekit.viz.recording import log_camera, rerun


def log_grasp(rec: Any, grasp: dict, length: float = 0.03) -> None:
    """The grasp point and the three axes of ``world_T_gripper``."""
    rr = rerun()
    T = np.asarray(grasp["world_T_gripper"], dtype=np.float64)
    origin = T[:3, 3]
    rec.log("world/grasp", rr.Points3D([origin], radii=0.004, labels=[f"grasp u={grasp['u']:.2f}"]), static=True)
    rec.log(
        "world/grasp/axes",
        rr.Arrows3D(
            origins=[origin] * 3,
            vectors=(T[:3, :3] * length).T,
            colors=[(230, 50, 50), (50, 200, 50), (50, 90, 230)],
        ),
        static=True,
    )


def log_views(rec: Any, capture: MultiviewCapture, samples: np.ndarray, report: dict) -> None:
    """Every camera with its image, the reprojected spline and the rays to the samples."""
    rr = rerun()
    used = [int(v) for v in report.get("views_used", range(len(capture.cameras)))]
    per_view = report.get("reprojection", {}).get("per_view_mean_px") or []
    error_of = dict(zip(used, per_view, strict=False))
    rays = []
    for i, (camera, image) in enumerate(zip(capture.cameras, capture.images, strict=True)):
        base = f"world/views/view_{i:02d}"
        log_camera(rec, base, camera)
        rec.log(f"{base}/image", rr.Image(image), static=True)
        uv, _ = camera.project(samples)
        ok = np.isfinite(uv).all(axis=1)
        err = error_of.get(i)
        kind = "held out" if bool(capture.held_out[i]) else ("used" if i in error_of else "rejected")
        label = f"view {i} ({kind})" + ("" if err is None else f": {err:.2f} px")
        rec.log(f"{base}/reprojection", rr.LineStrips2D([uv[ok]], labels=[label], colors=[(255, 60, 60)]), static=True)
        if i in error_of:
            for point in samples[:: max(1, len(samples) // 12)]:
                rays.append(np.stack([camera.center, point]))
    if rays:
        rec.log("world/rays", rr.LineStrips3D(rays, radii=0.0004, colors=[(200, 200, 200)]), static=True)


def log_reconstruction(rec: Any, directory: Path) -> None:
    """Log a reconstruction folder (see the module docstring for the entities)."""
    rr = rerun()
    directory = Path(directory)
    report = read_reconstruction_report(directory)
    spline = read_spline(directory)
    samples = spline.sample(200)
    rec.log("world/spline", rr.LineStrips3D([samples], radii=0.0015, colors=[(240, 60, 60)]), static=True)
    rec.log("world/spline/control_points", rr.Points3D(spline.control_points, radii=0.002), static=True)
    if isinstance(report.get("grasp"), dict):
        log_grasp(rec, report["grasp"])
    source = report.get("input")
    if source and (Path(source) / "cameras.json").is_file():
        log_views(rec, read_multiview(Path(source)), samples, report)
    summary = {k: report.get(k) for k in ("correspondence", "reprojection", "grasp", "views_used", "ground_truth")}
    text = "```json\n" + json.dumps(summary, indent=1) + "\n```"
    rec.log("summary", rr.TextDocument(text, media_type="text/markdown"), static=True)
