"""Write ROS bags: a CMCor sequence as a recording, and cablekit results for ROS 2 tools.

:func:`write_sequence_bag` records a sequence the way a robot would: colour
(``Image`` rgb8 or PNG ``CompressedImage``), depth (16UC1 mm or 32FC1 m),
``CameraInfo``, arm masks (mono8), the gripper as TF ``base_link -> tool0``
(or a ``PoseStamped`` topic), the camera in ``/tf_static`` and the action id
on ``/cablekit/action`` (``std_msgs/Int32``, published when it changes), as a
ROS 2 sqlite3 or MCAP bag or a ROS 1 bag. Per-frame stamps may be given, to
simulate jitter and lost messages.
"""

from __future__ import annotations

import contextlib
import json
import shutil
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from cablekit.camera import invert_transform
from cablekit.errors import InputError
from cablekit.io.bags import (
    CAMERA_INFO_TYPE,
    COMPRESSED_TYPE,
    IMAGE_TYPE,
    INFO_TOPIC,
    MAX_STAMP_S,
    POSE_TYPE,
    TF_TYPE,
    _rosbags,
    get_typestore,
    open_bag,
)
from cablekit.io.bags_info import GRASPED_TOPIC, sequence_export_info
from cablekit.io.bags_read import TfFrames
from cablekit.io.images import depth_to_millimetres, move_into_place, temporary_folder
from cablekit.io.outputs import check_output_location
from cablekit.sequence import Sequence

STORAGES = ("sqlite3", "mcap", "ros1")


@dataclass(frozen=True)
class SequenceBagOptions:
    """How :func:`write_sequence_bag` records a sequence.

    Parameters
    ----------
    storage : str
        ``sqlite3`` or ``mcap`` (rosbag2 folder) or ``ros1`` (a ``.bag`` file).
    compressed_colour : bool
        PNG ``CompressedImage`` instead of ``Image`` rgb8.
    depth_encoding : str
        ``16UC1`` (millimetres) or ``32FC1`` (metres).
    gripper : str
        ``tf`` (``base_frame -> tool_frame`` on ``/tf``) or ``pose`` (``/gripper/pose``).
    frame_rate : float
        Frames per second of the default stamps.
    start_ns : int
        Stamp of the first frame, nanoseconds.
    distortion : tuple of float
        ``D`` of the camera info (plumb_bob up to 5, rational_polynomial 8); the
        images are taken to be distorted by it.
    """

    storage: str = "mcap"
    compressed_colour: bool = False
    depth_encoding: str = "16UC1"
    gripper: str = "tf"
    frame_rate: float = 30.0
    start_ns: int = 1_700_000_000_000_000_000
    base_frame: str = "base_link"
    tool_frame: str = "tool0"
    camera_frame: str = "camera_color_optical_frame"
    distortion: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.storage not in STORAGES:
            raise InputError(f"storage: expected one of {STORAGES}, got {self.storage!r}")
        if self.depth_encoding not in ("16UC1", "32FC1"):
            raise InputError(
                f"depth_encoding: expected 16UC1 or 32FC1, got {self.depth_encoding!r}"
            )
        if self.gripper not in ("tf", "pose"):
            raise InputError(f"gripper: expected tf or pose, got {self.gripper!r}")
        if not np.isfinite(self.frame_rate) or not 0 < self.frame_rate <= 10_000:
            raise InputError(f"frame_rate: expected 0..10000 frames/s, got {self.frame_rate}")


#: Topic names :func:`write_sequence_bag` uses (and ``import-bag``'s defaults).
TOPICS = {
    "colour": "/camera/color/image_raw",
    "camera_info": "/camera/color/camera_info",
    "depth": "/camera/aligned_depth_to_color/image_raw",
    "arm_mask": "/cablekit/arm_mask",
    "actions": "/cablekit/action",
    "gripper_pose": "/gripper/pose",
}


@dataclass(frozen=True)
class FrameStamps:
    """Per-frame stamps (ns); a negative depth stamp drops that depth message."""

    colour_ns: np.ndarray
    depth_ns: np.ndarray


