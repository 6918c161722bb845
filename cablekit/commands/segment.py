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

The work is :func:`cablekit.segment.segment_folder` (the defaults chosen on
validation, the flow crop, the prior and its fallback are described there);
this module parses the options into :class:`~cablekit.segment.SegmentOptions`,
prints and exits.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from cablekit.commands.common import (
    add_flow_arguments,
    flow_options,
    photometric_max_value,
    with_option_names,
)
from cablekit.commands.fusion_options import add_fb_max_argument
from cablekit.errors import CablekitError
from cablekit.interactive.config import (
    FUSED_THRESHOLDS,
    METHODS,
    PHOTOMETRIC_MAX,
    PRIOR_KEPT_MIN,
    SEGMENT_DEFAULT,
    TABLE_III,
)
from cablekit.interactive.depth import DEPTH_MODES
from cablekit.segment import ARM_MASK_VALUES, VALIDATED, SegmentOptions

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
    "grow_c0_min": "--grow-bounds",
    "grow_r2_min": "--grow-bounds",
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
    add_segment_arguments(p)
    p.add_argument(
        "--online",
        action="store_true",
        help="online order, as a robot delivers it: flow each kept frame as it is read "
        "against its action's first kept image, and the target (last) against those, one "
        "flow per action; prints the latency after the target image (default: offline, "
        "every frame flowed from the target)",
    )
    p.set_defaults(func=run)


def add_segment_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--out`` and every option of ``segment`` but ``--online`` (``replay`` takes them)."""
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
    p.add_argument(
        "--grow",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="grow mcor_prior's pixels along the prior while the flow stays coherent with the "
        "gripper (default: on with a prior and DIS flow, at the validated bounds; as in "
        "cablekit evaluate)",
    )
    p.add_argument(
        "--grow-bounds",
        type=float,
        nargs=2,
        metavar=("C0", "R2"),
        help="grow where |c0| > C0 and R^2 > R2 (implies --grow; default: the validated bounds)",
    )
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


#: ``--arm-masks`` values.
ARM_MASK_CHOICES = tuple(ARM_MASK_VALUES)


def options_from_args(args: argparse.Namespace) -> SegmentOptions:
    """The :class:`~cablekit.segment.SegmentOptions` of the parsed arguments."""
    names = ("method", "prior", "prior_min", "prior_soft", "flow", "beta", "depth")
    names += ("c0_min", "r2_min", "tau_s", "std_min", "tau_n", "tau_m", "delta_g")
    names += ("gripper_depth", "arm_masks", "arm_margin", "photometric_max", "grow")
    names += ("grow_bounds", "fb_max", "sequential", "online")
    values = {name: getattr(args, name) for name in names}
    values["grow_bounds"] = None if args.grow_bounds is None else tuple(args.grow_bounds)
    for name in ("grow_occluded", "grow_colour"):  # absent unless given
        values[name] = getattr(args, name, VALIDATED)
    return SegmentOptions(crop=not args.no_crop, flow_settings=flow_options(args), **values)


def run(args: argparse.Namespace) -> int:
    """Segment one sequence and write its result folder; returns the exit status."""
    from cablekit.interactive.result_folder import check_result_directory
    from cablekit.segment import segment_folder, write_folder_segmentation

    check_result_directory(args.out)
    bars: list[tqdm] = []  # opened on the first frame, so that an input error prints one line
    try:
        options = options_from_args(args)
        run = segment_folder(
            args.sequence,
            options,
            progress=lambda done, total: advance_bar(
                bars, f"segment {args.sequence.name}", done, total
            ),
            warn=lambda line: print(f"cablekit segment: warning: {line}", file=sys.stderr),
        )
    except CablekitError as exc:
        raise with_option_names(exc, OPTION_NAMES) from None
    finally:
        for bar in bars:
            bar.close()
    write_folder_segmentation(args.out, run)
    print_summary(run, args.out)
    if run.result.online is not None:
        print(online_line(run.result))
    return 0


def print_summary(run, out: Path) -> None:
    """Print what a :class:`~cablekit.segment.FolderSegmentation` written to ``out`` found,
    and its warnings (the prior's fallback, a prior that removed everything) on stderr."""
    from cablekit.interactive import union

    result, masks = run.result, run.masks
    timings = result.timings
    counts = ", ".join(
        f"action {a.action}: {int(m.sum())} px" for a, m in zip(result.actions, masks, strict=True)
    )
    config = result.config
    photometric = "off" if config.photometric_max is None else f"{config.photometric_max:g}"
    print(
        f"segmented {run.sequence.name} ({run.method}, prior {run.prior_source}, {result.flow} "
        f"flow, arm masks {'on' if getattr(config, 'use_arm_masks', False) else 'off'}, "
        f"photometric check {photometric}, {timings.frames} frames, "
        f"{timings.frames_per_second():.1f} frames/s): {counts or 'no actions'}; "
        f"union {int(union(run.votes).sum())} px -> {out}"
    )
    if run.fallback is not None:
        print(
            f"warning: the cable prior kept {run.fallback['prior_kept_share']:.0%} of the "
            f"{run.fallback['mcor_pixels']} px that mcor segmented (the model does not see this "
            "cable), so the result is mcor's; --prior model keeps the prior",
            file=sys.stderr,
        )
    regional = getattr(run, "regional_fallback", None)
    if regional is not None and sum(regional["pixels"]):
        print(
            f"note: the cable prior kept under {regional['kept_below']:.0%} of some regions "
            f"that mcor segmented; their {sum(regional['pixels'])} px are mcor's "
            "(regional fallback)",
            file=sys.stderr,
        )
    warn_prior_removed_everything(result, run.method, masks)


def online_line(result) -> str:
    """The latency after the target image of an online run, and what it was spent on."""
    online, timings = result.online, result.timings
    flowed = max(timings.frames - len(result.actions), 1)  # the references are not flowed
    return (
        f"online: result {timings.latency:.3f} s after the target image "
        f"({online['target_flows']} target->reference flows {online['target_flow_s']:.3f} s, "
        f"mapping {online['mapping_s']:.3f} s), then the prior {online['prior_s']:.3f} s; "
        f"stage 1 {1e3 * timings.flow / flowed:.1f} ms/frame during the motion"
    )


def advance_bar(bars: list[tqdm], desc: str, done: int, total: int) -> None:
    """Move the progress bar (``bars[0]``, opened on the first call) to ``done`` of
    ``total`` frames."""
    if not bars:
        bars.append(tqdm(desc=desc, total=total, unit="frame", file=sys.stderr))
    bars[0].update(done - bars[0].n)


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
