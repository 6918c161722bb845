"""``cablekit export-bag RESULT... --out FILE.mcap``: results (or a sequence) as a ROS 2 bag.

RESULT may be a segmentation result, a reconstruction and a sequence folder, in
any combination: the segmentation (masks, votes, overlay) and the
reconstruction (3D spline as ``nav_msgs/Path`` and a ``Marker`` line strip,
grasp ``PoseStamped``, camera poses) go into one MCAP bag that ROS 2 tools
and Foxglove open; a sequence given with a segmentation adds its target image
and camera info. A sequence alone is recorded as a bag (colour, depth, camera
info, arm masks, TF, actions, the grasped segment, and the metadata and topics
``import-bag`` restores without options).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from cablekit.errors import InputError
from cablekit.io.jsonio import read_json

STORAGE_CHOICES = ("mcap", "sqlite3", "ros1")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "export-bag",
        help="write segmentation / reconstruction results (or a sequence) as a ROS 2 MCAP bag",
        description="Write cablekit results as an MCAP rosbag2 for ROS 2 tools and Foxglove: "
        "masks and votes as sensor_msgs/Image, the 3D spline as nav_msgs/Path and a "
        "visualization_msgs/Marker LINE_STRIP, the grasp as geometry_msgs/PoseStamped. A "
        "sequence folder alone is recorded as a bag instead, which import-bag turns back into "
        "the same sequence without options.",
        epilog="--out FILE.mcap writes one MCAP file; another name writes a rosbag2 folder.",
    )
    p.add_argument(
        "paths",
        type=Path,
        nargs="+",
        metavar="RESULT",
        help="segmentation or reconstruction result folders, or a sequence folder",
    )
    p.add_argument(
        "--out",
        type=Path,
        required=True,
        metavar="FILE",
        help="FILE.mcap (one MCAP file), FILE.bag (ROS 1) or another name (a rosbag2 folder)",
    )
    p.add_argument(
        "--frame",
        default="base_link",
        metavar="FRAME",
        help="frame_id of 3D results (default: base_link)",
    )
    p.add_argument(
        "--stamp",
        type=float,
        help="message time, Unix seconds; of a sequence, its first image (default: the "
        "imported target image's, else now; a sequence starts at 1700000000)",
    )
    p.add_argument(
        "--storage",
        choices=STORAGE_CHOICES,
        default="mcap",
        help="for a sequence alone: mcap (default), sqlite3 or ros1",
    )
    p.set_defaults(func=run)


def _sources(paths: list[Path]) -> dict[str, Path]:
    from cablekit.viz import kind_of

    found: dict[str, Path] = {}
    for path in paths:
        kind = kind_of(path)
        if kind == "exploration":
            raise InputError(f"{path}: an exploration cannot be exported as a bag")
        if kind in found:
            raise InputError(f"{path}: a second {kind} (already {found[kind]})")
        found[kind] = path
    return found


def _stamp_ns(args: argparse.Namespace, sequence: Path | None) -> int:
    from cablekit.io.bags import seconds_to_ns

    if args.stamp is not None:
        return seconds_to_ns(args.stamp, "--stamp")
    from cablekit.io.bags_read import IMPORT_REPORT_FILE

    if sequence is not None and (sequence / IMPORT_REPORT_FILE).is_file():
        stamps = read_json(sequence / IMPORT_REPORT_FILE).get("stamps_ns") or []
        if stamps:
            return int(stamps[-1])
    return time.time_ns()


def run(args: argparse.Namespace) -> int:
    from cablekit.io.bags_write import check_bag_target
    from cablekit.viz.bag_export import ExportSources, export_results_bag

    found = _sources(args.paths)
    if set(found) == {"sequence"}:
        from cablekit.io import read_sequence
        from cablekit.io.bags import seconds_to_ns
        from cablekit.io.bags_write import SequenceBagOptions, write_sequence_bag

        options = SequenceBagOptions(args.storage)
        if args.stamp is not None:
            options = replace(options, start_ns=seconds_to_ns(args.stamp, "--stamp"))
        check_bag_target(args.out)
        sequence = read_sequence(found["sequence"])
        with tqdm(total=len(sequence), desc="export-bag", unit="img", file=sys.stderr) as bar:
            write_sequence_bag(
                sequence,
                args.out,
                options,
                None,
                lambda n: bar.update(n - bar.n),
            )
        print(f"export-bag: recorded {len(sequence)} frames of {found['sequence']} to {args.out}")
        return 0
    if args.storage != "mcap":
        raise InputError("--storage: results are written as MCAP only")
    sources = ExportSources(
        found.get("segmentation"), found.get("reconstruction"), found.get("sequence")
    )
    topics = export_results_bag(sources, args.out, _stamp_ns(args, sources.sequence), args.frame)
    print(f"export-bag: wrote {len(topics)} topics to {args.out}: {', '.join(topics)}")
    return 0
