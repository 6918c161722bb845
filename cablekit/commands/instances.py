"""``cablekit instances INPUT --out DIR [--mask MASKS]``: per-cable instances and 2D splines."""

from __future__ import annotations

import argparse
from pathlib import Path

from tqdm import tqdm

from cablekit.errors import InputError

HELP = "per-cable instances and 2D splines of cable masks"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "instances",
        help=HELP,
        description="INPUT is a PNG/JPEG image or a folder of them. Tells the cables of each "
        "image's mask apart where they cross, loop, touch or leave the image, and writes "
        "DIR/<stem>_instances.png (label per pixel, 0 = none; 8-bit, 16-bit above 255 cables), "
        "DIR/<stem>_cables.json (per cable: label, centre line, spline control points, width, "
        "ends, whether each end leaves the image; crossings; rejected pieces) and "
        "DIR/<stem>_overlay.png (each cable its own colour and number, crossings ringed). "
        "Files in DIR that cablekit did not write are never overwritten.",
    )
    p.add_argument("input", type=Path, metavar="INPUT", help="image file or folder of images")
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--mask",
        type=Path,
        default=None,
        metavar="MASKS",
        help="mask file, or folder of masks paired with the images by file stem (any "
        "extension; non-zero = cable) (default: the shipped learned model, as `cablekit mask`)",
    )
    p.add_argument(
        "--threshold",
        type=float,
        default=0.5,
        metavar="P",
        help="probability threshold of the learned mask, without --mask (default: 0.5)",
    )
    p.add_argument(
        "--mask-only",
        action="store_true",
        help="ignore the image's colours: geometry alone pairs the cables at crossings",
    )
    p.add_argument(
        "--threads", type=int, default=1, metavar="N", help="onnxruntime threads (default: 1)"
    )
    p.set_defaults(func=run)


def _mask_source(args: argparse.Namespace, files: list[Path]):
    """``(mask paths, function (index, rgb) -> (H, W) bool mask)``: read, or the learned model."""
    from cablekit.io import read_mask

    if args.mask is not None:
        from cablekit.io.instance_outputs import paired_masks

        paths = paired_masks(files, args.mask)
        return paths, lambda i, rgb: read_mask(paths[i])
    from cablekit.detect.learned import CableMaskModel, InferenceConfig

    model = CableMaskModel(None, InferenceConfig(threads=args.threads))
    return [], lambda i, rgb: model.probability(rgb) > args.threshold


def run(args: argparse.Namespace) -> int:
    from cablekit.detect.cable_instances import instances
    from cablekit.detect.instances_overlay import instances_overlay
    from cablekit.io import read_image_rgb, write_image_rgb
    from cablekit.io.instance_outputs import (
        instance_targets,
        write_instances_json,
        write_label_png,
    )
    from cablekit.io.mask_outputs import image_files

    if not 0.0 < args.threshold < 1.0:
        raise InputError(f"--threshold: expected a value in (0, 1), got {args.threshold}")
    if args.threads < 1:
        raise InputError(f"--threads: expected >= 1, got {args.threads}")
    files = image_files(args.input)
    mask_paths, mask_of = _mask_source(args, files)
    targets = instance_targets(args.out, files, mask_paths)
    jobs = list(zip(files, targets, strict=True))
    total = 0
    progress = tqdm(jobs, unit="img", desc="instances", disable=len(files) == 1)
    for i, (path, (labels_path, json_path, overlay_path)) in enumerate(progress):
        rgb = read_image_rgb(path)
        mask = mask_of(i, rgb)
        if mask.shape != rgb.shape[:2]:
            where = mask_paths[i] if mask_paths else "the learned mask"
            raise InputError(
                f"{where}: mask is {mask.shape[1]}x{mask.shape[0]}, "
                f"but image {path.name} is {rgb.shape[1]}x{rgb.shape[0]}"
            )
        result = instances(mask, None if args.mask_only else rgb)
        mask_name = mask_paths[i].name if mask_paths else "learned"
        write_label_png(labels_path, result.labels)
        write_instances_json(json_path, describe(path.name, mask_name, result))
        write_image_rgb(overlay_path, instances_overlay(rgb, result, path.name))
        total += len(result.cables)
    noun = "image" if len(files) == 1 else "images"
    print(f"wrote instances of {len(files)} {noun} ({total} cables) to {args.out}")
    return 0


def describe(image: str, mask: str, result) -> dict:
    """The content of one image's ``<stem>_cables.json``."""
    h, w = result.labels.shape
    return {
        "image": image,
        "mask": mask,
        "size": [w, h],
        "coordinates": "pixels (x, y) = (column, row)",
        "cables": [c.to_dict() for c in result.cables],
        "crossings": [
            {"position": [round(v, 1) for v in x.position], "labels": list(x.labels)}
            for x in result.crossings
        ],
        "rejected": [r.to_dict() for r in result.rejected],
    }
