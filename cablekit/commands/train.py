"""``cablekit train mask``: train the learned cable mask on simulated data (needs PyTorch)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from tqdm import tqdm

from cablekit.errors import InputError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "train",
        help="train a learned model on simulated data (needs the [train] extra)",
        description="Train cablekit's learned models with PyTorch on the CPU.",
    )
    sub = p.add_subparsers(dest="train_command", metavar="WHAT")
    m = sub.add_parser(
        "mask",
        help="the cable-mask network, from `cablekit simulate masks` folders",
        description="Trains CableNet (BCE + Dice), holds out the last images of each dataset, "
        "and writes MODEL (ONNX), MODEL.sha256 and the training record MODEL.json (with "
        ".onnx replaced by .json) at every evaluation.",
    )
    m.add_argument("--data", type=Path, nargs="+", required=True, help="mask dataset folders")
    m.add_argument("--out", type=Path, required=True, metavar="FILE", help="ONNX model file to write")
    defaults = _train_defaults()
    m.add_argument(
        "--steps",
        type=int,
        default=defaults.steps,
        help=f"optimiser steps (default: {_default_steps('bfloat16')} in bfloat16, "
        f"{_default_steps('float32')} in float32, each under an hour on two cores)",
    )
    m.add_argument(
        "--batch", type=int, default=defaults.batch, help=f"crops per step (default: {defaults.batch})"
    )
    m.add_argument(
        "--crop",
        type=int,
        default=defaults.augment.crop,
        help=f"crop size in px (default: {defaults.augment.crop})",
    )
    m.add_argument(
        "--cable-centred",
        metavar="P",
        type=_share,
        default=defaults.augment.cable_centred_probability,
        help="share of crops centred on a cable pixel, the rest anywhere "
        f"(default: {defaults.augment.cable_centred_probability})",
    )
    m.add_argument(
        "--widths",
        metavar="LIST",
        type=_widths,
        default=defaults.widths,
        help="CableNet channel widths at 1/2 ... 1/32, five integers "
        f"(default: {','.join(map(str, defaults.widths))})",
    )
    m.add_argument(
        "--extra-blocks",
        metavar="LIST",
        type=_extra_blocks,
        default=defaults.extra_blocks,
        help="extra CableNet encoder blocks at 1/4 ... 1/32, four integers "
        f"(default: {','.join(map(str, defaults.extra_blocks))})",
    )
    m.add_argument(
        "--boundary-weight",
        type=float,
        default=defaults.boundary_weight,
        help="extra loss weight of pixels within 1 px of a mask boundary "
        f"(default: {defaults.boundary_weight})",
    )
    m.add_argument("--lr", type=float, default=defaults.learning_rate, help="peak learning rate")
    m.add_argument(
        "--holdout",
        type=float,
        default=defaults.holdout,
        help=f"held-out fraction (default: {defaults.holdout})",
    )
    m.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    m.add_argument(
        "--init",
        type=Path,
        default=None,
        help="start a new schedule from this exported ONNX model (same widths; batch norms "
        "frozen)",
    )
    m.add_argument(
        "--resume",
        type=Path,
        default=None,
        metavar="CKPT",
        help="go on with the run whose checkpoint this is (MODEL.ckpt, written at every "
        "evaluation): its settings, weights, optimiser, schedule and random state; give the "
        "same --data and --out",
    )
    m.add_argument(
        "--minutes",
        type=float,
        default=None,
        metavar="M",
        help="end this run after about M minutes of steps (evaluated, exported, checkpointed); "
        "--resume goes on (default: run to the last step)",
    )
    m.add_argument(
        "--threads", type=int, default=defaults.threads, help=f"torch threads (default: {defaults.threads})"
    )
    m.add_argument(
        "--eval-every", type=int, default=defaults.eval_every, help="steps per evaluation"
    )
    m.add_argument(
        "--precision",
        choices=_precisions(),
        default=defaults.precision,
        help="bfloat16: the forward pass in bfloat16 autocast, channels-last (about 2.3x "
        "faster on CPUs with AMX or AVX-512 BF16, far slower without them); auto: bfloat16 "
        f"only where the CPU has such units (default {defaults.precision})",
    )
    m.set_defaults(func=run_mask)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _integers(text: str, count: int, least: int) -> tuple[int, ...]:
    """``"16,24,40"`` -> ``count`` integers, each at least ``least``."""
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != count or min(values) < least:
        kind = "positive" if least > 0 else "non-negative"
        raise argparse.ArgumentTypeError(f"expected {count} {kind} integers, got {text!r}")
    return values


def _share(text: str) -> float:
    """``--cable-centred 0.25`` -> a share in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a share in [0, 1], got {text!r}")
    return value


