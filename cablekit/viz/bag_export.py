"""cablekit results as an MCAP rosbag2 that ROS 2 tools and Foxglove open.

Topics (one message each, at one stamp)::

    /cablekit/export_info                    std_msgs/String: JSON of what was exported
    /cablekit/segmentation/votes             sensor_msgs/Image mono8, V(p) = number of votes
    /cablekit/segmentation/mask              sensor_msgs/Image mono8, union V >= 1 (0 / 255)
    /cablekit/segmentation/action_AA/mask    sensor_msgs/Image mono8, M_a (0 / 255)
    /cablekit/segmentation/overlay           sensor_msgs/Image rgb8, the image of overlay.png
                                             (without its title and legend; when the result
                                             has one)
    /camera/color/image_raw, camera_info     the target image and camera (with --sequence)
    /cablekit/reconstruction/path            nav_msgs/Path along the 3D spline (x = tangent)
    /cablekit/reconstruction/marker          visualization_msgs/Marker LINE_STRIP of the spline
    /cablekit/reconstruction/grasp           geometry_msgs/PoseStamped, world_T_gripper
    /cablekit/reconstruction/cameras         geometry_msgs/PoseArray of the views

Images use the frame ``camera_color_optical_frame``, 3D results ``frame``
(``base_link`` by default: the reconstruction's world frame).
``/cablekit/export_info`` also marks a file as cablekit's own, so an export
replaces only an earlier export.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from cablekit import __version__
from cablekit.errors import InputError
from cablekit.io.bags import CAMERA_INFO_TYPE, IMAGE_TYPE, INFO_TOPIC, POSE_TYPE
from cablekit.io.bags_write import (
    BagWriter,
    camera_info_message,
    check_bag_target,
    image_message,
    open_bag_writer,
    pose_message,
)

SEG = "/cablekit/segmentation"
REC = "/cablekit/reconstruction"
_NUMERIC = {
    "bool": np.bool_, "int8": np.int8, "uint8": np.uint8, "byte": np.uint8, "char": np.uint8,
    "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32,
    "int64": np.int64, "uint64": np.uint64, "float32": np.float32, "float64": np.float64,
}  # fmt: skip


def default_message(w: BagWriter, name: str) -> Any:
    """A message of type ``name`` with every field zero, empty or default (recursively)."""
    fields = {}
    for fname, (nodetype, spec) in w.store.fielddefs[name][1]:
        kind = int(nodetype)
        if kind == 1:  # base
            base = spec[0]
            fields[fname] = "" if base == "string" else (False if base == "bool" else 0)
        elif kind == 2:  # nested message
            fields[fname] = default_message(w, spec)
        else:  # array (3) or sequence (4)
            (inner_kind, inner), size = spec
            if int(inner_kind) == 1 and inner[0] in _NUMERIC:
                fields[fname] = np.zeros(size if kind == 3 else 0, _NUMERIC[inner[0]])
            elif kind == 3:
                fields[fname] = [default_message(w, inner) for _ in range(size)]
            else:
                fields[fname] = []
    return w.types[name](**fields)


@dataclass(frozen=True)
class ExportSources:
    """What to export: any of a segmentation result, a reconstruction, a sequence (target image)."""

    segmentation: Path | None = None
    reconstruction: Path | None = None
    sequence: Path | None = None

    def to_dict(self) -> dict:
        return {k: None if v is None else str(v) for k, v in self.__dict__.items()}


def _quaternion_along(tangent: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) rotating the x axis onto each unit tangent ``(N, 3)``."""
    x = np.array([1.0, 0.0, 0.0])
    out = []
    for t in tangent:
        rot, _ = Rotation.align_vectors([t], [x])
        out.append(rot.as_quat())
    return np.asarray(out)


def _pose_of(w: BagWriter, position: np.ndarray, quat: np.ndarray) -> Any:
    point = w.types["geometry_msgs/msg/Point"](
        x=float(position[0]), y=float(position[1]), z=float(position[2])
    )
    q = w.types["geometry_msgs/msg/Quaternion"](
        x=float(quat[0]), y=float(quat[1]), z=float(quat[2]), w=float(quat[3])
    )
    return w.types["geometry_msgs/msg/Pose"](position=point, orientation=q)


def spline_path(w: BagWriter, header: Any, points: np.ndarray, tangents: np.ndarray) -> Any:
    """``nav_msgs/Path`` through ``points`` with each pose's x axis along the tangent."""
    quats = _quaternion_along(tangents)
    poses = [
        w.types[POSE_TYPE](header=header, pose=_pose_of(w, p, q))
        for p, q in zip(points, quats, strict=True)
    ]
    return w.types["nav_msgs/msg/Path"](header=header, poses=poses)


