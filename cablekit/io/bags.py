"""ROS bags (ROS 1 ``.bag``, rosbag2 sqlite3 and MCAP): shared pieces of reading and writing.

Bags are read and written with the pure-Python ``rosbags`` package, no ROS
install needed. This module holds what both directions use: the typestore
named on the command line, opening a bag with one-line errors, the topic
listing, time stamps, and the conversion of ``sensor_msgs`` images to the
arrays of :mod:`cablekit.sequence` (RGB uint8, depth float32 metres, bool masks).
:mod:`cablekit.io.bags_read` turns a bag into a CMCor sequence,
:mod:`cablekit.io.bags_write` writes sequences and results as bags.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from cablekit.errors import FormatError, InputError, MissingDependencyError

#: ``--typestore`` values: the ``rosbags`` stores (ROS 2 Humble is the default).
TYPESTORES = (
    "ros2_humble",
    "ros2_jazzy",
    "ros2_iron",
    "ros2_kilted",
    "ros2_galactic",
    "ros2_foxy",
    "ros1_noetic",
)
DEFAULT_TYPESTORE = "ros2_humble"

IMAGE_TYPE = "sensor_msgs/msg/Image"
COMPRESSED_TYPE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO_TYPE = "sensor_msgs/msg/CameraInfo"
TF_TYPE = "tf2_msgs/msg/TFMessage"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
#: Message types accepted on an actions topic (the value is their ``data`` field).
ACTION_TYPES = tuple(
    f"std_msgs/msg/{t}" for t in ("Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32")
)
#: A ``std_msgs/String`` (JSON) every bag cablekit writes carries: what it holds, and that it is cablekit's.
INFO_TOPIC = "/cablekit/export_info"
_TF_MSG = "geometry_msgs/TransformStamped[] transforms\n"
#: Latest time a message header holds, seconds: ``builtin_interfaces/Time.sec`` is an int32.
MAX_STAMP_S = 2**31 - 1
_STORAGE_SUFFIXES = (".mcap", ".db3")

#: Bytes per channel and channel count of the raw image encodings cablekit reads.
ENCODINGS = {
    "rgb8": (np.uint8, 3),
    "bgr8": (np.uint8, 3),
    "rgba8": (np.uint8, 4),
    "bgra8": (np.uint8, 4),
    "mono8": (np.uint8, 1),
    "8UC1": (np.uint8, 1),
    "8UC3": (np.uint8, 3),
    "mono16": (np.uint16, 1),
    "16UC1": (np.uint16, 1),
    "32FC1": (np.float32, 1),
}


def _rosbags() -> Any:
    try:
        import rosbags.highlevel
    except ImportError:
        raise MissingDependencyError(
            "ROS bags need the rosbags package: pip install 'cablekit[bags]'"
        ) from None

    return rosbags


def get_typestore(name: str) -> Any:
    """The ``rosbags`` typestore called ``name`` (see :data:`TYPESTORES`), with tf2_msgs added.

    Raises
    ------
    InputError
        For an unknown name.
    """
    _rosbags()
    from rosbags.typesys import Stores, get_types_from_msg
    from rosbags.typesys import get_typestore as _get

    if name not in TYPESTORES:
        raise InputError(f"--typestore: expected one of {', '.join(TYPESTORES)}, got {name!r}")
    store = _get(Stores(name))
    if TF_TYPE not in store.fielddefs:
        store.register(get_types_from_msg(_TF_MSG, TF_TYPE))
    return store


def bag_errors() -> tuple[type[BaseException], ...]:
    """The exceptions ``rosbags`` raises for a corrupt or unreadable bag."""
    _rosbags()
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.serde import SerdeError

    return (AnyReaderError, Reader1Error, Reader2Error, SerdeError, KeyError, ValueError, EOFError)


def bag_paths(path: Path) -> list[Path]:
    """The paths ``AnyReader`` opens for ``path``: a ``.bag`` file, a rosbag2 folder or file.

    A folder without ``metadata.yaml`` (a recording cut short) is read through its
    one ``.mcap`` or ``.db3`` file.

    Raises
    ------
    FormatError
        When ``path`` is missing, a file of another kind, or a folder that holds no bag.
    """
    path = Path(path)
    if not path.exists():
        raise FormatError(f"{path}: bag does not exist")
    if path.is_file() and path.suffix not in (".bag", *_STORAGE_SUFFIXES):
        raise FormatError(f"{path}: not a bag (expected a .bag, .mcap or .db3 file or a folder)")
    if not path.is_dir() or (path / "metadata.yaml").is_file():
        return [path]
    entries = sorted(p.name for p in path.iterdir())
    storage = [name for name in entries if Path(name).suffix in _STORAGE_SUFFIXES]
    if len(storage) == 1 and (path / storage[0]).is_file():
        return [path / storage[0]]
    if not entries:
        held = "it is empty"
    elif storage:
        held = f"it holds {len(storage)} storage files ({', '.join(storage[:3])}) to choose from"
    else:
        held = f"it holds {entries[0]}" + (f" and {len(entries) - 1} more" if len(entries) > 1 else "")
    raise FormatError(
        f"{path}: not a bag (a rosbag2 folder holds metadata.yaml and a .mcap or .db3 file; {held})"
    )


def seconds_to_ns(seconds: float, what: str) -> int:
    """Unix seconds as integer nanoseconds of a message stamp.

    Raises
    ------
    InputError
        For NaN, infinities, negative times and times after :data:`MAX_STAMP_S`.
    """
    value = float(seconds)
    if not math.isfinite(value) or not 0 <= value <= MAX_STAMP_S:
        raise InputError(f"{what}: expected Unix seconds in 0..{MAX_STAMP_S}, got {seconds!r}")
    return round(value * 1e9)


@contextlib.contextmanager
def open_bag(path: Path, typestore: str = DEFAULT_TYPESTORE) -> Iterator[Any]:
    """Open a bag with ``rosbags.highlevel.AnyReader``; errors become one-line FormatErrors.

    ``typestore`` deserialises bags that carry no message definitions (older
    rosbag2 sqlite3 bags); definitions stored in the bag take precedence.
    """
    _rosbags()
    from rosbags.highlevel import AnyReader

    store = get_typestore(typestore)
    paths = bag_paths(path)
    try:
        reader = AnyReader(paths, default_typestore=store)
        reader.open()
    except (*bag_errors(), OSError) as exc:
        raise FormatError(f"{path}: cannot open the bag ({_one_line(exc)})") from None
    if TF_TYPE not in reader.typestore.fielddefs:
        from rosbags.typesys import get_types_from_msg

        reader.typestore.register(get_types_from_msg(_TF_MSG, TF_TYPE))
    try:
        yield reader
    finally:
        reader.close()


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text[:200] or type(exc).__name__


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag: name, message type, message count."""

    name: str
    msgtype: str
    count: int


