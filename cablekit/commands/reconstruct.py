"""``cablekit reconstruct``: 3D cable shape and grasp from wrist-camera views (paper 001).

Two uses of one sub-command:

``cablekit reconstruct INPUT_DIR --out DIR``
    Reads a multi-view folder (images, optional masks, ``cameras.json``; format
    in :mod:`cablekit.io.multiview`), detects the cable in every view, estimates
    the 3D spline and the grasp, and writes ``DIR/reconstruction.json``,
    ``DIR/spline.json`` (degree, knots, control points), ``DIR/centerline.ply``,
    ``DIR/shape.png`` (Fig. 3: 3D curve with XY / XZ projections) and
    ``DIR/reprojection.png`` (Fig. 5: the 3D spline over a held-out view).

``cablekit reconstruct study --out DIR``
    The paper's Sec. IV-C/D study in simulation: linear vs circular trajectory,
    n = 2, 5, 15, 50, 100 views, the paper's same-parameter correspondence and
    epipolar matching with 2 px rejection; mean and max 3D error (mm) against the
    ground truth and reprojection error (px). Writes ``study.json``,
    ``study.csv``, ``study.md``, ``study.png`` (like Fig. 6), the figures of
    the linear 15-view case and ``example_input/`` (a ready INPUT_DIR).

A folder literally called ``study`` is passed as ``./study``.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from cablekit.camera import Camera
from cablekit.commands.common import parse_list
from cablekit.detect.mask import ColorThreshold
from cablekit.errors import CablekitError, InputError
from cablekit.evaluate.figures import new_figure
from cablekit.io import output_folder, write_csv, write_json
from cablekit.io.multiview import (
    RESULT_FILE,
    MultiviewCapture,
    check_output_location,
    read_multiview,
    write_multiview,
    write_ply_polyline,
)
from cablekit.multiview.metrics import shape_error
from cablekit.multiview.pipeline import (
    Reconstruction,
    ReconstructionConfig,
    detect_views,
    reconstruct,
)
from cablekit.multiview.shape import CORRESPONDENCES, ShapeConfig
from cablekit.multiview.study import TUBE_SCENES, tube_scene_row

STUDY_MARKER = "study.json"
PAPER_FIG6 = {"linear": {2: 4.8, 100: 2.8}}


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "reconstruct",
        help="3D cable shape and grasp from wrist-camera views (or 'study')",
        description="Estimate the 3D shape of a cable from calibrated views (multi-view paper, "
        "Sec. II-III): 2D cable model per view, correspondence, ray triangulation, 3D B-spline, "
        "reprojection error, grasp at the middle. 'cablekit reconstruct study --out DIR' runs the "
        "paper's trajectory / number-of-views study in simulation instead.",
        epilog="INPUT_DIR holds cameras.json and the images (see cablekit.io.multiview). "
        "A folder literally named 'study' is given as ./study.",
    )
    p.add_argument("input", metavar="INPUT_DIR|study", help="multi-view folder, or 'study'")
    p.add_argument("--out", type=Path, required=True, help="output folder (replaced if a result)")
    g = p.add_argument_group("method")
    g.add_argument(
        "--correspondence",
        choices=CORRESPONDENCES,
        default="epipolar",
        help="epipolar matching with rejection (default) or the paper's same parameters; "
        "the other one is reported alongside",
    )
    g.add_argument("--samples", type=int, default=50, help="samples along the cable (default 50)")
    g.add_argument("--control", type=int, default=10, help="3D spline control points (default 10)")
    g.add_argument(
        "--reject-px", type=float, default=2.0, help="rejection threshold (default 2 px)"
    )
    g.add_argument(
        "--reference-view",
        type=int,
        default=None,
        help="reference view of the matching, an index among the views used (default: middle)",
    )
    g.add_argument(
        "--no-refine",
        action="store_true",
        help="skip the joint refinement against all views (the paper's triangulated spline)",
    )
    g.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    s = p.add_argument_group("study")
    s.add_argument("--views", default="2,5,15,50,100", help="view counts (default 2,5,15,50,100)")
    s.add_argument("--trajectories", default="linear,circular", help="default linear,circular")
    s.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    s.add_argument(
        "--masks",
        choices=("truth", "threshold"),
        default="truth",
        help="cable masks from the simulator's segmentation (default) or a colour threshold",
    )
    s.add_argument(
        "--pose-noise-mm",
        type=float,
        default=0.0,
        help="calibration error: position noise per axis of every view, mm (default 0)",
    )
    s.add_argument(
        "--trials",
        type=int,
        default=1,
        help="calibration-noise draws averaged per row (default 1; only with noise)",
    )
    s.add_argument(
        "--pose-noise-deg",
        type=float,
        default=0.0,
        help="calibration error: rotation noise per axis of every view, degrees (default 0)",
    )
    s.add_argument(
        "--hard-scenes",
        default="s_bend,baseline,loop3d,crossing",
        help="synthetic tube scenes also studied, at the same view counts and trajectories: "
        "s_bend, baseline (cable along the linear baseline), loop3d, crossing (a second cable "
        "occluding the target); 'none' for none (default all four)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    config = config_from_args(args)
    if args.input == "study":
        return run_study(args, config)
    return run_reconstruct(Path(args.input), args.out, config, not args.no_figures)


def config_from_args(args: argparse.Namespace) -> ReconstructionConfig:
    """The reconstruction settings named on the command line."""
    for name in ("samples", "control"):
        if getattr(args, name) < 4:
            raise InputError(f"--{name}: expected at least 4, got {getattr(args, name)}")
    if args.reject_px <= 0:
        raise InputError(f"--reject-px: expected a positive number, got {args.reject_px}")
    shape = ShapeConfig(
        correspondence=args.correspondence,
        n_samples=args.samples,
        n_control=args.control,
        reject_px=args.reject_px,
        reference_view=args.reference_view,
        refine=not args.no_refine,
    )
    return ReconstructionConfig(shape=shape)


def settings_dict(config: ReconstructionConfig) -> dict:
    """The ``settings`` entry of ``reconstruction.json`` and ``study.json``."""
    return {
        "samples": config.shape.n_samples,
        "control_points": config.shape.n_control,
        "reject_px": config.shape.reject_px,
        "refine": config.shape.refine,
    }


def other_method(config: ReconstructionConfig) -> ReconstructionConfig:
    """The same settings with the other correspondence (to report both)."""
    name = next(c for c in CORRESPONDENCES if c != config.shape.correspondence)
    return replace(config, shape=replace(config.shape, correspondence=name))


# --- reconstruct INPUT_DIR ----------------------------------------------------------------


def summary_dict(result: Reconstruction, ground_truth: np.ndarray | None) -> dict:
    """JSON-ready description of a reconstruction."""
    est = result.estimate
    oriented = (
        np.ones(len(result.used_views), bool) if est.views_oriented is None else est.views_oriented
    )
    out = {
        "correspondence": est.correspondence,
        "refined_from": est.refined_from,
        "self_check": result.check.to_dict() if result.check is not None else None,
        "views_not_oriented": result.used_views[~oriented].tolist(),
        "reprojection": est.summary.to_dict(),
        "views_used": result.used_views.tolist(),
        "views_rejected": result.used_views[~est.views_kept].tolist(),
        "observations_used": int(est.used.sum()),
        "observations_found": int(np.isfinite(est.observations).all(axis=2).sum()),
        "grasp": est.grasp.to_dict(),
        "spline_length_m": est.spline.length(),
        "held_out": [
            {
                "view": int(i),
                "mean_px": float(np.nanmean(e)) if np.isfinite(e).any() else None,
                "max_px": float(np.nanmax(e)) if np.isfinite(e).any() else None,
            }
            for i, e in zip(result.held_out_views, result.held_out_errors, strict=True)
        ],
    }
    if ground_truth is not None:
        out["ground_truth"] = shape_error(est.spline, ground_truth).to_dict()
    return out


def run_reconstruct(input_dir: Path, out: Path, config: ReconstructionConfig, figures: bool) -> int:
    """``cablekit reconstruct INPUT_DIR --out DIR``."""
    check_output_location(out, RESULT_FILE, "reconstruction")
    capture = read_multiview(input_dir)
    if capture.cable_color is not None:
        config = replace(
            config, threshold=ColorThreshold(capture.cable_color, capture.color_tolerance)
        )
    print(f"reconstruct: {len(capture.cameras)} views from {input_dir}", file=sys.stderr)
    models = detect_views(capture.images, capture.masks, config)
    masks = [m if m is not None else md.mask for m, md in zip(capture.masks, models, strict=True)]
    result = reconstruct(capture.cameras, models, capture.held_out, config, masks)
    try:
        alternative = reconstruct(
            capture.cameras, models, capture.held_out, other_method(config), masks
        )
    except CablekitError as exc:
        alternative = None
        alt_error = {"correspondence": other_method(config).shape.correspondence, "error": str(exc)}
    report = {
        "input": str(input_dir),
        "settings": settings_dict(config),
        **summary_dict(result, capture.ground_truth),
        "alternative": (
            alt_error if alternative is None else summary_dict(alternative, capture.ground_truth)
        ),
    }
    with output_folder(out, RESULT_FILE, "reconstruction") as tmp:
        write_json(tmp / "spline.json", result.estimate.spline.to_dict())
        write_ply_polyline(tmp / "centerline.ply", result.estimate.spline.sample(200))
        if figures:
            plot_shape(tmp / "shape.png", result, capture.ground_truth)
            view = figure_view(capture)
            plot_reprojection(
                tmp / "reprojection.png",
                capture.images[view],
                capture.cameras[view],
                result,
                {r.estimate.correspondence: r for r in (result, alternative) if r is not None},
                view,
            )
        write_json(tmp / RESULT_FILE, report)
    print_summary(report)
    for line in report["self_check"]["warnings"] if report["self_check"] else []:
        print(f"reconstruct: warning: {line}", file=sys.stderr)
    print(f"reconstruct: wrote {out}", file=sys.stderr)
    return 0


def figure_view(capture: MultiviewCapture) -> int:
    """The view drawn in the reprojection figure: the first held-out one, else the last."""
    held = np.flatnonzero(capture.held_out)
    return int(held[0]) if held.size else len(capture.cameras) - 1


def _fmt(value: object, digits: int = 3) -> str:
    """A number for the summary, ``n/a`` when missing (null in the JSON)."""
    return "n/a" if value is None else f"{value:.{digits}f}"


def print_summary(report: dict) -> None:
    """A few lines on stdout: reprojection, self-check and confidence, grasp, alternative."""
    rep = report["reprojection"]
    grasp = report["grasp"]["position"]
    where = "n/a" if grasp is None or None in grasp else f"{np.round(grasp, 4).tolist()} m"
    print(
        f"{report['correspondence']}: reprojection mean {_fmt(rep['mean_px'])} px, max "
        f"{_fmt(rep['max_px'])} px over {rep['count']} samples; grasp at {where}"
    )
    check = report.get("self_check")
    if check:
        print(
            f"  self-check: confidence {check['confidence']}; view coverage >= "
            f"{_fmt(check['min_view_coverage'], 2)}, chamfer <= "
            f"{_fmt(check['max_view_chamfer_px'], 2)} px, predicted error "
            f"{_fmt(check['predicted_error_mm'], 2)} mm"
        )
        for line in check["warnings"]:
            print(f"  warning: {line}")
    if "ground_truth" in report:
        gt = report["ground_truth"]
        print(
            f"  3D error vs ground truth: mean {_fmt(gt['mean_mm'])} mm, "
            f"max {_fmt(gt['max_mm'])} mm"
        )
    alt = report["alternative"]
    if "error" in alt:
        print(f"{alt['correspondence']}: failed ({alt['error']})")
        return
    line = f"{alt['correspondence']}: reprojection mean {_fmt(alt['reprojection']['mean_px'])} px"
    if "ground_truth" in alt:
        line += f", 3D mean {_fmt(alt['ground_truth']['mean_mm'])} mm"
    if alt.get("self_check"):
        line += f", confidence {alt['self_check']['confidence']}"
    print(line)


# --- figures --------------------------------------------------------------------------------


def equal_aspect_3d(ax, points: np.ndarray) -> None:
    """One millimetre is as long on every axis of a 3D plot; at most 4 ticks per axis."""
    from matplotlib.ticker import MaxNLocator

    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.maximum(hi - lo, 0.05 * float(np.max(hi - lo)) + 1e-9)
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - span[0] / 2, mid[0] + span[0] / 2)
    ax.set_ylim(mid[1] - span[1] / 2, mid[1] + span[1] / 2)
    ax.set_zlim(mid[2] - span[2] / 2, mid[2] + span[2] / 2)
    ax.set_box_aspect(tuple(span))
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))


def plot_shape(path: Path, result: Reconstruction, ground_truth: np.ndarray | None) -> None:
    """Fig. 3: the 3D spline, its XZ and XY projections, the grasp; the ground truth if known."""
    est = result.estimate
    q = est.spline.sample(300) * 1e3
    g = est.grasp
    fig = new_figure(13, 4.2)
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    ax.plot(q[:, 0], q[:, 1], q[:, 2], "-", color="tab:blue", lw=2, label="estimate")
    if ground_truth is not None:
        t = np.asarray(ground_truth) * 1e3
        ax.plot(t[:, 0], t[:, 1], t[:, 2], "k--", lw=1, label="ground truth")
    ax.scatter(*(g.position * 1e3), color="tab:orange", s=30, label="grasp (u = 0.5)")
    ax.quiver(*(g.position * 1e3), *(g.axis * 20), color="tab:orange")
    equal_aspect_3d(ax, q)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]", labelpad=10)
    ax.set_zlabel("z [mm]")
    ax.legend(loc="upper left", fontsize=8)
    for k, (a, b, name) in enumerate(((0, 2, "XZ"), (0, 1, "XY"))):
        ax2 = fig.add_subplot(1, 3, 2 + k)
        ax2.plot(q[:, a], q[:, b], "-", color="tab:blue", lw=2)
        if ground_truth is not None:
            ax2.plot(t[:, a], t[:, b], "k--", lw=1)
        ax2.plot(g.position[a] * 1e3, g.position[b] * 1e3, "o", color="tab:orange")
        ax2.set_xlabel("xyz"[a] + " [mm]")
        ax2.set_ylabel("xyz"[b] + " [mm]")
        ax2.set_title(f"{name} projection")
        ax2.set_aspect("equal", adjustable="datalim")
        ax2.grid(alpha=0.3)
    fig.suptitle(f"3D cable shape ({est.correspondence}, {len(result.used_views)} views)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def plot_reprojection(
    path: Path,
    image: np.ndarray,
    camera: Camera,
    result: Reconstruction,
    methods: dict[str, Reconstruction],
    view: int,
) -> None:
    """Fig. 5: the 3D splines projected over one view next to its detected 2D curve."""
    fig = new_figure(8, 6.2)
    ax = fig.subplots()
    ax.imshow(image)
    c = result.models[view].curve.sample(400)
    ax.plot(c[:, 0], c[:, 1], "-", color="lime", lw=3, alpha=0.6, label="detected 2D spline")
    # not red: the cable itself often is
    styles = {"epipolar": "b-", "same_parameter": "c--"}
    for name, res in methods.items():
        uv, _ = camera.project(res.estimate.spline.sample(400))
        ax.plot(uv[:, 0], uv[:, 1], styles.get(name, "m-"), lw=1.2, label=f"3D spline, {name}")
    held = "held-out view" if view in result.held_out_views.tolist() else "view"
    ax.set_title(f"Reprojection over {held} {view}")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def plot_study(path: Path, rows: list[dict]) -> None:
    """Fig. 6: reprojection and 3D error against the number of views, per trajectory and method."""
    fig = new_figure(12, 4.5)
    axes = fig.subplots(1, 2)
    colors = {"linear": "tab:blue", "circular": "tab:orange"}
    marks = {"epipolar": "o-", "same_parameter": "s--"}
    for traj in sorted({r["trajectory"] for r in rows}):
        for method in sorted({r["correspondence"] for r in rows}):
            sel = [r for r in rows if r["trajectory"] == traj and r["correspondence"] == method]
            n = [r["views"] for r in sel]
            for ax, key in zip(axes, ("reproj_mean_px", "mean_3d_mm"), strict=True):
                ax.plot(
                    n,
                    [r[key] for r in sel],
                    marks[method],
                    color=colors.get(traj),
                    label=f"{traj}, {method}",
                )
    ref = PAPER_FIG6["linear"]
    axes[0].plot(list(ref), list(ref.values()), "k*", ms=10, label="paper, linear (real robot)")
    axes[0].set_ylabel("mean reprojection error [px]")
    axes[1].set_ylabel("mean 3D error [mm]")
    axes[1].axhline(0.5, color="gray", lw=0.8, ls=":", label="target 0.5 mm")
    counts = sorted({r["views"] for r in rows} | set(ref))
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xticks(counts, [str(c) for c in counts])
        ax.minorticks_off()
        ax.set_xlabel("number of views n_p")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle("Effect of trajectory and number of views (simulated racks, 640x480)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


# --- study ----------------------------------------------------------------------------------


def study_counts(text: str) -> list[int]:
    """``--views``: the view counts of the study, each at least 2."""
    counts = parse_list(text, "views")
    if min(counts) < 2:
        raise InputError(f"--views: expected view counts >= 2, got {text!r}")
    return counts


def study_trajectories(text: str, known: tuple[str, ...]) -> list[str]:
    """``--trajectories``: trajectory names, each one of ``known``."""
    names = parse_list(text, "trajectories", str)
    for name in names:
        if name not in known:
            raise InputError(
                f"--trajectories: expected names from {', '.join(known)}, got {name!r}"
            )
    return names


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


def study_table(rows: list[dict]) -> str:
    """Markdown table of the study."""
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
        "*Flagged*: the self-check's confidence is below high (low: it also warns).\n\n"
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


def run_study(args: argparse.Namespace, config: ReconstructionConfig) -> int:
    """``cablekit reconstruct study --out DIR``."""
    from tqdm import tqdm

    from cablekit.sim.rack import TRAJECTORIES, build_rack_scene, perturb_pose

    check_output_location(args.out, STUDY_MARKER, "study")
    counts = study_counts(args.views)
    trajectories = study_trajectories(args.trajectories, TRAJECTORIES)
    if args.pose_noise_mm < 0 or args.pose_noise_deg < 0:
        raise InputError("--pose-noise-mm, --pose-noise-deg: expected values >= 0")
    if args.trials < 1:
        raise InputError(f"--trials: expected at least 1, got {args.trials}")
    hard = [] if args.hard_scenes == "none" else parse_list(args.hard_scenes, "hard-scenes", str)
    for name in hard:
        if name not in TUBE_SCENES:
            raise InputError(
                f"--hard-scenes: expected names from {', '.join(TUBE_SCENES)} or 'none', "
                f"got {name!r}"
            )
    noisy = args.pose_noise_mm > 0 or args.pose_noise_deg > 0
    trials = args.trials if noisy else 1
    scene = build_rack_scene(rng=np.random.default_rng(args.seed))
    noise_rng = np.random.default_rng(args.seed + 1)
    truth = scene.centerline()
    held_view = scene.render(scene.held_out_pose())
    threshold = ColorThreshold(tuple(int(255 * c) for c in scene.config.cable_rgba[:3]))
    config = replace(config, threshold=threshold)
    truth_masks = args.masks == "truth"
    rows: list[dict] = []
    examples: dict[str, Reconstruction] = {}
    example_capture = None
    bar = tqdm(
        total=len(trajectories) * sum(counts) * (1 + len(hard)),
        desc="study",
        unit="view",
        file=sys.stderr,
    )
    hard_rows: list[dict] = []
    try:
        held_mask = held_view.mask if truth_masks else None
        held_model = detect_views([held_view.rgb], [held_mask], config)[0]
        for traj in trajectories:
            for n in counts:
                captured = scene.capture(scene.trajectory(traj).poses(n))
                views = [*captured, held_view]
                bar.update(n)
                masks = [v.mask if truth_masks else None for v in captured]
                models = [*detect_views([v.rgb for v in captured], masks, config), held_model]
                held = np.zeros(len(views), dtype=bool)
                held[-1] = True
                per_method: dict[str, list[dict]] = {}
                for trial in range(trials):
                    cameras = [
                        v.camera.with_pose(
                            perturb_pose(
                                v.camera.world_T_camera,
                                noise_rng,
                                1e-3 * args.pose_noise_mm,
                                np.deg2rad(args.pose_noise_deg),
                            )
                        )
                        for v in views
                    ]
                    if trial == 0:
                        first_cameras = cameras
                    for cfg in (config, other_method(config)):
                        t0 = time.perf_counter()
                        result = reconstruct(cameras, models, held, cfg)
                        row = study_row(traj, n, result, truth, time.perf_counter() - t0)
                        per_method.setdefault(cfg.shape.correspondence, []).append(row)
                        if traj == "linear" and n == 15 and trial == 0:
                            examples[cfg.shape.correspondence] = result
                rows.extend(average_rows(r) for r in per_method.values())
                if traj == "linear" and n == 15:
                    example_capture = MultiviewCapture(
                        cameras=first_cameras,
                        images=[v.rgb for v in views],
                        masks=[v.mask for v in views],
                        held_out=held,
                        cable_color=threshold.color,
                        color_tolerance=threshold.tolerance,
                        ground_truth=truth,
                    )
        for name in hard:
            for traj in trajectories:
                for n in counts:
                    hard_rows.append(tube_scene_row(name, traj, n, args.seed, config))
                    bar.update(n)
    finally:
        bar.close()
        scene.close()
    report = {
        "scene": {
            "seed": args.seed,
            "image_size": [scene.config.width, scene.config.height],
            "focal_length_px": scene.config.focal_length,
            "camera_distance_m": scene.config.camera_distance,
            "rack_spacing_m": scene.config.rack_spacing,
            "cable_diameter_mm": 2e3 * scene.config.cable_radius,
            "masks": args.masks,
            "pose_noise_mm": args.pose_noise_mm,
            "pose_noise_deg": args.pose_noise_deg,
            "trials": trials,
        },
        "settings": settings_dict(config),
        "paper_fig6_linear_px": {str(k): v for k, v in PAPER_FIG6["linear"].items()},
        "rows": rows,
        "hard_scenes": hard_rows,
    }
    with output_folder(args.out, STUDY_MARKER, "study") as tmp:
        (tmp / "study.md").write_text(STUDY_INTRO + study_table(rows) + hard_scene_table(hard_rows))
        write_csv(tmp / "study.csv", rows)
        if not args.no_figures:
            plot_study(tmp / "study.png", rows)
            if examples:
                main = examples[config.shape.correspondence]
                plot_shape(tmp / "shape_linear_15.png", main, truth)
                plot_reprojection(
                    tmp / "reprojection_linear_15.png",
                    held_view.rgb,
                    held_view.camera,
                    main,
                    examples,
                    len(main.models) - 1,
                )
        if example_capture is not None:
            write_multiview(tmp / "example_input", example_capture)
        write_json(tmp / STUDY_MARKER, report)
    print(study_table(rows) + hard_scene_table(hard_rows), end="")
    print(f"reconstruct study: wrote {args.out}", file=sys.stderr)
    return 0
