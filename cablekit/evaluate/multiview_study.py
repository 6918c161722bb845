"""The multi-view paper's Sec. IV-C/D study in simulation, behind ``cablekit reconstruct study``.

The rack scene (:mod:`cablekit.sim.rack`) seen along a linear and a circular
trajectory with n views; per row the 3D error against the true centre line
for the chosen correspondence and the other one, the reprojection error and
a held-out view's distance; calibration noise averaged over trials. The
harder synthetic tube scenes of :mod:`cablekit.multiview.study` (baseline
along the cable, 3D loop, occluding cable) are added at the same view
counts, each row saying whether the issue's target was met and whether the
self-check flagged it. Cable masks come from the simulator's segmentation,
a colour threshold or the learned model.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from cablekit.detect.mask import ColorThreshold, threshold_mask
from cablekit.io import output_folder, write_csv, write_json
from cablekit.io.multiview import MultiviewCapture, write_multiview
from cablekit.multiview.masks import learned_mask
from cablekit.multiview.metrics import shape_error
from cablekit.multiview.pipeline import (
    Reconstruction,
    ReconstructionConfig,
    detect_views,
    fill_masks,
    reconstruct,
)
from cablekit.multiview.report import other_method, settings_dict
from cablekit.multiview.study import MaskSource, tube_scene_row

STUDY_MARKER = "study.json"
#: RGB of the synthetic tubes' target cable (:func:`cablekit.multiview.synthetic.shade_image`).
TUBE_RGB = (200, 40, 40)


@dataclass(frozen=True)
class StudyOptions:
    """What the study runs.

    Attributes
    ----------
    counts : tuple of int
        Numbers of views.
    trajectories : tuple of str
        ``"linear"``, ``"circular"``.
    seed : int
        Scene seed (rack and tube scenes).
    masks : str
        One of :data:`STUDY_MASKS`.
    pose_noise_mm, pose_noise_deg : float
        Calibration noise per axis of every view.
    trials : int
        Noise draws averaged per row (1 without noise).
    hard_scenes : tuple of str
        Tube scenes of :data:`cablekit.multiview.study.TUBE_SCENES`.
    """

    counts: tuple[int, ...] = (2, 5, 15, 50, 100)
    trajectories: tuple[str, ...] = ("linear", "circular")
    seed: int = 0
    masks: str = "truth"
    pose_noise_mm: float = 0.0
    pose_noise_deg: float = 0.0
    trials: int = 1
    hard_scenes: tuple[str, ...] = ()


@dataclass
class StudyResult:
    """Rows and the examples drawn of :func:`run_study`.

    Attributes
    ----------
    rows : list of dict
        Rack rows (:func:`study_row`, averaged over trials).
    hard_rows : list of dict
        Tube scene rows (:func:`cablekit.multiview.study.tube_scene_row`).
    report : dict
        The content of ``study.json``.
    examples : dict of str to Reconstruction
        The linear 15-view reconstructions per correspondence (when studied).
    example_capture : MultiviewCapture or None
        Its input, as a ``CAPTURE`` folder of ``cablekit reconstruct``.
    held_view : (rgb, camera) or None
        The held-out view of the rack scene.
    truth : (M, 3) float array
        The rack cable's centre line.
    """

    rows: list[dict]
    hard_rows: list[dict]
    report: dict
    examples: dict[str, Reconstruction] = field(default_factory=dict)
    example_capture: MultiviewCapture | None = None
    held_view: tuple | None = None
    truth: np.ndarray | None = None


STUDY_INTRO = """# Multi-view 3D shape study

Simulated wrist-camera captures of one cable (640x480, f = 600 px): linear and
circular trajectories, n views each, the paper's same-parameter correspondence
and epipolar matching (both followed by the joint refinement unless
`--no-refine`). 3D errors are distances from the estimated spline to the true
centre line. *Reprojection* is the mean distance (px) of the matched 2D samples
to the projected spline. *Paper norm* is the paper's "mean error norm" of
Sec. III-C, `sqrt(e^T e) / (n_s n_p)` over all reprojection errors `e_ij`: the
Euclidean norm of the error vector divided by the number of samples, so it
shrinks as 1/sqrt(count) for a fixed per-sample error and is not a mean.
*Held-out view* is the mean distance (px) from the projected spline to the 2D
curve of a view not used for the estimate.

