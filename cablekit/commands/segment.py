"""``cablekit segment SEQUENCE --out DIR``: interactive segmentation of a sequence.

Runs MSeg, MCor and the no-gripper ablation in one pass (they share the
accumulators) through the two-stage pipeline (flow || correlation) and writes
the result folder described in :mod:`cablekit.interactive.result_folder`: per-action float
images (all methods), masks and vote image of ``--method``, an overlay of the
votes on the target image, and ``result.json``.

``--arm-masks auto`` (default) excludes, per sample, the pixels the robot arm
covers (its arm mask dilated by ``--arm-margin`` pixels) when the sequence has
arm masks and its metadata does not flag ``poor_arm_masks``; ``on`` forces it
(an error without masks), ``off`` is the paper's formulation. The resolved
choice is stored in ``result.json`` (``parameters.use_arm_masks``).

``--photometric-max V`` (default :data:`~cablekit.interactive.config.PHOTOMETRIC_MAX`)
excludes moving samples whose flow-matched colour in image k differs by more
than V from the target's (occlusions: background the moved cable sweeps over;
see :mod:`cablekit.interactive.photometric`); ``off`` is the paper's formulation.

``--prior model|truth|none|FILE`` computes the target image's cable probability
once (:mod:`cablekit.detect.prior`) and stores it in the result folder;
``--method`` then defaults to ``mcor_prior`` (MCor where the probability exceeds
``--prior-min``). ``result.json`` records the source.

Defaults chosen on validation (issue 12): with ``--flow dis`` (the default) and no
``--method``, ``--prior`` or ``--beta``, the run uses the combination with the best
validation F_0.4 on simulated validation sequences,
:data:`~cablekit.interactive.config.SEGMENT_DEFAULT`, with its validated thresholds
(:meth:`~cablekit.interactive.SegmentationConfig.dis_mcor` /
:meth:`~cablekit.interactive.SegmentationConfig.fused`); any other flow, or a
``--beta``, uses that row of Table III. ``result.json`` records which
(``extra.combination``: method, prior, ``validated-dis`` or ``table-iii``). Where the
model's prior keeps almost nothing of what MCor segments (the model does not see this
cable), the default gives MCor's result and records ``extra.combination.fallback``
(:func:`fall_back_to_mcor`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from cablekit.commands.common import (
    add_flow_arguments,
    flow_estimator_from_args,
    photometric_max_value,
    with_option_names,
)
from cablekit.commands.fusion_options import add_fb_max_argument
from cablekit.detect.prior import PRIOR_KEPT_MIN
from cablekit.errors import CablekitError, InputError
from cablekit.interactive import (
    DEPTH_MODES,
    DIS_MCOR_THRESHOLDS,
    FUSED_THRESHOLDS,
    METHODS,
    PHOTOMETRIC_MAX,
    PRIOR_METHODS,
    SEGMENT_DEFAULT,
    TABLE_III,
    SegmentationConfig,
    SegmentationResult,
    SessionOptions,
    metric_depth_for,
    segment_sequence,
    union,
    vote_image,
)
from cablekit.interactive.display import contrasting_vote_overlay

#: Option of each configuration field, for the messages.
OPTION_NAMES = {
    "c0_min": "--c0-min",
    "r2_min": "--r2-min",
    "tau_s": "--tau-s",
    "std_min": "--std-min",
    "tau_n": "--tau-n",
    "tau_m": "--tau-m",
    "delta_g": "--delta-g",
    "arm_margin": "--arm-margin",
    "beta": "--beta",
    "photometric_max": "--photometric-max",
    "use_arm_masks": "--arm-masks on",
    "gripper depth": "--gripper-depth",
    "grow_occluded": "--grow-occluded",
    "grow_colour": "--grow-colour",
    "grow_c0_min": "--grow",
    "grow_r2_min": "--grow",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``segment`` sub-command."""
    p = subparsers.add_parser(
        "segment",
        help="segment the grasped cable of a sequence (MCor, MSeg, no-gripper ablation)",
        description="Segment the grasped, moved cable in the target (last) image of a CMCor "
        "sequence by correlating gripper motion with optical flow (MCor), by counting moving "
        "frames (MSeg), or by the flow standard deviation (flowstd, the no-gripper ablation). "
        "All float images are stored, so thresholds can be changed later.",
    )
    p.add_argument("sequence", type=Path, metavar="SEQUENCE", help="a CMCor sequence folder")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="result folder")
    p.add_argument(
        "--method",
        choices=METHODS,
        help="masks to draw (default: mcor_prior with a --prior; with --flow dis and no "
        f"--prior the validated combination, {SEGMENT_DEFAULT[0]} with prior "
        f"{SEGMENT_DEFAULT[1]}, or mcor where that prior keeps under "
        f"{round(100 * PRIOR_KEPT_MIN)}%% of mcor's pixels; else mcor)",
    )
    p.add_argument(
        "--prior",
        metavar="model|truth|none|FILE",
        help="cable prior of the target image: the learned model, the simulator's cable masks "
        "(truth), a probability .png/.npy, or none (default: the validated combination's with "
        f"--flow dis, {SEGMENT_DEFAULT[1]}; else none)",
    )
    p.add_argument(
        "--prior-min",
        type=float,
        metavar="P",
        help="prior gate: segment only where the cable probability exceeds P (default: with "
        f"--flow dis the validated {FUSED_THRESHOLDS['prior_min']:g}; with --beta 0.5)",
    )
    p.add_argument(
        "--prior-soft",
        action="store_true",
        help="soft gating: also multiply |c0| (MSeg: the count) by the probability",
    )
    add_flow_arguments(p)
    p.add_argument(
        "--beta",
        type=float,
        help=f"Table III row for tau_s, c0_min, R2_min: one of {sorted(TABLE_III)} (default: "
        "with --flow dis the thresholds chosen on validation for DIS, see the README; else 0.4)",
    )
    t = p.add_argument_group("thresholds (override --beta's row / Table II)")
    t.add_argument("--c0-min", type=float, metavar="C", help="MCor |c0| threshold")
    t.add_argument("--r2-min", type=float, metavar="R2", help="MCor R^2 threshold")
    t.add_argument("--tau-s", type=float, metavar="S", help="MSeg relative count threshold")
    t.add_argument("--std-min", type=float, metavar="M", help="flowstd threshold, metres")
    t.add_argument(
        "--tau-n", type=float, metavar="PX", help="noise suppression, pixels (default: 0.67)"
    )
    t.add_argument(
        "--tau-m", type=float, metavar="PX", help="MSeg motion threshold, px (default: 2.0)"
    )
    t.add_argument(
        "--delta-g", type=float, metavar="M", help="gripper sample step delta_g, m (default: 0.001)"
    )
    p.add_argument(
        "--depth",
        choices=DEPTH_MODES,
        default="gripper",
        help="Z of Eq. 3: the gripper depth (as in the paper) or per-pixel depth (default: gripper)",
    )
    p.add_argument("--gripper-depth", type=float, metavar="M", help="override the gripper depth")
    p.add_argument(
        "--arm-masks",
        choices=ARM_MASK_CHOICES,
        default="auto",
        help="exclude arm-covered samples: auto (default: when the sequence has arm masks and "
        "poor_arm_masks is not set), on, off (the paper's formulation)",
    )
    p.add_argument(
        "--arm-margin",
        type=float,
        metavar="PX",
        help="dilation of the arm masks, pixels (default: 4)",
    )
    p.add_argument(
        "--photometric-max",
        type=photometric_max_value,
        default=PHOTOMETRIC_MAX,
        metavar="V|off",
        help="exclude moving samples whose flow-matched colour differs by more than V (RGB, "
        f"0-255) from the target's: occlusions (default {PHOTOMETRIC_MAX:g}; off: the paper's "
        "formulation)",
    )
    grow = p.add_mutually_exclusive_group()
    grow.add_argument(
        "--grow",
        type=float,
        nargs=2,
        metavar=("C0", "R2"),
        help="grow mcor_prior's pixels along the prior where |c0| > C0 and R^2 > R2 "
        "(default: the validated bounds, with a prior and DIS flow)",
    )
    grow.add_argument("--no-grow", action="store_true", help="no seed growing of mcor_prior at all")
    p.add_argument(
        "--grow-occluded",
        type=photometric_max_value,
        default=argparse.SUPPRESS,
        metavar="P|off",
        help="also grow into the pixels the arm hid where the prior exceeds P (default: the "
        "validated gate, with a prior and DIS flow)",
    )
    p.add_argument(
        "--grow-colour",
        type=photometric_max_value,
        default=argparse.SUPPRESS,
        metavar="DE|off",
        help="colour check of growing: seeds and grown pixels within DE (CIELAB) of the seeds' "
        "shared colours (default: the validated bound, with a prior and DIS flow)",
    )
    add_fb_max_argument(p)
    p.add_argument(
        "--sequential", action="store_true", help="run flow and correlation in one thread"
    )
    p.set_defaults(func=run)


