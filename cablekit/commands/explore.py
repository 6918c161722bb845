"""``cablekit explore --out DIR``: closed-loop multi-grasp exploration in simulation.

Builds one random task-board scene per explored cable, grasps the initial
segment, runs both actions, segments (``--method``: with ``--flow dis`` the fused
``mcor_prior`` with the model's cable prior by default, with ``--flow oracle``
MCor), proposes the next grasp with
Algorithm 1 over the accumulated votes (``--sampler checked``, the default: each
proposal checked against the target image's cable prior, instances and colour,
and moved onto the explored cable or dropped; ``--sampler paper``: as published),
checks reachability and repeats
(:mod:`cablekit.explore`). ``DIR`` becomes a CMCor dataset (one sequence per
grasp, annotations, ``multigrasp_sequences.json``) with ``exploration/``
records and a ``report/`` (Tables VII, VIII, Fig. 5 and Fig. 6 analogues).
A rerun with the same options resumes: finished cables are kept.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from cablekit.commands.common import add_executor_arguments, executor_from_args
from cablekit.errors import InputError
from cablekit.explore.names import (
    EXPLORATION_KIND,
    EXPLORE_METHODS,
    EXPLORE_PRIORS,
    EXPLORE_SAMPLERS,
)
from cablekit.io.outputs import claim_output_folder


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``explore`` sub-command."""
    p = subparsers.add_parser(
        "explore",
        help="explore simulated cables with multiple automatically proposed grasps",
        description="Closed-loop multi-grasp exploration in simulation (MCor paper, Sec. III-C "
        "and V-B): per cable, grasp the initial segment, run both actions, segment with MCor, "
        "propose the next reachable grasp, repeat. Writes a CMCor dataset with "
        "multigrasp_sequences.json and a report (Tables VII, VIII, Fig. 5, Fig. 6).",
    )
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="DIR",
        help="output dataset folder (new, empty or an earlier exploration)",
    )
    p.add_argument(
        "--cables", type=int, default=16, metavar="N", help="cables to explore (default: 16)"
    )
    p.add_argument(
        "--grasps", type=int, default=5, metavar="N", help="grasps per cable (default: 5)"
    )
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default: 0)")
    p.add_argument(
        "--width", type=int, default=640, metavar="PX", help="image width (default: 640)"
    )
    p.add_argument(
        "--height", type=int, default=360, metavar="PX", help="image height (default: 360)"
    )
    p.add_argument(
        "--flow",
        choices=("dis", "oracle"),
        default="dis",
        help="flow for MCor: OpenCV DIS on the board crop, as every command, or the "
        "simulator's ground truth (oracle) (default: dis)",
    )
    p.add_argument(
        "--method",
        choices=EXPLORE_METHODS,
        help="segmentation of each grasp: mcor (Table III, beta 0.4) or mcor_prior (MCor gated "
        "by the cable prior of the target image and grown along it, thresholds chosen on "
        "validation) (default: mcor_prior with --flow dis, mcor with --flow oracle)",
    )
    p.add_argument(
        "--prior",
        choices=EXPLORE_PRIORS,
        default="model",
        help="cable prior of mcor_prior and of the checked sampler: the shipped learned model "
        "or the simulator's cable masks (truth) (default: model)",
    )
    p.add_argument(
        "--sampler",
        choices=EXPLORE_SAMPLERS,
        default=EXPLORE_SAMPLERS[0],
        help="grasp proposals: Algorithm 1 with each proposal checked against the target "
        "image's cable prior, instances and colour, moved onto the explored cable or dropped "
        "(checked), or Algorithm 1 as published (paper) (default: checked)",
    )
    p.add_argument(
        "--frames-per-period",
        type=int,
        default=20,
        metavar="N",
        help="camera frames per action period; the paper's robot: 60 (default: 20)",
    )
    p.add_argument(
        "--max-proposals",
        type=int,
        default=30,
        metavar="N",
        help="proposals tried per grasp before giving up on a cable (default: 30)",
    )
    p.add_argument("--report-only", action="store_true", help="only (re)write the report of DIR")
    p.add_argument(
        "--no-resume", action="store_true", help="explore every cable again, even finished ones"
    )
    add_executor_arguments(p)
    p.set_defaults(func=run)


def _config(args: argparse.Namespace):
    from cablekit.explore import ExploreConfig
    from cablekit.sim.interaction import InteractionConfig

    if args.width < 64 or args.height < 36:
        raise InputError(
            f"--width/--height: expected at least 64x36, got {args.width}x{args.height}"
        )
    return ExploreConfig(
        cables=args.cables,
        max_grasps=args.grasps,
        seed=args.seed,
        width=args.width,
        height=args.height,
        flow=args.flow,
        method=args.method,
        prior=args.prior,
        proposal_sampler=args.sampler,
        interaction=InteractionConfig(frames_per_period=args.frames_per_period),
        max_proposals=args.max_proposals,
    )


def _print_summary(summary: dict) -> None:
    rows = {(r["grasps"], r["threshold"]): r for r in summary["table_viii"]}
    print(
        f"explored {summary['cables']} cables ({summary['hoses']} hoses, {summary['ropes']} "
        f"ropes), {summary['grasps']} grasps; segmented with {summary['method']}, "
        f"{summary.get('sampler', 'paper')} sampler"
    )
    for key, label in ((("first", 1), "1st grasp @ 1"), (("all", 2), "all grasps @ 2")):
        if key in rows:
            r = rows[key]
            print(
                f"  {label}: R {r['recall']:.3f}  P {r['precision']:.3f}  "
                f"F_0.4 {r['f_beta']:.3f}  IoU {r['iou']:.3f}"
            )
    t = summary["table_vii"]["all"]
    print(
        f"  proposals: {sum(t.values())} (correct & reachable {t['correct_reachable']}, "
        f"correct & unreachable {t['correct_unreachable']}, wrong cable {t['wrong_cable']}, "
        f"background {t['background']})"
    )
    checks = summary.get("proposal_checks") or {}
    if checks:
        print("  checked proposals: " + ", ".join(f"{k} {v}" for k, v in checks.items()))
    s = summary["spline"]
    print(f"  spline endpoints matched: {s['matched']} of {s['checked']} cables with >= 3 grasps")
    print(f"  report: {summary['report_dir']}/multigrasp.md")


def run(args: argparse.Namespace) -> int:
    """Explore, write the dataset and the report; returns the exit status."""
    from cablekit.explore import explore, write_exploration_report
    from cablekit.explore.report import check_report_folder
    from cablekit.explore.runner import is_exploration_output

    report_dir = args.out / "report"
    check_report_folder(report_dir)
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out: {args.out} exists and is not a folder")
    if not args.report_only:
        config = _config(args)
        claim_output_folder(args.out, EXPLORATION_KIND, "--out", is_exploration_output)
        with tqdm(total=config.cables, desc="explore", unit="cable", file=sys.stderr) as bar:

            def progress(done: int, message: str) -> None:
                bar.set_postfix_str(message, refresh=False)
                bar.update(done - bar.n)

            explore(
                args.out,
                config,
                progress,
                resume=not args.no_resume,
                executor=executor_from_args(args),
            )
    summary = write_exploration_report(args.out, report_dir)
    summary["report_dir"] = str(report_dir)
    _print_summary(summary)
    return 0