def line_strip(w: BagWriter, header: Any, points: np.ndarray, width: float = 0.004) -> Any:
    """``visualization_msgs/Marker`` LINE_STRIP (type 4, action ADD) through ``points``, red."""
    marker = default_message(w, "visualization_msgs/msg/Marker")
    marker.header = header
    marker.ns = "cablekit"
    marker.type = 4
    marker.pose = _pose_of(w, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    marker.scale = w.types["geometry_msgs/msg/Vector3"](x=width, y=0.0, z=0.0)
    marker.color = w.types["std_msgs/msg/ColorRGBA"](r=0.95, g=0.2, b=0.2, a=1.0)
    marker.points = [
        w.types["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2]))
        for p in points
    ]
    return marker


def _mono8(mask: np.ndarray) -> np.ndarray:
    return np.where(mask, 255, 0).astype(np.uint8)


def _export_segmentation(w: BagWriter, t: int, directory: Path, sequence) -> list[str]:
    from cablekit.interactive.display import picture_image
    from cablekit.interactive.result_folder import OVERLAY_FILE, read_action_masks, read_result_json
    from cablekit.io.images import read_image_rgb

    doc = read_result_json(directory)
    masks = read_action_masks(directory)
    h = w.header(t, "camera_color_optical_frame")
    topics = []
    votes = np.zeros(masks[0].shape, np.uint16)
    for a, mask in zip(doc["actions"], masks, strict=True):
        topic = f"{SEG}/action_{int(a['action']):02d}/mask"
        w.add(topic, IMAGE_TYPE)
        w.write(topic, t, image_message(w, h, _mono8(mask), "mono8"))
        topics.append(topic)
        votes += mask
    for topic, image, enc in (
        (f"{SEG}/votes", np.clip(votes, 0, 255).astype(np.uint8), "mono8"),
        (f"{SEG}/mask", _mono8(votes >= 1), "mono8"),
    ):
        w.add(topic, IMAGE_TYPE)
        w.write(topic, t, image_message(w, h, image, enc))
        topics.append(topic)
    if (directory / OVERLAY_FILE).is_file():
        overlay = read_image_rgb(directory / OVERLAY_FILE)
        w.add(f"{SEG}/overlay", IMAGE_TYPE)
        w.write(
            f"{SEG}/overlay",
            t,
            image_message(w, h, picture_image(overlay, masks[0].shape), "rgb8"),
        )
        topics.append(f"{SEG}/overlay")
    if sequence is not None:
        target = sequence.target_frame()
        w.add("/camera/color/image_raw", IMAGE_TYPE)
        w.write("/camera/color/image_raw", t, image_message(w, h, target.rgb, "rgb8"))
        topics.append("/camera/color/image_raw")
        if sequence.metadata.camera_matrix is not None:
            w.add("/camera/color/camera_info", CAMERA_INFO_TYPE)
            size = sequence.metadata.image_size
            w.write(
                "/camera/color/camera_info",
                t,
                camera_info_message(w, h, sequence.metadata.camera_matrix, size),
            )
            topics.append("/camera/color/camera_info")
    return topics


def _export_reconstruction(w: BagWriter, t: int, directory: Path, frame: str) -> list[str]:
    from cablekit.io.multiview import read_multiview
    from cablekit.multiview.reconstruction_folder import read_reconstruction_report, read_spline

    report = read_reconstruction_report(directory)
    spline = read_spline(directory)
    u = np.linspace(0.0, 1.0, 100)
    points, tangents = spline(u), spline.tangent(u)
    h = w.header(t, frame)
    topics = [f"{REC}/path", f"{REC}/marker"]
    w.add(topics[0], "nav_msgs/msg/Path")
    w.write(topics[0], t, spline_path(w, h, points, tangents))
    w.add(topics[1], "visualization_msgs/msg/Marker")
    w.write(topics[1], t, line_strip(w, h, points))
    grasp = report.get("grasp")
    if isinstance(grasp, dict) and "world_T_gripper" in grasp:
        w.add(f"{REC}/grasp", POSE_TYPE)
        w.write(f"{REC}/grasp", t, pose_message(w, h, np.asarray(grasp["world_T_gripper"], float)))
        topics.append(f"{REC}/grasp")
    source = report.get("input")
    if source and (Path(source) / "cameras.json").is_file():
        cameras = read_multiview(Path(source)).cameras
        poses = [
            _pose_of(
                w, c.world_T_camera[:3, 3], Rotation.from_matrix(c.world_T_camera[:3, :3]).as_quat()
            )
            for c in cameras
        ]
        w.add(f"{REC}/cameras", "geometry_msgs/msg/PoseArray")
        w.write(f"{REC}/cameras", t, w.types["geometry_msgs/msg/PoseArray"](header=h, poses=poses))
        topics.append(f"{REC}/cameras")
    return topics


def export_results_bag(
    sources: ExportSources, out: Path, stamp_ns: int, frame: str = "base_link"
) -> list[str]:
    """Write the results named in ``sources`` as one MCAP bag at ``out``; returns its topics.

    ``out`` ending in ``.mcap`` is a single MCAP file; any other name a rosbag2
    folder (``metadata.yaml`` + MCAP). An existing ``out`` is replaced only
    when it is an earlier cablekit export.
    """
    from cablekit.io import read_sequence

    if sources.segmentation is None and sources.reconstruction is None:
        raise InputError("export-bag: nothing to export (a segmentation or reconstruction result)")
    if not frame or frame != frame.strip() or any(c.isspace() for c in frame):
        raise InputError(f"--frame: expected a TF frame name without spaces, got {frame!r}")
    check_bag_target(out)
    sequence = read_sequence(sources.sequence) if sources.sequence is not None else None
    topics = [INFO_TOPIC]
    with open_bag_writer(Path(out), "mcap") as w:
        w.add(INFO_TOPIC, "std_msgs/msg/String")
        info = {"cablekit": __version__, **sources.to_dict(), "frame": frame}
        w.write(INFO_TOPIC, stamp_ns, w.types["std_msgs/msg/String"](data=json.dumps(info)))
        if sources.segmentation is not None:
            topics += _export_segmentation(w, stamp_ns, Path(sources.segmentation), sequence)
        if sources.reconstruction is not None:
            topics += _export_reconstruction(w, stamp_ns, Path(sources.reconstruction), frame)
    return topics


__all__ = ["ExportSources", "export_results_bag"]