#: ``--arm-masks`` values and the ``use_arm_masks`` they give (None = auto).
ARM_MASK_CHOICES = ("auto", "on", "off")
ARM_MASK_VALUES = {"auto": None, "on": True, "off": False}


def config_from_args(args: argparse.Namespace) -> SegmentationConfig:
    """The thresholds: the ``--beta`` row of Table III, then any explicit flag."""
    try:
        return _config(args)
    except CablekitError as exc:
        raise with_option_names(exc, OPTION_NAMES) from None


def default_combination(args: argparse.Namespace) -> tuple[str, str, str]:
    """``(method, prior source, thresholds)`` of a run: what the flags name, else the defaults.

    With ``--flow dis`` and neither ``--method`` nor ``--prior`` the combination chosen on
    validation (:data:`~cablekit.interactive.config.SEGMENT_DEFAULT`); ``thresholds`` is
    ``"validated-dis"`` (no ``--beta`` with DIS: :meth:`SegmentationConfig.dis_mcor` or
    :meth:`SegmentationConfig.fused` for a prior method) or ``"table-iii"`` (the ``--beta``
    row, 0.4 by default).
    """
    flow = getattr(args, "flow", "dis")
    method, prior = getattr(args, "method", None), getattr(args, "prior", None)
    if _takes_segment_default(args):
        method, prior = SEGMENT_DEFAULT
    prior = prior if prior is not None else "none"
    method = method or ("mcor" if prior == "none" else "mcor_prior")
    thresholds = "validated-dis" if flow == "dis" and args.beta is None else "table-iii"
    return method, prior, thresholds