def _widths(text: str) -> tuple[int, ...]:
    """``--widths 16,24,40,64,96`` -> five positive channel counts."""
    return _integers(text, 5, 1)


def _extra_blocks(text: str) -> tuple[int, ...]:
    """``--extra-blocks 0,1,2,2`` -> four non-negative block counts."""
    return _integers(text, 4, 0)


def _precisions() -> tuple[str, ...]:
    """``--precision`` choices (:data:`cablekit.train.config.PRECISIONS`; imports no torch)."""
    from cablekit.train.config import PRECISIONS

    return PRECISIONS


def _default_steps(precision: str) -> int:
    """:func:`cablekit.train.config.default_steps` (imports no torch)."""
    from cablekit.train.config import default_steps

    return default_steps(precision)


def _train_defaults():
    """The :class:`TrainConfig` defaults, without importing torch."""
    from cablekit.train.config import TrainConfig

    return TrainConfig()


def run_mask(args: argparse.Namespace) -> int:
    from cablekit.sim.masks import read_mask_dataset
    from cablekit.train import require_torch
    from cablekit.train.export import check_model_target
    from cablekit.train.mask import TrainConfig, train_mask_model

    if args.out.suffix != ".onnx":
        raise InputError(f"--out {args.out}: expected a .onnx file name")
    if args.out.is_dir():
        raise InputError(f"--out {args.out}: is a folder")
    check_model_target(args.out)
    datasets = [read_mask_dataset(d) for d in args.data]
    if args.init is not None and not args.init.is_file():
        raise InputError(f"--init {args.init}: no such model file")
    if args.init is not None and args.resume is not None:
        raise InputError("--init and --resume: give one (a checkpoint holds its own start)")
    if args.resume is not None and not args.resume.is_file():
        raise InputError(f"--resume {args.resume}: no such checkpoint")
    if args.minutes is not None and not args.minutes > 0:
        raise InputError(f"--minutes: expected a positive number, got {args.minutes}")
    base = TrainConfig()
    config = dataclasses.replace(
        base,
        steps=args.steps,
        batch=args.batch,
        learning_rate=args.lr,
        holdout=args.holdout,
        seed=args.seed,
        threads=args.threads,
        eval_every=args.eval_every,
        widths=args.widths,
        extra_blocks=args.extra_blocks,
        boundary_weight=args.boundary_weight,
        precision=args.precision,
        augment=dataclasses.replace(
            base.augment, crop=args.crop, cable_centred_probability=args.cable_centred
        ),
    )
    require_torch()  # after the settings: a wrong value is named first
    total = sum(d.count for d in datasets)
    with tqdm(total=total, unit="img", desc="load") as bar:
        load = bar.update
        bar_train = None

        def report(p) -> None:
            nonlocal bar_train
            if bar_train is None:
                bar.close()
                bar_train = tqdm(total=p.steps, unit="step", desc="train")
            bar_train.update(p.step - bar_train.n)
            bar_train.set_postfix(loss=f"{p.loss:.3f}")
            if p.holdout_iou is not None:
                tqdm.write(
                    f"step {p.step}/{p.steps}: loss {p.loss:.4f}, held-out IoU {p.holdout_iou:.3f}, "
                    f"{p.elapsed_s / 60:.1f} min, ETA {p.eta_s / 60:.1f} min",
                    file=sys.stderr,
                )

        record = train_mask_model(
            datasets,
            args.out,
            config,
            report,
            load,
            init=args.init,
            resume=args.resume,
            minutes=args.minutes,
        )
        if bar_train is not None:
            bar_train.close()
    h = record.get("holdout", {})
    print(
        f"wrote {args.out} ({record['steps_done']} steps, {record['train_seconds'] / 60:.1f} min; "
        f"held-out IoU {h.get('pooled_iou', float('nan')):.3f}, boundary "
        f"{h.get('mean_boundary_distance_px', float('nan')):.2f} px)"
    )
    return 0
