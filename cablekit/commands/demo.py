"""``cablekit demo``: the main jobs on built-in simulated scenes, end to end.

What ``make demo`` runs on a fresh machine (a few minutes on two cores):

1. simulate a small CMCor-layout benchmark (validation and test sequences at a
   reduced resolution and with shorter action periods);
2. evaluate MSeg, MCor and the no-gripper ablation on it: thresholds searched
   on validation, Tables III, IV and VI on test, Fig. 4-style panels; and
   segment its first sequence as a user would (``cablekit segment``, its
   defaults: DIS, arm masks, photometric check), with the vote overlay;
3. explore one cable by closed-loop multi-grasp interaction (Table VII, VIII,
   Fig. 5 and 6 analogues);
4. recover a cable's 3D shape from a simulated wrist camera and run a short
   version of the multi-view study (paper 001, Sec. IV-C/D).

Each step is the same sub-command a user runs; the demo prints each command
before it runs it and where its report is.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from cablekit.errors import CablekitError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "demo",
        help="run the main jobs on simulated scenes (what `make demo` runs)",
        description="Simulate a small benchmark, evaluate MSeg/MCor on it, explore one cable with "
        "several grasps, and reconstruct a cable in 3D from a wrist camera.",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=Path("demo_out"),
        metavar="DIR",
        help="output folder (default: demo_out)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of every simulated scene (default: 0)")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes (default: 2)")
    p.add_argument(
        "--steps",
        default="segmentation,explore,multiview",
        metavar="LIST",
        help="comma-separated subset of segmentation,explore,multiview (default: all)",
    )
    p.set_defaults(func=run)


def demo_commands(out: Path, seed: int, jobs: int) -> dict[str, list[list[str]]]:
    """The sub-command lines of each demo step."""
    data = out / "dataset"
    return {
        "segmentation": [
            ["simulate", "dataset", "--out", str(data), "--validation", "2", "--test", "4",
             "--seed", str(seed), "--width", "640", "--height", "360", "--frames-per-period", "24",
             "--flow-every", "0", "--jobs", str(jobs)],
            ["evaluate", str(data), "--out", str(out / "evaluation"), "--flow", "dis",
             "--jobs", str(jobs)],
            ["segment", str(data / "motion_correlation_buffers" / "sim_c0_000"), "--out",
             str(out / "segment")],
        ],
        "explore": [
            ["explore", "--out", str(out / "explore"), "--cables", "1", "--grasps", "4",
             "--seed", str(seed), "--width", "480", "--height", "270",
             "--frames-per-period", "12"],
        ],
        "multiview": [
            ["reconstruct", "study", "--out", str(out / "multiview"), "--views", "2,5,15",
             "--seed", str(seed)],
            # beside the study, not in it: the next run replaces the study folder whole
            ["reconstruct", str(out / "multiview" / "example_input"), "--out",
             str(out / "reconstruction")],
        ],
    }  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from cablekit.cli import main
    from cablekit.io.outputs import check_output_root

    check_output_root(args.out)
    steps = [s.strip() for s in args.steps.split(",") if s.strip()]
    commands = demo_commands(args.out, args.seed, args.jobs)
    unknown = [s for s in steps if s not in commands]
    if unknown or not steps:
        raise CablekitError(
            f"--steps: expected a subset of {','.join(commands)}, got {args.steps!r}"
        )
    start = time.perf_counter()
    for step in steps:
        for line in commands[step]:
            print(f"\n$ cablekit {shlex.join(line)}", flush=True)
            status = main(line)
            if status != 0:
                print(f"cablekit demo: step {step!r} failed (exit {status})", file=sys.stderr)
                return status
    print(f"\ndemo finished in {time.perf_counter() - start:.0f} s; results under {args.out}/:")
    reports = {
        "segmentation": ("evaluation/report.md", "segment/overlay.png"),
        "explore": ("explore/report/multigrasp.md",),
        "multiview": ("multiview/study.md", "reconstruction/reconstruction.json"),
    }
    for step in steps:
        print(f"  {step:<13} " + ", ".join(str(args.out / r) for r in reports[step]))
    return 0