def _takes_segment_default(args: argparse.Namespace) -> bool:
    """DIS flow and neither ``--method`` nor ``--prior``: the run takes ``SEGMENT_DEFAULT``."""
    chosen = (getattr(args, "method", None), getattr(args, "prior", None))
    return getattr(args, "flow", "dis") == "dis" and chosen == (None, None)


def _base_config(args: argparse.Namespace, **values) -> SegmentationConfig:
    method, _, thresholds = default_combination(args)
    if thresholds == "table-iii":
        return SegmentationConfig.from_beta(0.4 if args.beta is None else args.beta, **values)
    if method in PRIOR_METHODS:
        return SegmentationConfig.fused(**values)
    return SegmentationConfig.dis_mcor(**values)


def _grow_values(args: argparse.Namespace) -> dict:
    """The growing fields that ``--grow``, ``--no-grow``, ``--grow-occluded`` and
    ``--grow-colour`` set (the others keep the defaults)."""
    values: dict = {}
    grow = getattr(args, "grow", None)
    if grow is not None:
        values.update(grow_c0_min=grow[0], grow_r2_min=grow[1])
    for name in ("grow_occluded", "grow_colour"):  # absent unless given; None: off
        if hasattr(args, name):
            values[name] = getattr(args, name)
    if getattr(args, "no_grow", False):
        values.update(grow_c0_min=None, grow_occluded=None)
    return values


def _config(args: argparse.Namespace) -> SegmentationConfig:
    grow_values = _grow_values(args)
    base = _base_config(
        args,
        use_arm_masks=ARM_MASK_VALUES[getattr(args, "arm_masks", "auto")],
        photometric_max=getattr(args, "photometric_max", PHOTOMETRIC_MAX),
        prior_soft=bool(getattr(args, "prior_soft", False)),
        fb_max=getattr(args, "fb_max", None),
        **grow_values,
    )
    return base.with_thresholds(
        arm_margin=getattr(args, "arm_margin", None),
        c0_min=args.c0_min,
        r2_min=args.r2_min,
        tau_s=args.tau_s,
        std_min=args.std_min,
        tau_n=args.tau_n,
        tau_m=args.tau_m,
        delta_g=args.delta_g,
        prior_min=getattr(args, "prior_min", None),
    )


def flow_crop_record(estimator) -> dict | None:
    """The region the flow ran on, for ``result.json``: the crop and its scale factor
    (the paper's ROI: the task board scaled 1.5x), or None for the whole image."""
    crop = getattr(estimator, "crop", None)
    if crop is None:
        return None
    return {
        "origin": [int(v) for v in crop.origin],
        "size": [int(v) for v in crop.size],
        "scale_factor": float(crop.scale_factor),
    }


