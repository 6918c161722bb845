"""Command-line options of the fused MCor (cable prior; not in paper 000), shared by
``cablekit evaluate`` (and usable by other commands): parse, never compute."""

from __future__ import annotations

import argparse

from cablekit.commands.common import photometric_max_value


def add_prior_arguments(p: argparse.ArgumentParser) -> None:
    """``--prior``, ``--prior-soft``, ``--objective`` and ``--fb-max`` of the evaluation."""
    p.add_argument(
        "--prior",
        default=argparse.SUPPRESS,
        metavar="model|truth|none|PATH",
        help="cable prior of each target image: the learned model, the simulator's cable masks "
        "(truth), PATH = a folder of <sequence>.png|.npy (one probability image per sequence, "
        "as segment's --prior PATH takes one), or none; adds the rows mcor_prior and "
        "mseg_prior beside the paper's methods, which it does not change (default: model; "
        "none with --paper)",
    )
    p.add_argument(
        "--prior-soft",
        action="store_true",
        help="soft gating: multiply |c0| (MSeg: the count) by the probability before its threshold",
    )
    p.add_argument(
        "--grow",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="grow mcor_prior's confident pixels along the prior while the flow stays coherent "
        "with the gripper and into the pixels the arm hid, under a colour check (bounds "
        "searched on validation; default: on with a prior)",
    )
    add_fb_max_argument(p)
    p.add_argument(
        "--objective",
        default="mean",
        choices=("mean", "pooled"),
        help="threshold search objective: mean F-beta over validation sequences (the paper's) "
        "or F-beta of the counts pooled over every validation pixel (default: mean)",
    )


def prior_command_parts(args: argparse.Namespace) -> list[str]:
    """The command-line words of the options of :func:`add_prior_arguments`."""
    parts = ["--prior", args.prior, "--objective", args.objective]
    if args.fb_max is not None:
        parts += ["--fb-max", f"{args.fb_max:g}"]
    parts += ["--grow"] if grows(args) else []
    return parts + (["--prior-soft"] if args.prior_soft else [])


def prior_option_values(args: argparse.Namespace) -> dict:
    """The :class:`~cablekit.evaluate.EvaluationOptions` fields of those options."""
    return {
        "prior": args.prior,
        "prior_soft": args.prior_soft,
        "objective": args.objective,
        "fb_max": args.fb_max,
        "grow": grows(args),
    }


def grows(args: argparse.Namespace) -> bool:
    """``--grow`` as given, else on wherever there is a prior (``--prior`` not none)."""
    return args.grow if args.grow is not None else args.prior != "none"


def add_fb_max_argument(p: argparse.ArgumentParser) -> None:
    """``--fb-max PX|off``: the forward-backward flow check (shared by segment and evaluate)."""
    p.add_argument(
        "--fb-max",
        type=photometric_max_value,
        default=None,
        metavar="PX|off",
        help="forward-backward check: exclude moving samples whose flow back from image k "
        "misses the start by more than PX pixels; computes the flow twice (default: off)",
    )