def list_topics(path: Path, typestore: str = DEFAULT_TYPESTORE) -> list[TopicSummary]:
    """The topics of a bag with their types and message counts, sorted by name."""
    with open_bag(path, typestore) as reader:
        return [
            TopicSummary(name, info.msgtype or "(mixed types)", int(info.msgcount))
            for name, info in sorted(reader.topics.items())
        ]


# --- stamps ---------------------------------------------------------------------------------


def stamp_ns(stamp: Any) -> int:
    """A ``builtin_interfaces/Time`` as integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def message_time_ns(msg: Any, bag_time_ns: int) -> int:
    """The header stamp of a message, or the bag's receive time when it has none (or zero)."""
    header = getattr(msg, "header", None)
    if header is not None:
        t = stamp_ns(header.stamp)
        if t > 0:
            return t
    return int(bag_time_ns)


def msg_field(msg: Any, name: str) -> Any:
    """A message field by its ROS 2 name, falling back to the ROS 1 spelling (``k`` / ``K``)."""
    if hasattr(msg, name):
        return getattr(msg, name)
    return getattr(msg, name.upper())


# --- images ---------------------------------------------------------------------------------


def _raw_pixels(msg: Any, topic: str) -> tuple[np.ndarray, str]:
    """The pixels of a ``sensor_msgs/Image`` as ``(H, W[, C])`` of its encoding's dtype."""
    encoding = str(msg.encoding)
    if encoding not in ENCODINGS:
        raise FormatError(
            f"topic {topic}: unsupported image encoding {encoding!r} "
            f"(expected one of {', '.join(ENCODINGS)})"
        )
    dtype, channels = ENCODINGS[encoding]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    itemsize = np.dtype(dtype).itemsize
    data = np.asarray(msg.data, dtype=np.uint8)
    if h <= 0 or w <= 0 or step < w * channels * itemsize or data.size < h * step:
        raise FormatError(
            f"topic {topic}: image data of {data.size} bytes does not fit {w}x{h} {encoding} "
            f"with row step {step}"
        )
    rows = data[: h * step].reshape(h, step)[:, : w * channels * itemsize]
    order = ">" if int(msg.is_bigendian) else "<"
    pixels = np.ascontiguousarray(rows).view(np.dtype(dtype).newbyteorder(order))
    pixels = pixels.astype(dtype, copy=False).reshape(h, w, channels)
    return (pixels[:, :, 0] if channels == 1 else pixels), encoding