"""


def study_row(
    trajectory: str, n: int, result: Reconstruction, truth: np.ndarray, seconds: float
) -> dict:
    """One line of the study table."""
    est = result.estimate
    err = shape_error(est.spline, truth)
    held = result.held_out_errors[0] if result.held_out_errors else np.array([np.nan])
    return {
        "trajectory": trajectory,
        "views": n,
        "correspondence": est.correspondence,
        "mean_3d_mm": 1e3 * err.mean,
        "max_3d_mm": 1e3 * err.maximum,
        "coverage": err.coverage,
        "reproj_mean_px": est.summary.mean,
        "reproj_max_px": est.summary.maximum,
        "paper_norm_px": est.summary.paper_norm,
        "held_out_mean_px": float(np.nanmean(held)),
        "views_kept": int(est.views_kept.sum()),
        "observations_used": int(est.used.sum()),
        "confidence": result.check.confidence if result.check is not None else None,
        "seconds": seconds,
    }


def average_rows(rows: list[dict]) -> dict:
    """The mean of study rows over calibration-noise trials (with the spread of the 3D error)."""
    out = dict(rows[0])
    for key, value in rows[0].items():
        if isinstance(value, int | float) and key != "views":
            out[key] = float(np.mean([r[key] for r in rows]))
    out["trials"] = len(rows)
    out["mean_3d_mm_std"] = float(np.std([r["mean_3d_mm"] for r in rows]))
    return out


def _mean_3d(row: dict) -> str:
    if row.get("trials", 1) > 1:
        return f"{row['mean_3d_mm']:.3f} ± {row['mean_3d_mm_std']:.3f}"
    return f"{row['mean_3d_mm']:.3f}"


def study_table(rows: list[dict]) -> str:
    """Markdown table of the rack rows."""
    head = (
        "| trajectory | views | correspondence | 3D mean [mm] | 3D max [mm] | reproj. mean [px] "
        "| reproj. max [px] | paper norm [px] | held-out view [px] | views kept |\n"
        "| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n"
    )
    lines = [
        f"| {r['trajectory']} | {r['views']} | {r['correspondence']} | {_mean_3d(r)} | "
        f"{r['max_3d_mm']:.3f} | {r['reproj_mean_px']:.3f} | {r['reproj_max_px']:.3f} | "
        f"{r['paper_norm_px']:.4f} | {r['held_out_mean_px']:.3f} | {r['views_kept']:g} |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def hard_scene_table(rows: list[dict]) -> str:
    """Markdown table of the synthetic tube scenes (empty string for none)."""
    if not rows:
        return ""
    head = (
        "\n## Harder scenes (synthetic tubes, radius 4 mm, 0.3 m)\n\n"
        "Target: mean <= 1 mm and >= 95 % of the cable within 2 mm (2 views: <= 3 mm). "
        "*Flagged*: the self-check's confidence is low and it warns.\n\n"
        "| scene | trajectory | views | 3D mean [mm] | within 2 mm | target met | confidence "
        "| flagged |\n| --- | --- | ---: | ---: | ---: | --- | --- | --- |\n"
    )
    lines = [
        f"| {r['scene']} | {r['trajectory']} | {r['views']} | {r['mean_3d_mm']:.3f} | "
        f"{r['within_2mm']:.2f} | {'yes' if r['meets_target'] else 'no'} | {r['confidence']} | "
        f"{'yes' if r['flagged'] else 'no'} |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def study_markdown(result: StudyResult) -> str:
    """``study.md``: heading, explanation, the rack table and the hard scenes."""
    return STUDY_INTRO + study_table(result.rows) + hard_scene_table(result.hard_rows)


def tube_mask_source(masks: str, config: ReconstructionConfig) -> MaskSource | None:
    """How the tube scenes' views are segmented: rendered (None), colour or learned."""
    if masks == "truth":
        return None
    if masks == "colour":
        threshold = ColorThreshold(TUBE_RGB)
        return lambda images: [threshold_mask(im, threshold) for im in images]
    low, high = config.masks.low, config.masks.high
    return lambda images: [learned_mask(im, low, high) for im in images]