class BagWriter:
    """One writer over the three storages: ``add(topic, type)``, ``write(topic, t, msg)``."""

    def __init__(self, writer: Any, store: Any, ros1: bool) -> None:
        self.writer, self.store, self.ros1 = writer, store, ros1
        self.connections: dict[str, tuple[Any, str]] = {}
        self.types = store.types

    def add(self, topic: str, msgtype: str) -> None:
        conn = self.writer.add_connection(topic, msgtype, typestore=self.store)
        self.connections[topic] = (conn, msgtype)

    def write(self, topic: str, t_ns: int, msg: Any) -> None:
        conn, msgtype = self.connections[topic]
        data = (
            self.store.serialize_ros1(msg, msgtype)
            if self.ros1
            else self.store.serialize_cdr(msg, msgtype)
        )
        self.writer.write(conn, int(t_ns), data)

    def header(self, t_ns: int, frame_id: str) -> Any:
        stamp = self.types["builtin_interfaces/msg/Time"](
            sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000)
        )
        extra = {"seq": 0} if self.ros1 else {}
        return self.types["std_msgs/msg/Header"](**extra, stamp=stamp, frame_id=frame_id)


def is_cablekit_bag(path: Path) -> bool:
    """Whether ``path`` is a bag cablekit wrote (it has :data:`INFO_TOPIC`)."""
    try:
        with open_bag(path) as reader:
            return INFO_TOPIC in reader.topics
    except Exception:
        return False


def foreign_bag_files(path: Path) -> list[str]:
    """Entries of the rosbag2 folder ``path`` that are not its bag (``metadata.yaml`` and
    the storage files it names), sorted; every entry when the metadata cannot be read."""
    from ruamel.yaml import YAML

    entries = sorted(p.name for p in Path(path).iterdir())
    try:
        info = YAML(typ="safe").load((Path(path) / "metadata.yaml").read_text())
        named = info["rosbag2_bagfile_information"]["relative_file_paths"]
    except Exception:
        return entries
    return [e for e in entries if e != "metadata.yaml" and e not in named]


def check_bag_target(path: Path, option: str = "--out") -> None:
    """Refuse to write a bag at ``path`` unless it is new or an earlier cablekit bag that
    holds nothing else (it is replaced whole)."""
    path = Path(path)
    check_output_location(path, option)
    if path.exists() and not is_cablekit_bag(path):
        raise InputError(f"{path}: exists and is not a cablekit export; refusing to replace it")
    extra = foreign_bag_files(path) if path.is_dir() else []
    if extra:
        raise InputError(
            f"{path}: holds {extra[0]}, which cablekit did not write; refusing to replace it"
        )


@contextlib.contextmanager
def open_bag_writer(path: Path, storage: str) -> Iterator[BagWriter]:
    """A :class:`BagWriter` onto ``path`` (written under a temporary name, renamed when done).

    ``storage`` ``ros1`` writes a ``.bag`` file, ``sqlite3`` a rosbag2 folder,
    ``mcap`` a rosbag2 folder, or a single MCAP file when ``path`` ends in ``.mcap``.
    """
    _rosbags()
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2

    ros1 = storage == "ros1"
    store = get_typestore("ros1_noetic" if ros1 else "ros2_humble")
    path = Path(path)
    check_bag_target(path)
    if ros1 and path.suffix != ".bag":
        raise InputError(f"{path}: --storage ros1 writes a ROS 1 bag file: name it FILE.bag")
    if not ros1 and path.suffix == ".bag":
        raise InputError(
            f"{path}: a .bag name is read as a ROS 1 bag, but this writes a rosbag2 recording "
            f"({storage}): name it FILE.mcap or a folder (a ROS 1 bag of a sequence: --storage ros1)"
        )
    single_mcap = storage == "mcap" and path.suffix == ".mcap"
    stage = temporary_folder(path)
    try:
        target = stage / (path.stem if single_mcap else path.name)
        if ros1:
            raw = Writer1(target)
        else:
            plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
            raw = Writer2(target, version=9, storage_plugin=plugin)
        raw.open()
        try:
            yield BagWriter(raw, store, ros1)
        finally:
            raw.close()
        check_bag_target(path)  # still new or our own after the write: only then replaced
        move_into_place(target / f"{target.name}.mcap" if single_mcap else target, path)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


# --- messages -------------------------------------------------------------------------------


def image_message(w: BagWriter, header: Any, pixels: np.ndarray, encoding: str) -> Any:
    """A ``sensor_msgs/Image`` of contiguous ``(H, W[, C])`` pixels."""
    pixels = np.ascontiguousarray(pixels)
    h, width = pixels.shape[:2]
    data = pixels.view(np.uint8).reshape(-1)
    return w.types[IMAGE_TYPE](
        header=header, height=h, width=width, encoding=encoding, is_bigendian=0,
        step=data.size // h, data=data,
    )  # fmt: skip


