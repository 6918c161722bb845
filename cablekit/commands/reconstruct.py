"""``cablekit reconstruct``: 3D cable shape and grasp from wrist-camera views (paper 001).

Two uses of one sub-command:

``cablekit reconstruct CAPTURE --out DIR``
    Reads a multi-view folder (images, optional masks, ``cameras.json``; format
    in :mod:`cablekit.io.multiview`), segments views without a mask with the
    learned model (``--masks colour``: the colour threshold), detects the
    cable in every view, estimates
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
    the linear 15-view case and ``example_input/`` (a ready CAPTURE).

A folder literally called ``study`` is passed as ``./study``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cablekit.commands.common import parse_list
from cablekit.errors import InputError
from cablekit.multiview.choices import CORRESPONDENCES, MASK_SOURCES, STUDY_MASKS

if TYPE_CHECKING:
    from cablekit.multiview.pipeline import ReconstructionConfig

#: ``--masks`` of CAPTURE (views without a mask); the study's are STUDY_MASKS (every view).
INPUT_MASKS = MASK_SOURCES


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "reconstruct",
        help="3D cable shape and grasp from wrist-camera views (or 'study')",
        description="Estimate the 3D shape of a cable from calibrated views (multi-view paper, "
        "Sec. II-III): 2D cable model per view, correspondence, ray triangulation, 3D B-spline, "
        "reprojection error, grasp at the middle. 'cablekit reconstruct study --out DIR' runs the "
        "paper's trajectory / number-of-views study in simulation instead.",
        epilog="CAPTURE holds cameras.json and the images (see cablekit.io.multiview). "
        "A folder literally named 'study' is given as ./study.",
    )
    p.add_argument("input", metavar="CAPTURE|study", help="multi-view folder, or 'study'")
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
    g.add_argument(
        "--masks",
        choices=sorted({*INPUT_MASKS, *STUDY_MASKS, "threshold"}),
        default=None,
        help="CAPTURE: how views without a mask file are segmented, 'learned' (the shipped "
        "model, default) or 'colour' (cable_color of cameras.json); study: every view's mask "
        "from the simulator ('truth', default), 'colour' or 'learned' ('threshold' = 'colour')",
    )
    g.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    s = p.add_argument_group("study")
    views_help = "view counts studied (default: 2,5,15,50,100)"
    s.add_argument("--views", default="2,5,15,50,100", metavar="LIST", help=views_help)
    trajectories_help = "camera trajectories studied: linear, circular (default: both)"
    s.add_argument(
        "--trajectories", default="linear,circular", metavar="LIST", help=trajectories_help
    )
    s.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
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
        metavar="LIST",
        help="synthetic tube scenes also studied, at the same view counts and trajectories: "
        "s_bend, baseline (cable along the linear baseline), loop3d, crossing (a second cable "
        "occluding the target); 'none' for none (default: all four)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    study = args.input == "study"
    config = config_from_args(args, study)
    if study:
        return run_study(args, config)
    return run_reconstruct(Path(args.input), args.out, config, not args.no_figures)


def mask_choice(value: str | None, study: bool) -> str:
    """``--masks`` for the form run (default: learned for CAPTURE, truth for the study)."""
    if value is None:
        return "truth" if study else "learned"
    value = "colour" if value == "threshold" else value
    allowed = STUDY_MASKS if study else INPUT_MASKS
    if value not in allowed:
        form = "study" if study else "CAPTURE"
        raise InputError(
            f"--masks: expected one of {', '.join(allowed)} with {form}, got {value!r}"
        )
    return value


def config_from_args(args: argparse.Namespace, study: bool = False) -> ReconstructionConfig:
    """The reconstruction settings named on the command line."""
    for name in ("samples", "control"):
        if getattr(args, name) < 4:
            raise InputError(f"--{name}: expected at least 4, got {getattr(args, name)}")
    if args.reject_px <= 0:
        raise InputError(f"--reject-px: expected a positive number, got {args.reject_px}")
    from cablekit.multiview.masks import MaskSourceConfig
    from cablekit.multiview.pipeline import ReconstructionConfig
    from cablekit.multiview.shape import ShapeConfig

    args.masks = mask_choice(args.masks, study)
    shape = ShapeConfig(
        correspondence=args.correspondence,
        n_samples=args.samples,
        n_control=args.control,
        reject_px=args.reject_px,
        reference_view=args.reference_view,
        refine=not args.no_refine,
    )
    source = "colour" if args.masks == "colour" else "learned"
    return ReconstructionConfig(shape=shape, masks=MaskSourceConfig(source=source))


# --- reconstruct CAPTURE ----------------------------------------------------------------


def run_reconstruct(input_dir: Path, out: Path, config: ReconstructionConfig, figures: bool) -> int:
    """``cablekit reconstruct CAPTURE --out DIR``."""
    from cablekit.evaluate.reconstruction import (
        capture_config,
        reconstruct_capture,
        write_reconstruction,
    )
    from cablekit.io.multiview import MAX_VIEW_PIXELS, check_output_location, read_multiview

    check_output_location(out, "reconstruction")
    capture = read_multiview(input_dir)
    config = capture_config(capture, config)
    missing = sum(m is None for m in capture.masks)
    print(
        f"reconstruct: {len(capture.cameras)} views from {input_dir}"
        + (f" ({missing} without a mask: {config.masks.source} masks)" if missing else ""),
        file=sys.stderr,
    )
    if capture.missing_masks:
        print(
            f"reconstruct: warning: {len(capture.missing_masks)} mask files that cameras.json "
            f"names do not exist (first {capture.missing_masks[0]}); those views get "
            f"{config.masks.source} masks",
            file=sys.stderr,
        )
    if capture.reduced:
        first = min(capture.reduced)
        (w, h), cam = capture.reduced[first], capture.cameras[first]
        print(
            f"reconstruct: warning: {len(capture.reduced)} views above "
            f"{MAX_VIEW_PIXELS / 1e6:.1f} megapixels reduced for the reconstruction (view "
            f"{first}: {w}x{h} to {cam.width}x{cam.height}); pixel figures are of the reduced views",
            file=sys.stderr,
        )
    found = reconstruct_capture(capture, config, str(input_dir))
    write_reconstruction(out, capture, found, figures)
    print_summary(found.report)
    check = found.report["self_check"]
    for line in check["warnings"] if check else []:
        print(f"reconstruct: warning: {line}", file=sys.stderr)
    print(f"reconstruct: wrote {out}", file=sys.stderr)
    return 0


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


def study_scenes(text: str) -> list[str]:
    """``--hard-scenes``: tube scene names, or none."""
    from cablekit.multiview.study import TUBE_SCENES

    hard = [] if text == "none" else parse_list(text, "hard-scenes", str)
    for name in hard:
        if name not in TUBE_SCENES:
            raise InputError(
                f"--hard-scenes: expected names from {', '.join(TUBE_SCENES)} or 'none', "
                f"got {name!r}"
            )
    return hard


def run_study(args: argparse.Namespace, config: ReconstructionConfig) -> int:
    """``cablekit reconstruct study --out DIR``."""
    from tqdm import tqdm

    from cablekit.evaluate.multiview_study import (
        StudyOptions,
        study_markdown,
        write_study,
    )
    from cablekit.evaluate.multiview_study import run_study as study
    from cablekit.io.multiview import check_output_location
    from cablekit.sim.rack import TRAJECTORIES

    check_output_location(args.out, "study")
    if args.pose_noise_mm < 0 or args.pose_noise_deg < 0:
        raise InputError("--pose-noise-mm, --pose-noise-deg: expected values >= 0")
    if args.trials < 1:
        raise InputError(f"--trials: expected at least 1, got {args.trials}")
    options = StudyOptions(
        counts=tuple(study_counts(args.views)),
        trajectories=tuple(study_trajectories(args.trajectories, TRAJECTORIES)),
        seed=args.seed,
        masks=args.masks,
        pose_noise_mm=args.pose_noise_mm,
        pose_noise_deg=args.pose_noise_deg,
        trials=args.trials,
        hard_scenes=tuple(study_scenes(args.hard_scenes)),
    )
    total = len(options.trajectories) * sum(options.counts) * (1 + len(options.hard_scenes))
    with tqdm(total=total, desc="study", unit="view", file=sys.stderr) as bar:
        result = study(options, config, bar.update)
    write_study(args.out, result, not args.no_figures)
    text = study_markdown(result)
    print(text[text.index("| trajectory") :], end="")
    print(f"reconstruct study: wrote {args.out}", file=sys.stderr)
    return 0
