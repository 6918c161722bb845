"""A ROS bag (ROS 1, rosbag2 sqlite3 or MCAP) becomes a CMCor sequence.

Two passes over the bag: the first (here) reads every selected message except
the image pixels (stamps, camera info, TF, poses, actions), and
:mod:`cablekit.io.bags_plan` plans the frames: the colour images are the master stream, depth and arm masks are paired with
them by approximate time synchronisation within a tolerance, the gripper
position is interpolated at their stamps; a colour image without a partner is
dropped and counted by reason in the :class:`ImportReport`, never silently.
The second pass decodes the kept images and writes them in order through
:class:`~cablekit.io.cmcor.SequenceWriter` (a temporary folder renamed into
place). ``import_report.json`` in the sequence records the source, the topics,
the per-frame stamps and the drops.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from cablekit.action_detection import ActionDetectionConfig
from cablekit.camera import invert_transform
from cablekit.errors import FormatError, InputError
from cablekit.io.bags import (
    ACTION_TYPES,
    CAMERA_INFO_TYPE,
    COMPRESSED_TYPE,
    DEFAULT_TYPESTORE,
    IMAGE_TYPE,
    POSE_TYPE,
    bag_errors,
    image_size,
    mask_image,
    message_time_ns,
    msg_field,
)
from cablekit.io.bags_sync import PoseTrack, TfTree
from cablekit.limits import check_threads
from cablekit.sequence import ImageCrop

if TYPE_CHECKING:
    from cablekit.io.bags_info import ExportInfo

IMPORT_REPORT_FILE = "import_report.json"
_DISTORTION_MODELS = ("plumb_bob", "rational_polynomial")


@dataclass(frozen=True)
class BagTopics:
    """Which topics hold what (None = not in the recording).

    Parameters
    ----------
    colour : str
        ``sensor_msgs/Image`` or ``CompressedImage``: the master stream.
    camera_info : str or None
        ``sensor_msgs/CameraInfo`` of the colour camera.
    depth : str or None
        Depth: 16UC1 millimetres or 32FC1 metres; aligned to colour unless
        ``ImportConfig.depth_aligned`` is False.
    depth_info : str or None
        ``CameraInfo`` of an unaligned depth camera (its ``frame_id`` is looked up in TF).
    arm_mask : str or None
        Robot arm masks (mono8, > 0 = arm).
    actions : str or None
        Action id per time (``std_msgs`` integer; -1 = none), else detected.
    gripper_pose : str or None
        ``geometry_msgs/PoseStamped`` of the gripper in the base frame; else TF.
    """

    colour: str
    camera_info: str | None = None
    depth: str | None = None
    depth_info: str | None = None
    arm_mask: str | None = None
    actions: str | None = None
    gripper_pose: str | None = None


@dataclass(frozen=True)
class TfFrames:
    """TF frame names: the robot base, the gripper (tool) and the colour camera's optical frame.

    ``camera = None`` takes the ``frame_id`` of the camera info (or colour images).
    """

    base: str = "base_link"
    tool: str = "tool0"
    camera: str | None = None


@dataclass(frozen=True)
class ImportConfig:
    """Everything :func:`import_bag` needs besides the paths.

    Parameters
    ----------
    topics : BagTopics
    frames : TfFrames
    tolerance : float
        Approximate time synchronisation tolerance, seconds (20 ms: within a
        frame at 30 Hz).
    typestore : str
        ``rosbags`` typestore for bags without stored message definitions.
    target_time : float or None
        Time of the target image, seconds after the first colour image (kept
        or not), or a Unix time (from 1e8 s on); the kept frame nearest to it
        is the target, later frames are dropped. A time before the first or
        after the last colour image is refused. None: the last frame after the
        actions with no arm pixels (the last frame without arm masks, or of
        an export).
    undistort : bool
        Undistort images with the camera info's ``D`` (CMCor sequences have no
        distortion model); False keeps them as recorded.
    detection : ActionDetectionConfig
        Used when ``topics.actions`` is None.
    crop : ImageCrop or None
        The flow crop and scale written to ``actions_gripper.json`` (bags hold none).
    threads : int
        Threads encoding the PNG files.
    depth_aligned : bool
        The depth images are registered to colour (same size and pixels); False:
        they are registered here, with ``topics.depth_info`` and TF.
    export : ExportInfo or None
        What ``export-bag`` recorded of the sequence in this bag
        (:func:`~cablekit.io.bags_info.resolve_import`): its metadata and
        grasped segment are restored and its last image stays the target.
    """

    topics: BagTopics
    frames: TfFrames = field(default_factory=TfFrames)
    tolerance: float = 0.02
    typestore: str = DEFAULT_TYPESTORE
    target_time: float | None = None
    undistort: bool = True
    detection: ActionDetectionConfig = field(default_factory=ActionDetectionConfig)
    crop: ImageCrop | None = None
    threads: int = 2
    depth_aligned: bool = True
    export: ExportInfo | None = None

    def __post_init__(self) -> None:
        check_threads(self.threads)
        if not self.depth_aligned and (self.topics.depth is None or self.topics.depth_info is None):
            raise InputError("--depth-unaligned: needs --depth and --depth-info (its CameraInfo)")
        if not np.isfinite(self.tolerance) or not 0 <= self.tolerance <= 3600:
            raise InputError(f"--tolerance: expected seconds in 0..3600, got {self.tolerance}")
        if self.target_time is not None and not np.isfinite(self.target_time):
            raise InputError(f"--target-time: expected seconds, got {self.target_time}")
        if self.target_time is not None and self.target_time < 0:
            raise InputError(
                f"--target-time {self.target_time:g}: before the first colour image (expected "
                "seconds after it, or a Unix time)"
            )


@dataclass
class ImportReport:
    """What an import kept and dropped (also written as ``import_report.json``)."""

    bag: str
    colour_messages: int
    frames: int
    dropped: dict[str, int]
    actions_source: str
    action_ids: list[int]
    target_index: int
    camera_frame: str | None
    undistorted: str | None
    stamps_ns: list[int]
    export_of: str | None = None

    def summary(self) -> str:
        drops = ", ".join(f"{n} {why}" for why, n in self.dropped.items() if n) or "none"
        restored = (
            ""
            if self.export_of is None
            else f"; restored the topics, crop and metadata export-bag recorded of {self.export_of}"
        )
        return (
            f"{self.frames} of {self.colour_messages} colour images kept (dropped: {drops}); "
            f"actions {self.action_ids} from {self.actions_source}; target image "
            f"{self.target_index}{restored}"
        )


# --- first pass: everything but the pixels --------------------------------------------------


@dataclass
class BagIndex:
    """Stamps and small messages of the first pass."""

    colour_ns: list[int] = field(default_factory=list)
    depth_ns: list[int] = field(default_factory=list)
    mask_ns: list[int] = field(default_factory=list)
    mask_empty: list[bool] = field(default_factory=list)
    sizes: dict[str, tuple[int, int]] = field(default_factory=dict)
    frame_ids: dict[str, str] = field(default_factory=dict)
    camera_info: Any = None
    depth_info: Any = None
    tf: TfTree = field(default_factory=TfTree)
    pose: PoseTrack = field(default_factory=PoseTrack)
    pose_frame: str | None = None
    action_ns: list[int] = field(default_factory=list)
    action_values: list[int] = field(default_factory=list)


def bag_connections(reader: Any, config: ImportConfig) -> dict[str, list]:
    topics = reader.topics
    wanted: dict[str, tuple[str | None, tuple[str, ...]]] = {
        "colour": (config.topics.colour, (IMAGE_TYPE, COMPRESSED_TYPE)),
        "camera_info": (config.topics.camera_info, (CAMERA_INFO_TYPE,)),
        "depth": (config.topics.depth, (IMAGE_TYPE, COMPRESSED_TYPE)),
        "depth_info": (config.topics.depth_info, (CAMERA_INFO_TYPE,)),
        "arm_mask": (config.topics.arm_mask, (IMAGE_TYPE, COMPRESSED_TYPE)),
        "actions": (config.topics.actions, ACTION_TYPES),
        "gripper_pose": (config.topics.gripper_pose, (POSE_TYPE,)),
    }
    out: dict[str, list] = {}
    roles: dict[str, str] = {}
    for role, (topic, types) in wanted.items():
        if topic is None:
            continue
        if topic in roles:
            raise InputError(f"topic {topic}: given for both {roles[topic]} and {role}")
        roles[topic] = role
        if topic not in topics:
            raise FormatError(f"topic {topic} ({role}): not in the bag (see --list)")
        msgtype = topics[topic].msgtype
        if msgtype not in types:
            raise FormatError(f"topic {topic} ({role}): type {msgtype}, expected {' or '.join(types)}")
        if topics[topic].msgcount == 0:
            raise FormatError(f"topic {topic} ({role}): has no messages")
        out[role] = topics[topic].connections
    if config.topics.gripper_pose is None:
        tf = [c for name in ("/tf", "/tf_static") if name in topics for c in topics[name].connections]
        if not tf:
            raise FormatError("topics /tf and /tf_static: not in the bag; give --gripper-pose TOPIC")
        out["tf"] = tf
    elif "/tf_static" in topics:
        out["tf"] = topics["/tf_static"].connections
    return out


def _index_message(index: BagIndex, role: str, conn: Any, t_bag: int, msg: Any) -> None:
    t = message_time_ns(msg, t_bag)
    topic = conn.topic
    if role in ("colour", "depth", "arm_mask"):
        {"colour": index.colour_ns, "depth": index.depth_ns, "arm_mask": index.mask_ns}[role].append(t)
        size = image_size(msg, conn.msgtype, topic)
        if size is not None and index.sizes.setdefault(role, size) != size:
            raise FormatError(f"topic {topic}: image size changes within the bag")
        index.frame_ids.setdefault(role, str(msg.header.frame_id))
        _check_encoding(role, conn.msgtype, msg, topic)
        if role == "arm_mask":
            index.mask_empty.append(not mask_image(msg, conn.msgtype, topic).any())
    elif role == "camera_info":
        if index.camera_info is None:
            index.camera_info = msg
    elif role == "depth_info":
        if index.depth_info is None:
            index.depth_info = msg
    elif role == "tf":
        static = topic == "/tf_static"
        for tr in msg.transforms:
            tt, rr = tr.transform.translation, tr.transform.rotation
            index.tf.add(
                str(tr.header.frame_id),
                str(tr.child_frame_id),
                message_time_ns(tr, t_bag),
                np.array([tt.x, tt.y, tt.z]),
                np.array([rr.x, rr.y, rr.z, rr.w]),
                static,
            )
    elif role == "gripper_pose":
        p, q = msg.pose.position, msg.pose.orientation
        index.pose.add(t, np.array([p.x, p.y, p.z]), np.array([q.x, q.y, q.z, q.w]))
        index.pose_frame = str(msg.header.frame_id)
    elif role == "actions":
        index.action_ns.append(t)
        index.action_values.append(int(msg.data))


_ROLE_ENCODINGS = {
    "colour": ("rgb8", "bgr8", "rgba8", "bgra8", "mono8", "8UC1", "8UC3"),
    "depth": ("16UC1", "mono16", "32FC1"),
    "arm_mask": ("mono8", "8UC1", "rgb8", "bgr8"),
}


def _check_encoding(role: str, msgtype: str, msg: Any, topic: str) -> None:
    """Refuse a raw image encoding that does not fit its role (before any pixel is written)."""
    if msgtype != IMAGE_TYPE:
        return
    if str(msg.encoding) not in _ROLE_ENCODINGS[role]:
        raise FormatError(
            f"topic {topic}: {role.replace('_', ' ')} encoding {msg.encoding!r}, expected one of "
            f"{', '.join(_ROLE_ENCODINGS[role])}"
        )


def read_index(reader: Any, conns: dict[str, list], progress: Callable[[int], None] | None):
    index = BagIndex()
    role_of = {id(c): role for role, cs in conns.items() for c in cs}
    all_conns = [c for cs in conns.values() for c in cs]
    topic = "?"
    try:
        for n, (conn, t_bag, raw) in enumerate(reader.messages(connections=all_conns)):
            topic = conn.topic
            msg = reader.deserialize(raw, conn.msgtype)
            _index_message(index, role_of[id(conn)], conn, t_bag, msg)
            if progress is not None:
                progress(n + 1)
    except bag_errors() as exc:
        raise FormatError(f"topic {topic}: corrupt message or bag ({short_message(exc)})") from None
    except InputError as exc:
        raise FormatError(f"topic {topic}: {exc}") from None
    return index


# --- camera --------------------------------------------------------------------------------


def camera_matrix(info: Any, topic: str) -> tuple[np.ndarray, np.ndarray, str]:
    """``K`` (3x3), ``D`` and the distortion model of a CameraInfo; refuses an uncalibrated one."""
    K = np.asarray(msg_field(info, "k"), dtype=np.float64).reshape(-1)
    if K.size != 9 or K[0] == 0 or not np.all(np.isfinite(K)):
        raise FormatError(f"topic {topic}: camera is uncalibrated (K[0] == 0); calibrate it first")
    D = np.asarray(msg_field(info, "d"), dtype=np.float64).reshape(-1)
    model = str(info.distortion_model) or "plumb_bob"
    if np.any(D != 0) and model not in _DISTORTION_MODELS:
        raise FormatError(
            f"topic {topic}: distortion model {model!r} is not supported "
            f"(expected {' or '.join(_DISTORTION_MODELS)})"
        )
    return K.reshape(3, 3), D, model


def camera_pose_from_tf(
    index: BagIndex, config: ImportConfig, t_ns: int
) -> tuple[np.ndarray | None, str | None]:
    """``robot_base_to_camera_transform`` (camera_T_base) from TF, when the chain exists.

    The base is ``--base-frame``, or the ``frame_id`` of the gripper ``PoseStamped``
    messages when the gripper comes from a pose topic.
    """
    base = config.frames.base
    if config.topics.gripper_pose is not None and index.pose_frame:
        base = index.pose_frame
    frame = config.frames.camera
    if frame is None:
        info_frame = getattr(getattr(index.camera_info, "header", None), "frame_id", "")
        frame = str(info_frame) or index.frame_ids.get("colour") or None
    if frame is None or not index.tf.edges:
        return None, frame
    try:
        base_T_camera = index.tf.lookup(
            base, frame, np.array([t_ns]), int(config.tolerance * 1e9)
        )[0]
    except InputError as exc:
        if config.frames.camera is not None:
            raise FormatError(f"topic /tf: {exc}") from None
        return None, frame
    if not np.all(np.isfinite(base_T_camera)):
        return None, frame
    return invert_transform(base_T_camera), frame


def short_message(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:160]