def png_message(w: BagWriter, header: Any, bgr: np.ndarray) -> Any:
    """A PNG ``sensor_msgs/CompressedImage``."""
    ok, buf = cv2.imencode(".png", bgr)
    if not ok:
        raise InputError(f"cannot PNG-encode an image of shape {bgr.shape}")
    return w.types[COMPRESSED_TYPE](
        header=header, format="rgb8; png compressed bgr8", data=buf.reshape(-1)
    )


def camera_info_message(
    w: BagWriter, header: Any, K: np.ndarray, size: tuple[int, int], D: tuple[float, ...] = ()
) -> Any:
    """A ``CameraInfo`` with ``K`` and ``D`` (plumb_bob, or rational_polynomial for 8), ``P = [K | 0]``."""
    names = ("D", "K", "R", "P") if w.ros1 else ("d", "k", "r", "p")
    dist = np.zeros(5) if len(D) == 0 else np.asarray(D, dtype=np.float64)
    P = np.hstack([K, np.zeros((3, 1))])
    roi = w.types["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    values = dict(
        zip(names, (dist, K.reshape(-1), np.eye(3).reshape(-1), P.reshape(-1)), strict=True)
    )
    model = "rational_polynomial" if dist.size == 8 else "plumb_bob"
    return w.types[CAMERA_INFO_TYPE](
        header=header, height=size[1], width=size[0], distortion_model=model,
        **values, binning_x=0, binning_y=0, roi=roi,
    )  # fmt: skip


def _geometry(w: BagWriter, T: np.ndarray) -> tuple[Any, Any]:
    q = Rotation.from_matrix(T[:3, :3]).as_quat()
    t = T[:3, 3]
    return (
        w.types["geometry_msgs/msg/Vector3"](x=float(t[0]), y=float(t[1]), z=float(t[2])),
        w.types["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
    )


def transform_message(w: BagWriter, header: Any, child: str, T: np.ndarray) -> Any:
    """A ``TFMessage`` holding one ``parent_T_child`` transform."""
    translation, rotation = _geometry(w, T)
    tr = w.types["geometry_msgs/msg/TransformStamped"](
        header=header, child_frame_id=child,
        transform=w.types["geometry_msgs/msg/Transform"](translation=translation, rotation=rotation),
    )  # fmt: skip
    return w.types[TF_TYPE](transforms=[tr])


def pose_message(w: BagWriter, header: Any, T: np.ndarray) -> Any:
    """A ``geometry_msgs/PoseStamped`` of a 4x4 pose."""
    translation, rotation = _geometry(w, T)
    point = w.types["geometry_msgs/msg/Point"](x=translation.x, y=translation.y, z=translation.z)
    pose = w.types["geometry_msgs/msg/Pose"](position=point, orientation=rotation)
    return w.types[POSE_TYPE](header=header, pose=pose)


# --- a sequence as a recording --------------------------------------------------------------


def default_stamps(n: int, options: SequenceBagOptions) -> FrameStamps:
    """Evenly spaced stamps at ``options.frame_rate``, depth at the colour stamps."""
    t = options.start_ns + np.round(np.arange(n) * 1e9 / options.frame_rate).astype(np.int64)
    return FrameStamps(t, t.copy())


def _add_topics(w: BagWriter, sequence: Sequence, options: SequenceBagOptions) -> dict[str, str | None]:
    """Add the topics of a sequence; returns role -> topic (None: not recorded)."""
    first = sequence[0]
    meta = sequence.metadata
    roles = {
        "colour": COMPRESSED_TYPE if options.compressed_colour else IMAGE_TYPE,
        "camera_info": CAMERA_INFO_TYPE if meta.camera_matrix is not None else None,
        "depth": IMAGE_TYPE if first.depth is not None else None,
        "arm_mask": IMAGE_TYPE if first.arm_mask is not None else None,
        "actions": "std_msgs/msg/Int32",
        "gripper_pose": POSE_TYPE if options.gripper == "pose" else None,
    }
    topics: dict[str, str | None] = {}
    for role, msgtype in roles.items():
        topics[role] = TOPICS[role] if msgtype is not None else None
        if msgtype is not None:
            w.add(TOPICS[role], msgtype)
    topics["depth_info"] = None
    topics["grasped_segment"] = GRASPED_TOPIC if sequence.grasped_segment is not None else None
    if sequence.grasped_segment is not None:
        w.add(GRASPED_TOPIC, IMAGE_TYPE)
    w.add(INFO_TOPIC, "std_msgs/msg/String")
    w.add("/tf", TF_TYPE)
    w.add("/tf_static", TF_TYPE)
    return topics


def _write_frame(w: BagWriter, frame, t: int, t_depth: int, options: SequenceBagOptions, K) -> None:
    cam = options.camera_frame
    h = w.header(t, cam)
    if options.compressed_colour:
        w.write(TOPICS["colour"], t, png_message(w, h, cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR)))
    else:
        w.write(TOPICS["colour"], t, image_message(w, h, frame.rgb, "rgb8"))
    if K is not None:
        size = (frame.rgb.shape[1], frame.rgb.shape[0])
        w.write(TOPICS["camera_info"], t, camera_info_message(w, h, K, size, options.distortion))
    if frame.depth is not None and t_depth >= 0:
        hd = w.header(t_depth, cam)
        if options.depth_encoding == "16UC1":
            msg = image_message(w, hd, depth_to_millimetres(frame.depth), "16UC1")
        else:
            msg = image_message(w, hd, np.asarray(frame.depth, np.float32), "32FC1")
        w.write(TOPICS["depth"], t_depth, msg)
    if frame.arm_mask is not None:
        mask = np.where(frame.arm_mask, 255, 0).astype(np.uint8)
        w.write(TOPICS["arm_mask"], t, image_message(w, h, mask, "mono8"))
    T = np.eye(4)
    T[:3, 3] = frame.gripper_position
    hb = w.header(t, options.base_frame)
    if options.gripper == "pose":
        w.write(TOPICS["gripper_pose"], t, pose_message(w, hb, T))
    else:
        w.write("/tf", t, transform_message(w, hb, options.tool_frame, T))


