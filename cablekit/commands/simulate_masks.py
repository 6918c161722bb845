"""``cablekit simulate masks``: domain-randomised photos of cables with exact masks."""

from __future__ import annotations

import argparse
from pathlib import Path

from tqdm import tqdm


def add_masks_parser(sub: argparse._SubParsersAction) -> None:
    """Add the ``masks`` sub-command to ``cablekit simulate``."""
    m = sub.add_parser(
        "masks",
        help="random photos of cables with exact cable and instance masks (training data)",
        description="Writes DIR/images, DIR/masks (255 = cable), DIR/instances and "
        "DIR/masks.json. Randomised: 1-12 cables (1-8 mm; lying, hanging, bundled), clutter, "
        "textures, lights and shadows, camera, blur, noise, JPEG.",
    )
    m.add_argument("--out", type=Path, required=True, help="dataset folder")
    m.add_argument(
        "--count", type=int, default=1000, metavar="N", help="number of images (default 1000)"
    )
    m.add_argument("--width", type=int, default=512, metavar="PX", help="image width (default 512)")
    m.add_argument(
        "--height", type=int, default=512, metavar="PX", help="image height (default 512)"
    )
    m.add_argument("--seed", type=int, default=0, metavar="S", help="dataset seed (default 0)")
    m.add_argument(
        "--scenes",
        choices=("random", "board", "harness"),
        default="random",
        help="random: domain-randomised scenes (default); board: the interaction simulator's "
        "task-board scenes, cables settled, photo effects on half of them; harness: bundles "
        "of lit wires composed in 2D over a photo or texture, close up and in focus",
    )
    m.add_argument(
        "--backgrounds",
        type=Path,
        default=None,
        metavar="DIR",
        help="a folder of photos with SOURCES.json (tools/fetch_backgrounds.py): random scenes "
        "texture half their surfaces with crops of them (default: procedural textures only)",
    )
    m.add_argument(
        "--depth-of-field",
        type=float,
        default=0.0,
        metavar="P",
        help="share of random scenes focused on their cables, everything else 2-9 px out of "
        "focus (default: 0)",
    )
    m.add_argument(
        "--jobs", type=int, default=1, metavar="N", help="parallel processes (default 1)"
    )
    m.add_argument(
        "--sheet", type=Path, default=None, metavar="FILE", help="also write a contact sheet PNG"
    )
    m.set_defaults(func=run_masks)


def run_masks(args: argparse.Namespace) -> int:
    from cablekit.io import write_image_rgb
    from cablekit.sim.masks import (
        MaskDatasetConfig,
        PhotoConfig,
        contact_sheet,
        read_mask_dataset,
        write_mask_dataset,
    )

    config = MaskDatasetConfig(
        count=args.count,
        width=args.width,
        height=args.height,
        seed=args.seed,
        scenes=args.scenes,
        backgrounds=None if args.backgrounds is None else str(args.backgrounds),
        photo=PhotoConfig(depth_of_field_probability=args.depth_of_field),
    )
    with tqdm(total=config.count, unit="img", desc="simulate masks") as bar:
        write_mask_dataset(args.out, config, args.jobs, progress=lambda n: bar.update(n - bar.n))
    if args.sheet is not None:
        write_image_rgb(args.sheet, contact_sheet(read_mask_dataset(args.out)))
        print(f"wrote {args.sheet}")
    print(f"wrote {config.count} images to {args.out}")
    return 0
