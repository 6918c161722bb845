"""``cablekit evaluate DATASET --out DIR``: the evaluation protocol of paper 000, Sec. V.

Parses the options, runs :func:`cablekit.evaluate.run_evaluation` (segment what
is not cached under ``DIR/segmentation/``, search thresholds on validation,
evaluate test, write ``report.md``, CSV, JSON and figures) and prints the
summary. Everything else lives in :mod:`cablekit.evaluate`.
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

from cablekit.commands.common import add_executor_arguments, parse_list, photometric_max_value
from cablekit.commands.fusion_options import (
    add_prior_arguments,
    prior_command_parts,
    prior_option_values,
)
from cablekit.evaluate.metrics import PAPER_BETAS
from cablekit.evaluate.options import (
    ARM_MASK_CHOICES,
    DEPTH_CHOICES,
    FLOW_CHOICES,
    ONLINE_HELP,
    EvaluationOptions,
    protocol_defaults,
)
from cablekit.evaluate.scores import METHODS
from cablekit.interactive.config import PHOTOMETRIC_MAX


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="evaluate MSeg / MCor / ablation on a CMCor-layout dataset",
        description="The MCor paper's evaluation protocol (Sec. V): segment every annotated "
        "sequence that is not cached yet, search the thresholds on the validation split (Table "
        "III), evaluate the test split (Tables IV, V, VI) and write report.md, CSV, JSON and "
        "figures under --out. Flow validity and the prior default to cablekit segment's "
        "validated settings; --paper gives the paper's formulation.",
    )
    dataset_help = "a CMCor dataset: the folder holding motion_correlation_buffers/"
    p.add_argument("dataset_dir", type=Path, metavar="DATASET", help=dataset_help)
    out_help = "output folder, also the segmentation cache (new, empty or an earlier evaluation)"
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help=out_help)
    flow_help = "optical flow (default: dis; oracle = simulator ground truth)"
    p.add_argument("--flow", default="dis", choices=FLOW_CHOICES, help=flow_help)
    add_executor_arguments(p)
    methods_help = f"comma-separated subset of {','.join(METHODS)} (default: all)"
    p.add_argument("--methods", default=",".join(METHODS), metavar="LIST", help=methods_help)
    betas = ",".join(map(str, PAPER_BETAS))
    p.add_argument(
        "--betas", default=betas, metavar="LIST", help=f"F-beta weights (default: {betas})"
    )
    p.add_argument(
        "--depth",
        default="gripper",
        choices=DEPTH_CHOICES,
        help="depth of Eq. 3 (default: gripper)",
    )
    p.add_argument(
        "--arm-masks",
        default=argparse.SUPPRESS,
        choices=ARM_MASK_CHOICES,
        help="exclude arm-covered samples: auto (when a sequence has arm masks and "
        "poor_arm_masks is not set), on, or off (the paper's formulation) (default: auto, as "
        "in cablekit segment; off with --paper)",
    )
    p.add_argument(
        "--photometric-max",
        type=photometric_max_value,
        default=argparse.SUPPRESS,
        metavar="V|off",
        help="exclude moving samples whose flow-matched colour differs by more than V (0-255) "
        f"from the target's (default: {PHOTOMETRIC_MAX:g}, as in cablekit segment; off with "
        "--paper)",
    )
    paper_help = "the paper's protocol: --arm-masks off --photometric-max off --prior none "
    paper_help += "unless given (the published Tables III and IV are computed this way)"
    p.add_argument("--paper", action="store_true", help=paper_help)
    add_prior_arguments(p)
    score_help = "also score the learned mask and Sato / Frangi ridge filters on each target "
    score_help += "image against the simulator's instance masks (mask_scores.csv)"
    p.add_argument("--score-mask", action="store_true", help=score_help)
    table_v_help = "leave out Table V (the cable instance nearest the grasp point, from the "
    table_v_help += "learned and the simulator's cable masks, beside MCor; table_v.csv)"
    p.add_argument("--no-table-v", dest="table_v", action="store_false", help=table_v_help)
    p.add_argument("--online", action="store_true", help=ONLINE_HELP)
    p.add_argument("--panels", type=int, metavar="N", help="Fig. 4-style panels (default: all)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _command_line(args: argparse.Namespace) -> str:
    """The full command line equivalent to the parsed arguments (recorded in the report)."""
    parts = ["cablekit", "evaluate", str(args.dataset_dir), "--out", str(args.out)]
    parts += ["--flow", args.flow, "--jobs", str(args.jobs), "--methods", args.methods]
    parts += ["--betas", args.betas, "--depth", args.depth, "--arm-masks", args.arm_masks]
    if args.ray is not None:
        parts += ["--ray", args.ray] if args.ray else ["--ray"]
    photometric = "off" if args.photometric_max is None else f"{args.photometric_max:g}"
    parts += ["--photometric-max", photometric]
    parts += prior_command_parts(args)
    parts += ["--score-mask"] if args.score_mask else []
    parts += [] if args.table_v else ["--no-table-v"]
    parts += ["--online"] if args.online else []
    if args.panels is not None:
        parts += ["--panels", str(args.panels)]
    return " ".join(shlex.quote(p) for p in parts)


def resolve_defaults(args: argparse.Namespace) -> None:
    """Fill in the options not given (:func:`~cablekit.evaluate.options.protocol_defaults`)."""
    for name, value in protocol_defaults(args.paper).items():
        if not hasattr(args, name):  # not given (photometric "off" is None)
            setattr(args, name, value)


def options_from_args(args: argparse.Namespace) -> EvaluationOptions:
    """The :class:`EvaluationOptions` of the parsed arguments (checked)."""
    resolve_defaults(args)
    return EvaluationOptions(
        flow=args.flow,
        jobs=args.jobs,
        ray=args.ray,
        methods=tuple(parse_list(args.methods, "methods", str)),
        betas=tuple(parse_list(args.betas, "betas", float)),
        depth=args.depth,
        arm_masks=args.arm_masks,
        photometric_max=args.photometric_max,
        score_mask=args.score_mask,
        table_v=args.table_v,
        online=args.online,
        panels=args.panels,
        **prior_option_values(args),
        progress=not args.quiet,
        command=_command_line(args),
    ).check()


def run(args: argparse.Namespace) -> int:
    """Evaluate and print the summary; returns the exit status."""
    from cablekit.evaluate.runner import run_evaluation

    report = run_evaluation(args.dataset_dir, args.out, options_from_args(args))
    print(report.text)
    print(f"\nreport: {report.report_path}")
    return 0