def check_stamps(stamps: FrameStamps) -> None:
    """Raise :class:`InputError` unless every stamp fits a message header (0..MAX_STAMP_S s)."""
    colour = np.asarray(stamps.colour_ns, dtype=np.int64)
    depth = np.asarray(stamps.depth_ns, dtype=np.int64)
    every = np.concatenate([colour, depth[depth >= 0]])
    if colour.size and (colour.min() < 0 or every.max() > MAX_STAMP_S * 1_000_000_000):
        raise InputError(
            f"stamps: {every.min() / 1e9:.3f}..{every.max() / 1e9:.3f} s, expected Unix seconds "
            f"in 0..{MAX_STAMP_S} (the last frame too)"
        )


def write_sequence_bag(
    sequence: Sequence,
    path: Path,
    options: SequenceBagOptions | None = None,
    stamps: FrameStamps | None = None,
    progress: Callable[[int], None] | None = None,
) -> Path:
    """Record ``sequence`` as a bag at ``path`` (a rosbag2 folder, or a ``.bag`` for ROS 1).

    Parameters
    ----------
    sequence : Sequence
    path : Path
    options : SequenceBagOptions
    stamps : FrameStamps or None
        Per-frame stamps; default :func:`default_stamps`. Bag receive times equal the stamps.
    progress : callable or None
        Called with the number of frames written.

    Returns
    -------
    Path of the bag.
    """
    options = options or SequenceBagOptions()
    n = len(sequence)
    stamps = stamps or default_stamps(n, options)
    if len(stamps.colour_ns) != n or len(stamps.depth_ns) != n:
        raise InputError(f"stamps: expected {n} colour and depth stamps")
    check_stamps(stamps)
    K = sequence.metadata.camera_matrix
    with open_bag_writer(Path(path), options.storage) as w:
        topics = _add_topics(w, sequence, options)
        t0 = int(stamps.colour_ns[0])
        frames = TfFrames(options.base_frame, options.tool_frame, options.camera_frame)
        info = json.dumps(sequence_export_info(sequence, topics, frames))
        w.write(INFO_TOPIC, t0, w.types["std_msgs/msg/String"](data=info))
        if sequence.grasped_segment is not None:
            mask = np.where(sequence.grasped_segment, 255, 0).astype(np.uint8)
            header = w.header(t0, options.camera_frame)
            w.write(GRASPED_TOPIC, t0, image_message(w, header, mask, "mono8"))
        if sequence.metadata.robot_base_to_camera_transform is not None:
            base_T_cam = invert_transform(sequence.metadata.robot_base_to_camera_transform)
            hb = w.header(t0, options.base_frame)
            w.write("/tf_static", t0, transform_message(w, hb, options.camera_frame, base_T_cam))
        previous = None
        for i, frame in enumerate(sequence):
            t = int(stamps.colour_ns[i])
            if frame.action != previous:
                w.write(TOPICS["actions"], t, w.types["std_msgs/msg/Int32"](data=int(frame.action)))
                previous = frame.action
            _write_frame(w, frame, t, int(stamps.depth_ns[i]), options, K)
            if progress is not None:
                progress(i + 1)
    return Path(path)