def _decode_compressed(msg: Any, topic: str) -> np.ndarray:
    """Pixels of a ``CompressedImage`` (JPEG/PNG, or ``compressedDepth`` PNG) as OpenCV reads them."""
    data = np.asarray(msg.data, dtype=np.uint8)
    if "compresseddepth" in str(msg.format).lower():
        data = data[12:]  # the compressed_depth_image_transport header
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise FormatError(f"topic {topic}: corrupt compressed image (format {msg.format!r})")
    return image


def colour_image(msg: Any, msgtype: str, topic: str) -> np.ndarray:
    """A colour ``Image`` / ``CompressedImage`` as ``(H, W, 3)`` uint8 RGB."""
    if msgtype == COMPRESSED_TYPE:
        image = _decode_compressed(msg, topic)
        if image.dtype != np.uint8:
            raise FormatError(f"topic {topic}: colour image is {image.dtype}, expected 8-bit")
        if image.ndim == 2:
            return cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
        code = cv2.COLOR_BGRA2RGB if image.shape[2] == 4 else cv2.COLOR_BGR2RGB
        return cv2.cvtColor(image, code)
    pixels, encoding = _raw_pixels(msg, topic)
    if pixels.dtype != np.uint8:
        raise FormatError(f"topic {topic}: encoding {encoding!r} is not an 8-bit colour image")
    if pixels.ndim == 2:
        return np.repeat(pixels[:, :, None], 3, axis=2)
    if encoding in ("bgr8", "8UC3"):
        return np.ascontiguousarray(pixels[:, :, ::-1])
    if encoding == "bgra8":
        return np.ascontiguousarray(pixels[:, :, 2::-1])
    return np.ascontiguousarray(pixels[:, :, :3])


def depth_image(msg: Any, msgtype: str, topic: str) -> np.ndarray:
    """A depth ``Image`` (16UC1 millimetres or 32FC1 metres) as ``(H, W)`` float32 metres, 0 missing."""
    if msgtype == COMPRESSED_TYPE:
        pixels = _decode_compressed(msg, topic)
        encoding = "16UC1" if pixels.dtype == np.uint16 else str(pixels.dtype)
    else:
        pixels, encoding = _raw_pixels(msg, topic)
    if pixels.ndim != 2 or encoding not in ("16UC1", "mono16", "32FC1"):
        raise FormatError(
            f"topic {topic}: depth encoding {encoding!r} is neither 16UC1 (mm) nor 32FC1 (m)"
        )
    if pixels.dtype == np.uint16:
        return pixels.astype(np.float32) / np.float32(1000.0)
    depth = pixels.astype(np.float32)
    depth[~np.isfinite(depth) | (depth < 0)] = 0.0
    return depth


def mask_image(msg: Any, msgtype: str, topic: str) -> np.ndarray:
    """A mask ``Image`` / ``CompressedImage`` (any non-zero channel = True) as ``(H, W)`` bool."""
    pixels = (
        _decode_compressed(msg, topic) if msgtype == COMPRESSED_TYPE else _raw_pixels(msg, topic)[0]
    )
    return pixels.max(axis=2) > 0 if pixels.ndim == 3 else pixels > 0


def image_size(msg: Any, msgtype: str, topic: str) -> tuple[int, int] | None:
    """``(width, height)`` of a raw image message without decoding it (None when compressed)."""
    if msgtype == COMPRESSED_TYPE:
        return None
    return int(msg.width), int(msg.height)
