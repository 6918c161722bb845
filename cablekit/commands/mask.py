"""``cablekit mask INPUT --out DIR``: learned cable masks of images (the shipped ONNX model)."""

from __future__ import annotations

import argparse
from pathlib import Path

from tqdm import tqdm

from cablekit.errors import InputError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "mask",
        help="cable masks of images with the shipped learned model (CPU, onnxruntime)",
        description="INPUT is a PNG/JPEG image or a folder of them. Writes DIR/<stem>.png, 8-bit, "
        "255 = cable, 0 = not, at the input's size (for one image, --out FILE.png writes that "
        "file). Files in DIR that cablekit did not write are "
        "never overwritten, and nothing is deleted. Images above 50 megapixels are refused "
        "(about 28 bytes of memory a pixel: 1.4 GB at the limit).",
    )
    p.add_argument("input", type=Path, metavar="INPUT", help="image file or folder of images")
    p.add_argument(
        "--out", type=Path, required=True, help="output folder (or FILE.png for one image)"
    )
    p.add_argument("--threshold", type=float, default=0.5, help="probability threshold (default: 0.5)")
    p.add_argument(
        "--probability", action="store_true", help="also write <stem>_probability.png (0-255)"
    )
    p.add_argument(
        "--overlay", action="store_true", help="also write <stem>_overlay.png to check by eye"
    )
    p.add_argument("--threads", type=int, default=1, help="onnxruntime threads (default 1)")
    p.add_argument("--model", type=Path, default=None, help="another ONNX model (with .sha256)")
    p.add_argument(
        "--working-width",
        type=int,
        default=448,
        help="shrink wider images to this width for the network, so cable widths match "
        "training (default 448; 0 = full resolution)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from cablekit.detect.learned import CableMaskModel, InferenceConfig, mask_overlay
    from cablekit.io import read_image_rgb, write_image_rgb, write_mask
    from cablekit.io.mask_outputs import image_files, mask_targets, write_probability_png

    if not 0.0 < args.threshold < 1.0:
        raise InputError(f"--threshold: expected a value in (0, 1), got {args.threshold}")
    if args.threads < 1:
        raise InputError(f"--threads: expected >= 1, got {args.threads}")
    if args.working_width < 0 or 0 < args.working_width < 32:
        raise InputError(f"--working-width: expected 0 or >= 32, got {args.working_width}")
    files = image_files(args.input)
    working = args.working_width or None
    model = CableMaskModel(args.model, InferenceConfig(threads=args.threads, working_width=working))
    suffixes = [""] + ["_probability"] * args.probability + ["_overlay"] * args.overlay
    outputs = mask_targets(args.out, files, suffixes)
    for path, targets in tqdm(
        list(zip(files, outputs, strict=True)), unit="img", desc="mask", disable=len(files) == 1
    ):
        rgb = read_image_rgb(path)
        prob = model.probability(rgb)
        mask = prob > args.threshold
        write_mask(targets[0], mask)
        if args.probability:
            write_probability_png(targets[1], prob)
        if args.overlay:
            write_image_rgb(targets[-1], mask_overlay(rgb, mask))
    print(f"wrote {len(files)} mask{'s' if len(files) != 1 else ''} to {args.out}")
    return 0