def _rack_rows(
    scene,
    options: StudyOptions,
    config: ReconstructionConfig,
    out: StudyResult,
    progress: Callable[[int], None],
) -> None:
    """The rack scene's rows (and the linear 15-view example) into ``out``."""
    from cablekit.sim.rack import perturb_pose

    noise_rng = np.random.default_rng(options.seed + 1)
    held_view = scene.render(scene.held_out_pose())
    truth_masks = options.masks == "truth"
    held_model = detect_views([held_view.rgb], [held_view.mask if truth_masks else None], config)[0]
    out.held_view = (held_view.rgb, held_view.camera)
    for traj in options.trajectories:
        for n in options.counts:
            captured = scene.capture(scene.trajectory(traj).poses(n))
            views = [*captured, held_view]
            progress(n)
            given = [v.mask if truth_masks else None for v in captured]
            masks = fill_masks([v.rgb for v in captured], given, config)
            models = [*detect_views([None] * n, masks, config), held_model]
            held = np.zeros(len(views), dtype=bool)
            held[-1] = True
            per_method: dict[str, list[dict]] = {}
            for trial in range(options.trials):
                cameras = [
                    v.camera.with_pose(
                        perturb_pose(
                            v.camera.world_T_camera,
                            noise_rng,
                            1e-3 * options.pose_noise_mm,
                            np.deg2rad(options.pose_noise_deg),
                        )
                    )
                    for v in views
                ]
                for cfg in (config, other_method(config)):
                    t0 = time.perf_counter()
                    result = reconstruct(cameras, models, held, cfg)
                    row = study_row(traj, n, result, out.truth, time.perf_counter() - t0)
                    per_method.setdefault(cfg.shape.correspondence, []).append(row)
                    if traj == "linear" and n == 15 and trial == 0:
                        out.examples[cfg.shape.correspondence] = result
                if traj == "linear" and n == 15 and trial == 0:
                    out.example_capture = MultiviewCapture(
                        cameras=cameras,
                        images=[v.rgb for v in views],
                        masks=[v.mask for v in views],
                        held_out=held,
                        cable_color=config.threshold.color,
                        color_tolerance=config.threshold.tolerance,
                        ground_truth=out.truth,
                    )
            out.rows.extend(average_rows(r) for r in per_method.values())


def run_study(
    options: StudyOptions,
    config: ReconstructionConfig,
    progress: Callable[[int], None] | None = None,
) -> StudyResult:
    """Run the study (module docstring); ``progress(k)`` is called as k views are done."""
    from cablekit.sim.rack import build_rack_scene

    step = progress or (lambda k: None)
    scene = build_rack_scene(rng=np.random.default_rng(options.seed))
    threshold = ColorThreshold(tuple(int(255 * c) for c in scene.config.cable_rgba[:3]))
    source = "colour" if options.masks == "colour" else "learned"
    config = replace(config, threshold=threshold, masks=replace(config.masks, source=source))
    noisy = options.pose_noise_mm > 0 or options.pose_noise_deg > 0
    options = replace(options, trials=options.trials if noisy else 1)
    out = StudyResult([], [], {}, truth=scene.centerline())
    try:
        _rack_rows(scene, options, config, out, step)
        tube_masks = tube_mask_source(options.masks, config)
        for name in options.hard_scenes:
            for traj in options.trajectories:
                for n in options.counts:
                    row = tube_scene_row(name, traj, n, options.seed, config, tube_masks)
                    out.hard_rows.append(row)
                    step(n)
    finally:
        scene.close()
    out.report = {
        "scene": {
            "seed": options.seed,
            "image_size": [scene.config.width, scene.config.height],
            "focal_length_px": scene.config.focal_length,
            "camera_distance_m": scene.config.camera_distance,
            "rack_spacing_m": scene.config.rack_spacing,
            "cable_diameter_mm": 2e3 * scene.config.cable_radius,
            "masks": options.masks,
            "pose_noise_mm": options.pose_noise_mm,
            "pose_noise_deg": options.pose_noise_deg,
            "trials": options.trials,
        },
        "settings": settings_dict(config),
        "paper_fig6_linear_px": {str(k): v for k, v in _paper_fig6().items()},
        "rows": out.rows,
        "hard_scenes": out.hard_rows,
    }
    return out


def _paper_fig6() -> dict:
    from cablekit.evaluate.multiview_figures import PAPER_FIG6

    return PAPER_FIG6["linear"]


def write_study(out_dir: Path, result: StudyResult, figures: bool) -> None:
    """``study.json``, ``study.csv``, ``study.md``, figures and ``example_input/``."""
    from cablekit.evaluate.multiview_figures import plot_reprojection, plot_shape, plot_study

    with output_folder(out_dir, "study") as tmp:
        (tmp / "study.md").write_text(study_markdown(result))
        write_csv(tmp / "study.csv", result.rows)
        if figures:
            plot_study(tmp / "study.png", result.rows)
            if result.examples and result.held_view is not None:
                main = next(iter(result.examples.values()))
                rgb, camera = result.held_view
                plot_shape(tmp / "shape_linear_15.png", main, result.truth)
                plot_reprojection(
                    tmp / "reprojection_linear_15.png",
                    rgb,
                    camera,
                    main,
                    result.examples,
                    len(main.models) - 1,
                )
        if result.example_capture is not None:
            write_multiview(tmp / "example_input", result.example_capture)
        write_json(tmp / STUDY_MARKER, result.report)
