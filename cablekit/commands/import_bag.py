"""``cablekit import-bag BAG --out SEQUENCE``: a ROS 1 / ROS 2 recording becomes a CMCor sequence.

``cablekit import-bag BAG --list`` prints the bag's topics with their types and
message counts, to pick the topics from. A bag ``export-bag`` wrote needs no
topic options: what it recorded of the sequence is restored.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from tqdm import tqdm

from cablekit.action_detection import ActionDetectionConfig
from cablekit.commands.common import parse_list
from cablekit.errors import InputError
from cablekit.io.bags import DEFAULT_TYPESTORE, TYPESTORES, list_topics

if TYPE_CHECKING:
    from cablekit.io.bags_info import ImportRequest
    from cablekit.io.bags_read import ImportConfig


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "import-bag",
        help="convert a ROS 1 / ROS 2 (sqlite3, MCAP) bag into a CMCor sequence",
        description="Read a recording with the pure-Python rosbags package (no ROS install) and "
        "write a CMCor sequence folder every cablekit command reads. Colour images are the "
        "master stream; depth and arm masks are paired with them within --tolerance, the "
        "gripper position is interpolated at their stamps; frames without partners are dropped "
        "and reported. A bag written by cablekit export-bag names its topics, TF frames, crop "
        "and metadata: they are restored unless an option names another.",
        epilog="Example: cablekit import-bag run.mcap --out seq --color /camera/color/image_raw "
        "--depth /camera/aligned_depth_to_color/image_raw --base-frame base_link --tool-frame "
        "tool0. Run with --list first to see the topics. Of an export-bag bag: "
        "cablekit import-bag B.mcap --out seq.",
    )
    p.add_argument(
        "bag",
        type=Path,
        metavar="BAG",
        help="a .bag file, a rosbag2 folder, or a .mcap / .db3 file",
    )
    p.add_argument(
        "--out", type=Path, metavar="DIR", help="sequence folder to write (replaced if a sequence)"
    )
    p.add_argument("--list", action="store_true", help="print topics, types and counts, then exit")
    add_bag_arguments(p)
    p.set_defaults(func=run)


def add_bag_arguments(p: argparse.ArgumentParser, segment_names: bool = False) -> None:
    """Add how a bag is read: the type store, the topics, the TF frames, timing and actions.

    ``segment_names``: the parser also takes ``segment``'s options (``cablekit replay``),
    whose ``--depth`` and ``--arm-masks`` differ; the depth and arm-mask topics are then
    ``--depth-topic`` and ``--arm-mask-topic``, and ``--threads`` (of the flow) is
    segment's, not the PNG encoders'.
    """
    suffix = "-topic" if segment_names else ""
    top = p.add_argument_group("a bag (as import-bag)") if segment_names else p
    top.add_argument(
        "--typestore",
        choices=TYPESTORES,
        default=DEFAULT_TYPESTORE,
        help="message types for bags without stored definitions (default ros2_humble)",
    )
    top.add_argument(
        "--ignore-export-info",
        action="store_true",
        help="treat a bag of export-bag like any recording: topics, frames and crop only from "
        "the options",
    )
    t = p.add_argument_group("topics (default: what export-bag recorded, else none)")
    t.add_argument(
        "--color", metavar="TOPIC", help="colour sensor_msgs/Image or CompressedImage topic"
    )
    t.add_argument(
        "--camera-info",
        metavar="TOPIC",
        help="sensor_msgs/CameraInfo topic (default: camera_info beside --color, when present)",
    )
    t.add_argument(
        f"--depth{suffix}",
        dest="depth_topic",
        metavar="TOPIC",
        help="depth (aligned to colour): 16UC1 in mm or 32FC1 in m",
    )
    t.add_argument(
        "--depth-unaligned",
        action="store_true",
        help="the depth is not aligned to colour: register it with --depth-info and TF",
    )
    t.add_argument("--depth-info", metavar="TOPIC", help="CameraInfo of the unaligned depth camera")
    t.add_argument(
        f"--arm-mask{suffix}",
        dest="arm_mask_topic",
        metavar="TOPIC",
        help="robot arm mask images (mono8, > 0 = arm)",
    )
    t.add_argument(
        "--actions", metavar="TOPIC", help="std_msgs integer action id topic (else detected)"
    )
    t.add_argument(
        "--gripper-pose", metavar="TOPIC", help="geometry_msgs/PoseStamped of the gripper (else TF)"
    )
    f = p.add_argument_group("frames")
    f.add_argument("--base-frame", metavar="FRAME", help="robot base TF frame (default base_link)")
    f.add_argument("--tool-frame", metavar="FRAME", help="gripper TF frame (default tool0)")
    f.add_argument(
        "--camera-frame",
        metavar="FRAME",
        help="colour optical frame in TF (default: the camera info's frame_id)",
    )
    s = p.add_argument_group("timing and actions")
    s.add_argument(
        "--tolerance",
        type=float,
        default=0.02,
        help="time synchronisation tolerance, seconds (default 0.02)",
    )
    s.add_argument(
        "--target-time",
        type=float,
        metavar="SECONDS",
        help="target image time: seconds after the first colour image, or a Unix time; "
        "it must lie within the recording",
    )
    s.add_argument(
        "--rest-speed",
        type=float,
        default=ActionDetectionConfig.rest_speed,
        help="action detection: gripper speed at rest, m/s (default 0.01)",
    )
    s.add_argument(
        "--crop",
        metavar="X,Y,W,H",
        help="flow crop written to the sequence (crop_origin, crop_size), pixels",
    )
    s.add_argument(
        "--scale-factor", type=float, help="flow scale of the crop (default 1, or the recorded)"
    )
    if not segment_names:
        s.add_argument(
            "--threads", type=int, default=2, help="threads encoding the PNG files (default 2)"
        )
    s.add_argument("--keep-distortion", action="store_true", help="do not undistort images with D")


def _print_topics(bag: Path, typestore: str) -> None:
    from cablekit.io.bags import open_bag
    from cablekit.io.bags_info import read_export_info

    topics = list_topics(bag, typestore)
    width = max((len(t.name) for t in topics), default=5)
    print(f"{'topic':<{width}}  {'type':<34} messages")
    for t in topics:
        print(f"{t.name:<{width}}  {t.msgtype:<34} {t.count}")
    with open_bag(bag, typestore) as reader:
        info = read_export_info(reader, bag)
    if info is not None:
        print(
            f"recorded by cablekit export-bag from sequence {info.sequence} ({info.frames} "
            f"frames): cablekit import-bag {bag} --out DIR restores it"
        )


def _crop(args: argparse.Namespace) -> tuple[int, int, int, int] | None:
    if args.crop is None:
        return None
    values = parse_list(args.crop, "crop")
    if len(values) != 4:
        raise InputError(f"--crop: expected X,Y,W,H, got {args.crop!r}")
    return (values[0], values[1], values[2], values[3])


def _request(args: argparse.Namespace) -> ImportRequest:
    from cablekit.io.bags_info import ImportRequest

    return ImportRequest(
        colour=args.color,
        camera_info=args.camera_info,
        depth=args.depth_topic,
        depth_info=args.depth_info,
        arm_mask=args.arm_mask_topic,
        actions=args.actions,
        gripper_pose=args.gripper_pose,
        base_frame=args.base_frame,
        tool_frame=args.tool_frame,
        camera_frame=args.camera_frame,
        crop=_crop(args),
        scale_factor=args.scale_factor,
        use_export_info=not args.ignore_export_info,
    )


def import_config(args: argparse.Namespace, bag: Path, threads: int) -> ImportConfig:
    """The :class:`~cablekit.io.bags_read.ImportConfig` of :func:`add_bag_arguments`'s options
    for ``bag``, with ``threads`` encoding the PNG files."""
    from cablekit.io.bags_info import resolve_import

    return resolve_import(
        bag,
        _request(args),
        args.typestore,
        tolerance=args.tolerance,
        target_time=args.target_time,
        undistort=not args.keep_distortion,
        detection=ActionDetectionConfig(rest_speed=args.rest_speed),
        threads=threads,
        depth_aligned=not args.depth_unaligned,
    )


def run(args: argparse.Namespace) -> int:
    from cablekit.io.bags_import import import_bag

    if args.list:
        _print_topics(args.bag, args.typestore)
        return 0
    if args.out is None:
        raise InputError("--out: required (use --list to see the topics)")
    config = import_config(args, args.bag, args.threads)
    bars: dict[str, tqdm] = {}

    def progress(stage: str, done: int, total: int) -> None:
        bar = bars.get(stage)
        if bar is None:
            for other in bars.values():
                other.close()
            name = "read bag" if stage == "index" else "write frames"
            unit = "msg" if stage == "index" else "img"
            bar = bars[stage] = tqdm(total=total, desc=name, unit=unit, file=sys.stderr)
        bar.update(done - bar.n)

    try:
        report = import_bag(args.bag, args.out, config, progress)
    finally:
        for bar in bars.values():
            bar.close()
    if config.topics.camera_info is None:
        print("note: no camera info topic; the sequence has no camera_matrix", file=sys.stderr)
    print(f"wrote {args.out}: {report.summary()}")
    if report.undistorted:
        print(f"images undistorted ({report.undistorted})")
    return 0
