"""``cablekit flow SEQUENCE --out DIR``: colour-coded optical flow of chosen frames.

For each chosen image k the flow from the target (last) image to k is
computed in the target frame and written as ``flow_DDDDDDDD.png``: the frame
beside the Middlebury colour coding of its flow (``--flow-only`` writes the
coding alone). When the sequence's ``actions_gripper.json`` gives a crop, the
flow is computed on the crop scaled by ``scale_factor`` and is 0 outside it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cablekit.commands.common import add_flow_arguments, flow_estimator_from_args, parse_list
from cablekit.errors import InputError
from cablekit.flow.visualize import flow_picture
from cablekit.io import (
    check_output_folder,
    output_folder,
    read_sequence,
    write_flo,
    write_image_rgb,
)

#: Default spacing of the chosen frames when neither --frames nor --every is given.
DEFAULT_EVERY = 10


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``flow`` sub-command."""
    p = subparsers.add_parser(
        "flow",
        help="write colour-coded optical flow images of a sequence",
        description="Compute the optical flow from the target (last) image of a sequence to "
        "chosen images, in the target frame, and write colour-coded PNGs "
        "(flow_DDDDDDDD.png: the frame beside its flow; white = no motion, hue = direction, "
        "key in the bottom-right corner; grey checkers = outside the crop, not estimated). "
        "The folder is written under a temporary name and renamed when complete.",
    )
    p.add_argument("sequence", type=Path, metavar="SEQUENCE", help="a CMCor sequence folder")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    add_flow_arguments(p)
    which = p.add_mutually_exclusive_group()
    which.add_argument(
        "--frames", metavar="I,J,...", help="comma-separated image indices (default: --every 10)"
    )
    which.add_argument("--every", type=int, metavar="N", help="every N-th image, from 0")
    p.add_argument(
        "--max-magnitude",
        type=float,
        metavar="PX",
        help="flow magnitude drawn fully saturated, pixels (default: each image's largest)",
    )
    p.add_argument("--flow-only", action="store_true", help="write the flow coding alone")
    p.add_argument("--save-flo", action="store_true", help="also write flow_DDDDDDDD.flo files")
    p.set_defaults(func=run)


def parse_frames(text: str, count: int) -> list[int]:
    """Indices from ``"0,10,20"``, each checked to lie in ``0 .. count - 1``."""
    indices = parse_list(text, "frames")
    bad = [i for i in indices if not 0 <= i < count]
    if bad:
        raise InputError(f"--frames: index {bad[0]} is outside 0..{count - 1}")
    return sorted(set(indices))


def chosen_frames(args: argparse.Namespace, count: int) -> list[int]:
    """Image indices the command processes: ``--frames``, or every ``--every``-th image."""
    if args.frames is not None:
        return parse_frames(args.frames, count)
    every = DEFAULT_EVERY if args.every is None else args.every
    if every < 1:
        raise InputError(f"--every: expected a positive step, got {every}")
    return list(range(0, count, every))


def side_by_side(frame: np.ndarray, coding: np.ndarray) -> np.ndarray:
    """The frame and its flow coding next to each other, ``(H, 2W, 3)`` uint8."""
    return np.concatenate([frame, coding], axis=1)


#: The kind recorded in the ownership file of a flow output folder.
FLOW_KIND = "flow images"


def run(args: argparse.Namespace) -> int:
    """Compute and write the flow images; returns the exit status."""
    if args.max_magnitude is not None and not args.max_magnitude > 0:
        raise InputError(f"--max-magnitude: expected a positive number, got {args.max_magnitude}")
    check_output_folder(args.out, FLOW_KIND)
    sequence = read_sequence(args.sequence)
    indices = chosen_frames(args, len(sequence))
    estimator = flow_estimator_from_args(args, sequence, args.sequence)
    target = sequence.target_frame().rgb
    height, width = target.shape[:2]
    largest = 0.0
    with output_folder(args.out, FLOW_KIND) as tmp:
        for i in tqdm(indices, desc=f"flow {sequence.name}", unit="frame", file=sys.stderr):
            frame = sequence[i].rgb
            flow = estimator(target, frame, index=i)
            valid = estimator.valid_mask(height, width)
            largest = max(largest, float(np.linalg.norm(flow, axis=2).max()))
            coding = flow_picture(flow, valid, args.max_magnitude)
            picture = coding if args.flow_only else side_by_side(frame, coding)
            write_image_rgb(tmp / f"flow_{i:08d}.png", picture)
            if args.save_flo:
                write_flo(tmp / f"flow_{i:08d}.flo", flow, valid)
    print(
        f"wrote {len(indices)} flow images of {sequence.name} to {args.out} "
        f"({args.flow}, largest flow {largest:.1f} px)"
    )
    return 0
