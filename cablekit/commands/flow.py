"""``cablekit flow SEQUENCE_DIR --out DIR``: colour-coded optical flow of chosen frames.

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
from typing import Any

import numpy as np
from tqdm import tqdm

from cablekit.errors import InputError
from cablekit.flow import DIS_PRESETS, FLOW_METHODS, CroppedFlow, flow_to_rgb, make_flow_estimator
from cablekit.io import read_sequence, write_flo, write_image_rgb

#: Default spacing of the chosen frames when neither --frames nor --every is given.
DEFAULT_EVERY = 10


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``flow`` sub-command."""
    p = subparsers.add_parser(
        "flow",
        help="write colour-coded optical flow images of a sequence",
        description="Compute the optical flow from the target (last) image of a sequence to "
        "chosen images, in the target frame, and write colour-coded PNGs "
        "(flow_DDDDDDDD.png: the frame beside its flow; white = no motion, hue = direction).",
    )
    p.add_argument("sequence", type=Path, metavar="SEQUENCE_DIR", help="a CMCor sequence folder")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--flow", default="dis", choices=FLOW_METHODS, help="flow estimator (default: dis)"
    )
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
    p.add_argument(
        "--no-crop", action="store_true", help="ignore the sequence's crop and scale factor"
    )
    dis = p.add_argument_group("dis options")
    dis.add_argument("--preset", choices=tuple(DIS_PRESETS), help="DIS preset (ultrafast)")
    dis.add_argument(
        "--finest-scale",
        type=_finest_scale,
        metavar="N|preset",
        help="DIS finest pyramid level, or 'preset' for the preset's own (default 0)",
    )
    dis.add_argument("--upscale", type=float, metavar="F", help="resize images by F first (1)")
    dis.add_argument(
        "--patch-stride", type=int, metavar="PX", help="DIS patch stride (preset's: 4)"
    )
    p.add_argument(
        "--threads", type=int, metavar="N", help="OpenCV threads (default: OpenCV's choice)"
    )
    raft = p.add_argument_group("raft options")
    raft.add_argument("--weights", type=Path, metavar="PATH", help="RAFT state-dict file")
    raft.add_argument("--device", help="torch device for RAFT (default: cpu)")
    p.set_defaults(func=run)


def _finest_scale(text: str) -> int | str:
    if text == "preset":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a pyramid level or 'preset', got {text!r}"
        ) from None


def parse_frames(text: str, count: int) -> list[int]:
    """Indices from ``"0,10,20"``, each checked to lie in ``0 .. count - 1``."""
    try:
        indices = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise InputError(f"--frames: expected comma-separated integers, got {text!r}") from None
    if not indices:
        raise InputError(f"--frames: expected at least one index, got {text!r}")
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


def estimator_options(args: argparse.Namespace) -> dict[str, Any]:
    """Keyword options of :func:`make_flow_estimator` from the command line."""
    given = {
        "preset": args.preset,
        "finest_scale": args.finest_scale,
        "upscale": args.upscale,
        "patch_stride": args.patch_stride,
        "weights": args.weights,
        "device": args.device,
    }
    allowed = {
        "dis": ("preset", "finest_scale", "upscale", "patch_stride"),
        "raft": ("weights", "device"),
    }.get(args.flow, ())
    options: dict[str, Any] = {}
    for key, value in given.items():
        if value is None:
            continue
        if key not in allowed:
            raise InputError(f"--{key.replace('_', '-')}: does not apply to --flow {args.flow}")
        options[key] = None if value == "preset" else value
    if args.threads is not None:
        if args.flow in ("raft", "oracle"):
            raise InputError(f"--threads: does not apply to --flow {args.flow}")
        options["threads"] = args.threads
    if args.flow == "oracle":
        options["sequence_dir"] = args.sequence
    return options


def side_by_side(frame: np.ndarray, coding: np.ndarray) -> np.ndarray:
    """The frame and its flow coding next to each other, ``(H, 2W, 3)`` uint8."""
    return np.concatenate([frame, coding], axis=1)


def check_output_dir(path: Path) -> None:
    """Create the output folder, or raise :class:`InputError` when a file is in the way."""
    if path.exists() and not path.is_dir():
        raise InputError(f"--out: {path} exists and is not a folder")
    path.mkdir(parents=True, exist_ok=True)


def run(args: argparse.Namespace) -> int:
    """Compute and write the flow images; returns the exit status."""
    if args.max_magnitude is not None and not args.max_magnitude > 0:
        raise InputError(f"--max-magnitude: expected a positive number, got {args.max_magnitude}")
    sequence = read_sequence(args.sequence)
    indices = chosen_frames(args, len(sequence))
    estimator = make_flow_estimator(args.flow, **estimator_options(args))
    crop = sequence.metadata.crop
    if crop is not None and not args.no_crop and args.flow != "oracle":
        estimator = CroppedFlow(estimator, crop)
    check_output_dir(args.out)
    target = sequence.target_frame().rgb
    height, width = target.shape[:2]
    largest = 0.0
    for i in tqdm(indices, desc=f"flow {sequence.name}", unit="frame", file=sys.stderr):
        frame = sequence[i].rgb
        flow = estimator(target, frame, index=i)
        largest = max(largest, float(np.linalg.norm(flow, axis=2).max()))
        coding = flow_to_rgb(flow, args.max_magnitude)
        picture = coding if args.flow_only else side_by_side(frame, coding)
        write_image_rgb(args.out / f"flow_{i:08d}.png", picture)
        if args.save_flo:
            write_flo(args.out / f"flow_{i:08d}.flo", flow, estimator.valid_mask(height, width))
    print(
        f"wrote {len(indices)} flow images of {sequence.name} to {args.out} "
        f"({args.flow}, largest flow {largest:.1f} px)"
    )
    return 0