def run(args: argparse.Namespace) -> int:
    """Segment one sequence and write its result folder; returns the exit status."""
    from cablekit.detect.prior import cable_prior, check_prior_source, model_prior_settings
    from cablekit.interactive.result_folder import check_result_directory, write_segmentation_result
    from cablekit.io import read_sequence
    from cablekit.sequence import split_actions, unusable_actions

    check_result_directory(args.out)
    config = config_from_args(args)
    method, prior_source, thresholds = default_combination(args)
    prior_source = check_prior_source(prior_source)
    if method in PRIOR_METHODS and prior_source == "none":
        raise InputError(f"--method {method}: needs --prior model|truth|FILE")
    sequence = read_sequence(args.sequence)
    try:
        metric = metric_depth_for(sequence, args.depth, gripper_depth=args.gripper_depth)
    except CablekitError as exc:
        raise with_option_names(exc, OPTION_NAMES) from None
    estimator = flow_estimator_from_args(args, sequence, args.sequence)
    plan = split_actions(sequence, config.delta_g)
    for line in unusable_actions(sequence, plan):
        print(f"cablekit segment: warning: {line}", file=sys.stderr)
    total = sum(len(s) for s in plan)
    # The two stages hand the GIL back and forth; a short switch interval keeps the flow
    # thread from waiting up to 5 ms behind the correlation thread (process-wide, restored).
    previous = sys.getswitchinterval()
    sys.setswitchinterval(min(previous, 0.0005))
    try:
        with tqdm(
            total=total, desc=f"segment {sequence.name}", unit="frame", file=sys.stderr
        ) as bar:
            result = segment_sequence(
                sequence,
                estimator,
                config,
                metric,
                progress=lambda done: bar.update(done - bar.n),
                options=SessionOptions(threaded=not args.sequential),
            )
    except CablekitError as exc:
        raise with_option_names(exc, OPTION_NAMES) from None
    finally:
        sys.setswitchinterval(previous)
    target = sequence.target_frame()
    result.prior = cable_prior(prior_source, target.rgb, args.sequence, sequence.name)
    result.prior_source = prior_source
    fallback = fall_back_to_mcor(args, result)
    if fallback is not None:
        method = "mcor"
    masks = result.masks(method)
    width, height = result.image_size
    votes = vote_image(masks, (height, width))
    overlay, _ = contrasting_vote_overlay(
        target.rgb, votes, sequence.grasped_segment, len(result.actions)
    )
    write_segmentation_result(
        args.out,
        result,
        method,
        overlay=overlay,
        extra={
            "sequence_dir": str(args.sequence),
            "beta": args.beta,
            "arm_masks": args.arm_masks,
            "flow_crop": flow_crop_record(estimator),
            "combination": {
                "method": method,
                "prior": prior_source,
                "thresholds": thresholds,
                "fallback": fallback,
            },
            "prior_model": model_prior_settings() if prior_source == "model" else None,
        },
    )
    timings = result.timings
    counts = ", ".join(
        f"action {a.action}: {int(m.sum())} px" for a, m in zip(result.actions, masks, strict=True)
    )
    photometric = "off" if config.photometric_max is None else f"{config.photometric_max:g}"
    print(
        f"segmented {sequence.name} ({method}, prior {prior_source}, {result.flow} flow, arm masks "
        f"{'on' if getattr(result.config, 'use_arm_masks', False) else 'off'}, photometric check "
        f"{photometric}, {timings.frames} frames, "
        f"{timings.frames_per_second():.1f} frames/s): {counts or 'no actions'}; "
        f"union {int(union(votes).sum())} px -> {args.out}"
    )
    if fallback is not None:
        print(
            f"warning: the cable prior kept {fallback['prior_kept_share']:.0%} of the "
            f"{fallback['mcor_pixels']} px that mcor segmented (the model does not see this "
            "cable), so the result is mcor's; --prior model keeps the prior",
            file=sys.stderr,
        )
    warn_prior_removed_everything(result, method, masks)
    return 0


def fall_back_to_mcor(args: argparse.Namespace, result: SegmentationResult) -> dict | None:
    """The validated default's fallback: with no ``--method``, ``--prior`` or ``--beta`` and
    DIS flow, a model prior that keeps too little of MCor's union
    (:func:`~cablekit.detect.prior.prior_keeps_mcor`) gives way to MCor with its validated
    thresholds (``--c0-min`` / ``--r2-min`` still apply): ``result.config`` is switched and the
    record for ``result.json`` returned; else None."""
    from cablekit.detect.prior import prior_keeps_mcor

    if not _takes_segment_default(args) or args.beta is not None:
        return None
    mcor = result.config.with_thresholds(
        **{k: v for k, v in DIS_MCOR_THRESHOLDS.items() if getattr(args, k, None) is None}
    )
    keeps, pixels, share = prior_keeps_mcor(result, mcor)
    if keeps:
        return None
    result.config = mcor
    return {
        "method": "mcor",
        "mcor_pixels": pixels,
        "prior_kept_share": round(share, 4),
        "below": PRIOR_KEPT_MIN,
    }


def warn_prior_removed_everything(result, method: str, masks: list) -> None:
    """Warn on stderr when a prior method segments nothing where its method without the
    prior segments something: the prior did not see this cable (a tiny or odd image)."""
    if not method.endswith("_prior") or any(m.any() for m in masks):
        return
    plain = sum(int(m.sum()) for m in result.masks(method.removesuffix("_prior")))
    if plain:
        print(
            f"warning: the cable prior removed all {plain} px that "
            f"{method.removesuffix('_prior')} segmented (the model may not see this cable); "
            "--prior none segments without it",
            file=sys.stderr,
        )
