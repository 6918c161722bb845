"""``cablekit view PATH [--save FILE.rrd]``: see a sequence or a result in Rerun.

PATH is a CMCor sequence, a segmentation result, an exploration or a
reconstruction folder. Without a display (or with ``--save``) the recording
is written to an ``.rrd`` file (default ``<PATH name>.rrd`` in the current
folder), opened later with ``rerun FILE.rrd``; with a display and no
``--save`` a viewer is spawned.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from cablekit.errors import InputError
from cablekit.io import atomic_path
from cablekit.io.outputs import check_output_location, is_cablekit_recording


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "view",
        help="log a sequence, segmentation, exploration or reconstruction to Rerun",
        description="Log what PATH holds to a Rerun recording: a sequence (images over time, "
        "depth, gripper trajectory, camera, action boundaries), a segmentation result (c0 / R^2 "
        "images, masks, votes, overlay), an exploration (grasps and proposals in 3D) or a "
        "reconstruction (cameras, rays, 3D spline, grasp, reprojection per view).",
        epilog="Needs the viz extra: pip install 'cablekit[viz]'. Open a saved file with "
        "'rerun FILE.rrd'.",
    )
    p.add_argument(
        "path", type=Path, metavar="FOLDER", help="a sequence, segmentation, exploration or "
        "reconstruction folder"
    )
    p.add_argument(
        "--save",
        type=Path,
        metavar="FILE.rrd",
        help="write a recording instead of spawning a viewer (the default without a display: "
        "<PATH name>.rrd)",
    )
    p.add_argument(
        "--sequence", type=Path, help="for a segmentation result: its sequence (target image)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from cablekit.viz import has_display, kind_of, view_path

    kind = kind_of(args.path)
    save = args.save
    if save is None and not has_display():
        save = Path(f"{args.path.resolve().name}.rrd")
    if save is not None and save.suffix != ".rrd":
        raise InputError(f"--save {save}: expected a .rrd file name")
    if save is not None and save.is_dir():
        raise InputError(f"--save {save}: is a folder")
    if save is not None:
        check_output_location(save, "--save")
        if save.exists() and not is_cablekit_recording(save):
            raise InputError(
                f"--save {save}: exists and is not a recording cablekit wrote; refusing to "
                "replace it: remove it or choose another --save"
            )
    total = None
    if kind == "sequence":
        from cablekit.io import read_sequence

        total = len(read_sequence(args.path))
    bar = tqdm(total=total, desc=f"view {args.path.name}", unit="img", file=sys.stderr, disable=total is None)
    try:
        if save is None:
            view_path(args.path, None, args.sequence, lambda n: bar.update(n - bar.n))
            print(f"view: {kind} {args.path} sent to a Rerun viewer")
            return 0
        with atomic_path(save, marked=True) as tmp:
            view_path(args.path, tmp, args.sequence, lambda n: bar.update(n - bar.n))
    finally:
        bar.close()
    print(f"view: wrote {kind} {args.path} to {save} (open it with: rerun {save})")
    return 0
