"""What ``export-bag`` records about a sequence, so that ``import-bag`` restores all of it.

Every bag cablekit writes carries one ``std_msgs/String`` (JSON) on
:data:`~cablekit.io.bags.INFO_TOPIC`. For a recorded sequence
(``"kind": "sequence"``) it names the topic of every stream (colour, camera
info, depth, arm masks, actions, gripper pose, the grasped segment), the TF
frames (base, tool, camera) and holds what no topic carries exactly: the
metadata of ``actions_gripper.json`` (camera matrix, base-to-camera
transform, gripper depth, focal length, flow crop and scale factor,
``poor_arm_masks``) as the sequence had it. :func:`resolve_import` fills in
what the user did not name from it, so that ``import-bag`` of an export needs
no options and gives back the same sequence.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from cablekit import __version__
from cablekit.errors import FormatError, InputError
from cablekit.io.actions_file import (
    _camera_matrix,
    _parse_crop,
    _positive_float,
    _rigid_transform,
    actions_file_dict,
)
from cablekit.io.bags import DEFAULT_TYPESTORE, INFO_TOPIC, bag_errors, open_bag
from cablekit.io.bags_read import BagTopics, ImportConfig, TfFrames
from cablekit.io.jsonio import json_bool
from cablekit.sequence import ImageCrop, Sequence, SequenceMetadata

#: ``"kind"`` of the export info of a recorded sequence.
SEQUENCE_EXPORT = "sequence"
#: Topic of the initially grasped segment (``sensor_msgs/Image`` mono8, one message).
GRASPED_TOPIC = "/cablekit/grasped_cable"
#: Roles of :class:`~cablekit.io.bags_read.BagTopics`, as the export info names them.
TOPIC_ROLES = tuple(f.name for f in fields(BagTopics))
_BUFFERS = ("action_buffer", "ee_point_buffer")


@dataclass(frozen=True)
class ExportInfo:
    """The export info of a sequence recorded by ``export-bag``.

    Parameters
    ----------
    sequence : str
        Name of the exported sequence.
    frames : int
        Number of frames recorded.
    topics : BagTopics
        The topic of each stream.
    tf_frames : TfFrames
        Base, tool and camera frames of the TF messages.
    metadata : SequenceMetadata
        The sequence's metadata as ``actions_gripper.json`` held it.
    grasped_segment : str or None
        Topic of the grasped-segment mask, when the sequence had one.
    """

    sequence: str
    frames: int
    topics: BagTopics
    tf_frames: TfFrames
    metadata: SequenceMetadata
    grasped_segment: str | None = None


def sequence_export_info(
    sequence: Sequence, topics: dict[str, str | None], tf_frames: TfFrames
) -> dict[str, Any]:
    """The JSON object ``write_sequence_bag`` puts on :data:`INFO_TOPIC`.

    Parameters
    ----------
    sequence : Sequence
    topics : dict
        Role (:data:`TOPIC_ROLES` and ``grasped_segment``) -> topic, None when not recorded.
    tf_frames : TfFrames
    """
    meta = actions_file_dict(sequence.metadata, np.zeros(0), np.zeros((0, 3)))
    for key in _BUFFERS:
        meta.pop(key)
    return {
        "cablekit": __version__,
        "kind": SEQUENCE_EXPORT,
        "sequence": sequence.name,
        "frames": len(sequence),
        "image_size": list(sequence.metadata.image_size),
        "topics": topics,
        "tf_frames": asdict(tf_frames),
        "metadata": meta,
    }


def _text(value: Any, where: str, optional: bool = True) -> str | None:
    if value is None and optional:
        return None
    if not isinstance(value, str) or not value:
        raise FormatError(f"{where}: expected a name, got {value!r}")
    return value


def _count(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise FormatError(f"{where}: expected a positive integer, got {value!r}")
    return value


def _object(data: dict, key: str, where: str) -> dict:
    value = data.get(key)
    if not isinstance(value, dict):
        raise FormatError(f"{where}: {key} must be a JSON object, got {value!r}")
    return value


def parse_export_info(text: str, where: str) -> ExportInfo | None:
    """The :class:`ExportInfo` in the JSON ``text``; None when it is not a sequence's.

    Raises
    ------
    FormatError
        When ``text`` is not JSON or a field has the wrong type (naming ``where``).
    """
    try:
        data = json.loads(text)
    except ValueError:
        raise FormatError(f"{where}: not valid JSON") from None
    if not isinstance(data, dict) or data.get("kind") != SEQUENCE_EXPORT:
        return None  # a results bag, or an export of an older cablekit
    topics = _object(data, "topics", where)
    names = {role: _text(topics.get(role), f"{where}: topics.{role}") for role in TOPIC_ROLES}
    if names["colour"] is None:
        raise FormatError(f"{where}: topics.colour is missing")
    frames = _object(data, "tf_frames", where)
    tf = {key: _text(frames.get(key), f"{where}: tf_frames.{key}") for key in ("base", "tool", "camera")}
    size = data.get("image_size")
    if not isinstance(size, list) or len(size) != 2:
        raise FormatError(f"{where}: image_size must be [width, height], got {size!r}")
    meta = _object(data, "metadata", where)
    path = Path(where)
    poor = meta.get("poor_arm_masks")
    metadata = SequenceMetadata(
        image_size=(_count(size[0], f"{where}: image_size"), _count(size[1], f"{where}: image_size")),
        camera_matrix=_camera_matrix(meta, path),
        robot_base_to_camera_transform=_rigid_transform(meta, "robot_base_to_camera_transform", path),
        gripper_depth=_positive_float(meta, "gripper_depth", path),
        focal_length=_positive_float(meta, "focal_length", path),
        crop=_parse_crop(meta, path),
        poor_arm_masks=None if poor is None else json_bool(poor, f"{where}: poor_arm_masks"),
    )
    return ExportInfo(
        sequence=str(_text(data.get("sequence"), f"{where}: sequence", optional=False)),
        frames=_count(data.get("frames"), f"{where}: frames"),
        topics=BagTopics(**names),  # type: ignore[arg-type]
        tf_frames=TfFrames(tf["base"] or "base_link", tf["tool"] or "tool0", tf["camera"]),
        metadata=metadata,
        grasped_segment=_text(topics.get("grasped_segment"), f"{where}: topics.grasped_segment"),
    )


def read_export_info(reader: Any, bag: Path) -> ExportInfo | None:
    """The export info of an open bag; None for a bag ``export-bag`` did not record a sequence in."""
    if INFO_TOPIC not in reader.topics:
        return None
    where = f"{bag}: topic {INFO_TOPIC}"
    try:
        message = next(reader.messages(connections=reader.topics[INFO_TOPIC].connections), None)
        if message is None:
            return None
        conn, _t, raw = message
        text = reader.deserialize(raw, conn.msgtype).data
    except (*bag_errors(), AttributeError):
        raise FormatError(f"{where}: not a std_msgs/String") from None
    return parse_export_info(str(text), where)


@dataclass(frozen=True)
class ImportRequest:
    """What the user named for ``import-bag`` (None: not given).

    What is not given comes from the export info of a bag ``export-bag`` wrote
    (unless ``use_export_info`` is False), else from the defaults: no topic,
    ``base_link`` / ``tool0``, the camera info beside the colour topic, no crop.
    """

    colour: str | None = None
    camera_info: str | None = None
    depth: str | None = None
    depth_info: str | None = None
    arm_mask: str | None = None
    actions: str | None = None
    gripper_pose: str | None = None
    base_frame: str | None = None
    tool_frame: str | None = None
    camera_frame: str | None = None
    crop: tuple[int, int, int, int] | None = None
    scale_factor: float | None = None
    use_export_info: bool = True


def _topics(request: ImportRequest, info: ExportInfo | None, names: set[str], bag: Path) -> BagTopics:
    recorded = asdict(info.topics) if info is not None else {}
    chosen = {role: getattr(request, role) or recorded.get(role) for role in TOPIC_ROLES}
    if chosen["colour"] is None:
        raise InputError(
            f"--color: needed for {bag}, which cablekit export-bag did not record "
            "(see --list for its topics)"
        )
    if chosen["camera_info"] is None and info is None:
        candidate = f"{chosen['colour'].rsplit('/', 1)[0]}/camera_info"
        chosen["camera_info"] = candidate if candidate in names else None
    return BagTopics(**chosen)


def _crop(request: ImportRequest, info: ExportInfo | None) -> ImageCrop | None:
    scale = request.scale_factor
    if request.crop is not None:
        x, y, w, h = request.crop
        return ImageCrop((x, y), (w, h), 1.0 if scale is None else scale)
    recorded = info.metadata.crop if info is not None else None
    if recorded is None:
        if scale is not None:
            raise InputError("--scale-factor: needs --crop (the bag records no flow crop)")
        return None
    return recorded if scale is None else ImageCrop(recorded.origin, recorded.size, scale)


def resolve_import(
    bag: Path, request: ImportRequest, typestore: str = DEFAULT_TYPESTORE, **settings: Any
) -> ImportConfig:
    """The :class:`ImportConfig` of ``request`` for ``bag``, completed from its export info.

    Parameters
    ----------
    bag : Path
    request : ImportRequest
    typestore : str
    **settings
        The other :class:`ImportConfig` fields (tolerance, target_time, ...).

    Raises
    ------
    InputError
        When the colour topic is not named and the bag has no export info.
    FormatError
        For an unreadable bag or export info.
    """
    with open_bag(bag, typestore) as reader:
        names = set(reader.topics)
        info = read_export_info(reader, Path(bag)) if request.use_export_info else None
    recorded = info.tf_frames if info is not None else TfFrames()
    frames = TfFrames(
        request.base_frame or recorded.base,
        request.tool_frame or recorded.tool,
        request.camera_frame or recorded.camera,
    )
    return ImportConfig(
        topics=_topics(request, info, names, Path(bag)),
        frames=frames,
        typestore=typestore,
        crop=_crop(request, info),
        export=info,
        **settings,
    )
