"""Import a bag: the second pass (pixels), undistortion, the atomic sequence folder.

:func:`import_bag` plans the frames with :mod:`cablekit.io.bags_read` (first
pass: stamps, synchronisation, gripper, actions, target image), then decodes the
kept images and writes them in order through
:class:`~cablekit.io.cmcor.SequenceWriter`, with ``import_report.json``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from cablekit.depth_registration import DepthRegistration, register_depth
from cablekit.errors import FormatError, InputError
from cablekit.io.bags import bag_errors, colour_image, depth_image, mask_image, open_bag
from cablekit.io.bags_plan import FramePlan, plan_frames
from cablekit.io.bags_read import (
    IMPORT_REPORT_FILE,
    BagIndex,
    ImportConfig,
    ImportReport,
    bag_connections,
    camera_matrix,
    camera_pose_from_tf,
    read_index,
    short_message,
)
from cablekit.io.cmcor import ACTIONS_FILE, GRASPED_SEGMENT_FILE, actions_file_dict
from cablekit.io.images import (
    check_output_folder,
    output_folder,
    write_depth,
    write_image_rgb,
    write_mask,
)
from cablekit.io.jsonio import write_json
from cablekit.sequence import Frame, SequenceMetadata

# --- second pass: pixels --------------------------------------------------------------------


class _Undistorter:
    """Remaps images with ``cv2.initUndistortRectifyMap`` (same K), or passes them through.

    ``registration`` (unaligned depth) replaces the remap of depth images.
    """

    def __init__(self, K: np.ndarray | None, D: np.ndarray | None, size: tuple[int, int]) -> None:
        self.maps = None
        self.size = size
        self.registration: DepthRegistration | None = None
        if K is not None and D is not None and np.any(D != 0):
            self.maps = cv2.initUndistortRectifyMap(K, D, None, K, size, cv2.CV_32FC1)

    def depth(self, depth: np.ndarray) -> np.ndarray:
        """Depth in the colour image's geometry (registered, or remapped nearest-neighbour)."""
        if self.registration is not None:
            return register_depth(depth, self.registration)
        return self(depth, nearest=True)

    def __call__(self, image: np.ndarray, nearest: bool = False) -> np.ndarray:
        if self.maps is None:
            return image
        interp = cv2.INTER_NEAREST if nearest else cv2.INTER_LINEAR
        src = image.astype(np.uint8) if image.dtype == bool else image
        out = cv2.remap(src, self.maps[0], self.maps[1], interp, borderMode=cv2.BORDER_CONSTANT)
        return out > 0 if image.dtype == bool else out


def _check_size(topic: str, image: np.ndarray, size: tuple[int, int], what: str) -> None:
    if image.shape[:2] != (size[1], size[0]):
        raise FormatError(
            f"topic {topic}: {what} is {image.shape[1]}x{image.shape[0]}, expected "
            f"{size[0]}x{size[1]} (depth and masks must be aligned to the colour images)"
        )


class ParallelFrameWriter:
    """Writes frames of a CMCor sequence into a (temporary) folder with a pool of threads.

    PNG encoding dominates an import and OpenCV releases the GIL while
    encoding, so frames are written concurrently (at most ``2 * threads``
    waiting, bounding memory); :meth:`finish` waits for them and writes
    ``actions_gripper.json`` last, with the same helpers as
    :class:`~cablekit.io.cmcor.SequenceWriter`.
    """

    def __init__(self, directory: Path, metadata: SequenceMetadata, threads: int) -> None:
        self.directory = Path(directory)
        self.metadata = metadata
        self._pool = ThreadPoolExecutor(max_workers=max(1, threads))
        self._pending: deque[Future] = deque()
        self._backlog = 2 * max(1, threads)
        self._actions: list[int] = []
        self._positions: list[np.ndarray] = []

    def _write(self, frame: Frame) -> None:
        d, i = self.directory, frame.index
        write_image_rgb(d / f"rgb_{i:08d}.png", frame.rgb)
        if frame.depth is not None:
            write_depth(d / f"depth_{i:08d}.png", frame.depth)
        if frame.arm_mask is not None:
            write_mask(d / f"arm_{i:08d}.png", frame.arm_mask)

    def add(self, frame: Frame) -> None:
        """Queue frame ``len(frames so far)``; errors of earlier frames surface here."""
        if frame.index != len(self._actions):
            raise InputError(f"frame index {frame.index}: expected {len(self._actions)}")
        self._actions.append(int(frame.action))
        self._positions.append(np.asarray(frame.gripper_position, np.float64).reshape(3))
        self._pending.append(self._pool.submit(self._write, frame))
        while len(self._pending) > self._backlog:
            self._pending.popleft().result()

    def finish(self) -> None:
        """Wait for every frame, then write ``actions_gripper.json``."""
        while self._pending:
            self._pending.popleft().result()
        data = actions_file_dict(self.metadata, np.array(self._actions), np.array(self._positions))
        write_json(self.directory / ACTIONS_FILE, data, indent=None)

    def close(self) -> None:
        """Stop the threads (queued frames are dropped after an error)."""
        self._pool.shutdown(wait=True, cancel_futures=True)


def _write_frames(reader, conns, plan: FramePlan, writer: ParallelFrameWriter, undistort, progress):
    pending: dict[int, dict[str, Any]] = {}
    need = {"rgb"} | ({"depth"} if plan.depth_of else set()) | ({"arm"} if plan.mask_of else set())
    ordinals = {"colour": 0, "depth": 0, "arm_mask": 0}
    role_of = {id(c): role for role in ordinals if role in conns for c in conns[role]}
    size = writer.metadata.image_size
    next_frame = 0
    for conn, _t, raw in reader.messages(connections=[c for r in ordinals for c in conns.get(r, [])]):
        role = role_of[id(conn)]
        n = ordinals[role]
        ordinals[role] += 1
        frame = {"colour": int(plan.keep[n]) if n < len(plan.keep) else -1,
                 "depth": plan.depth_of.get(n, -1), "arm_mask": plan.mask_of.get(n, -1)}[role]  # fmt: skip
        if frame < 0:
            continue
        msg = reader.deserialize(raw, conn.msgtype)
        parts = pending.setdefault(frame, {})
        if role == "colour":
            parts["rgb"] = undistort(colour_image(msg, conn.msgtype, conn.topic))
            _check_size(conn.topic, parts["rgb"], size, "colour image")
        elif role == "depth":
            depth = depth_image(msg, conn.msgtype, conn.topic)
            if undistort.registration is None:
                _check_size(conn.topic, depth, size, "depth image")
            parts["depth"] = undistort.depth(depth)
        else:
            parts["arm"] = undistort(mask_image(msg, conn.msgtype, conn.topic), nearest=True)
            _check_size(conn.topic, parts["arm"], size, "arm mask")
        while next_frame in pending and need <= pending[next_frame].keys():
            p = pending.pop(next_frame)
            writer.add(Frame(next_frame, p["rgb"], p.get("depth"), p.get("arm"),
                             plan.positions[next_frame], int(plan.actions[next_frame])))  # fmt: skip
            next_frame += 1
            if progress is not None:
                progress(next_frame)
    if next_frame != len(plan.colour_ns):
        raise FormatError(f"the bag changed between passes ({next_frame} frames)")


def _registration(index: BagIndex, config: ImportConfig, metadata: SequenceMetadata, D, undistort):
    """How to register unaligned depth into the colour images (None when aligned)."""
    if config.depth_aligned or config.topics.depth is None:
        return None
    topic = config.topics.depth_info or ""
    if index.depth_info is None:
        raise FormatError(f"topic {topic}: no depth camera info")
    if metadata.camera_matrix is None:
        raise FormatError("--depth-unaligned: needs the colour camera info (--camera-info)")
    depth_K, depth_D, _ = camera_matrix(index.depth_info, topic)
    depth_frame = str(index.depth_info.header.frame_id) or index.frame_ids.get("depth", "")
    _, colour_frame = camera_pose_from_tf(index, config, 0)
    if not colour_frame or not depth_frame:
        raise FormatError(f"topic {topic}: the depth and colour frame_ids are needed to register depth")
    try:
        T = index.tf.lookup(colour_frame, depth_frame, np.array([0]), 2**62)[0]
    except InputError as exc:
        raise FormatError(f"topic /tf_static: {exc} (needed to register depth)") from None
    if not np.all(np.isfinite(T)):
        raise FormatError(f"topic /tf: no transform {colour_frame} -> {depth_frame}")
    colour_D = np.zeros(5) if undistort.maps is not None or D is None else D
    return DepthRegistration(depth_K, depth_D, metadata.camera_matrix, colour_D, T, metadata.image_size)


def _colour_size(reader: Any, conns: dict[str, list], index: BagIndex) -> tuple[int, int]:
    """``(width, height)`` of the colour images (a compressed one is decoded to find out)."""
    if "colour" in index.sizes:
        return index.sizes["colour"]
    conn, _t, raw = next(reader.messages(connections=conns["colour"]))
    rgb = colour_image(reader.deserialize(raw, conn.msgtype), conn.msgtype, conn.topic)
    return rgb.shape[1], rgb.shape[0]


def _metadata(reader, conns, index: BagIndex, config: ImportConfig, plan: FramePlan):
    """Sequence metadata, the distortion (K, D, model) and the camera frame."""
    size = _colour_size(reader, conns, index)
    K = D = model = None
    if index.camera_info is not None:
        topic = config.topics.camera_info or ""
        K, D, model = camera_matrix(index.camera_info, topic)
        info_size = (int(index.camera_info.width), int(index.camera_info.height))
        if info_size != size and info_size != (0, 0):
            raise FormatError(
                f"topic {topic}: camera info is for {info_size[0]}x{info_size[1]} images, "
                f"the colour images are {size[0]}x{size[1]}"
            )
    camera_T_base, camera_frame = camera_pose_from_tf(index, config, int(plan.colour_ns[0]))
    crop = config.crop
    if crop is not None and (crop.origin[0] + crop.size[0] > size[0] or crop.origin[1] + crop.size[1] > size[1]):
        raise InputError(f"--crop: {crop.origin} + {crop.size} exceeds the {size[0]}x{size[1]} images")
    metadata = SequenceMetadata(
        image_size=size, camera_matrix=K, robot_base_to_camera_transform=camera_T_base, crop=crop
    )
    if config.export is not None:
        metadata = _restored_metadata(metadata, config.export.metadata)
    return metadata, (K, D, model), camera_frame


def _same(a: np.ndarray | None, b: np.ndarray | None, atol: float) -> bool:
    return a is not None and b is not None and np.allclose(a, b, rtol=0, atol=atol)


def _restored_metadata(found: SequenceMetadata, recorded: SequenceMetadata) -> SequenceMetadata:
    """``found`` (from the bag's messages) with what ``export-bag`` recorded of the sequence.

    The camera matrix and transform are taken as recorded (exactly, where the
    messages carry them rounded) when the bag's agree with them; the gripper
    depth, focal length and ``poor_arm_masks`` only the export info holds.
    """
    K, T = found.camera_matrix, found.robot_base_to_camera_transform
    return replace(
        found,
        camera_matrix=recorded.camera_matrix if _same(K, recorded.camera_matrix, 1e-9) else K,
        robot_base_to_camera_transform=recorded.robot_base_to_camera_transform
        if _same(T, recorded.robot_base_to_camera_transform, 1e-6)
        else T,
        gripper_depth=recorded.gripper_depth,
        focal_length=recorded.focal_length if _same(K, recorded.camera_matrix, 1e-9) else None,
        poor_arm_masks=recorded.poor_arm_masks,
    )


def _write_grasped_segment(reader, config: ImportConfig, plan: FramePlan, undistort, tmp: Path) -> None:
    """Write the grasped segment an export recorded (its first message) into the sequence."""
    topic = config.export.grasped_segment if config.export is not None else None
    if topic is None or topic not in reader.topics or plan.keep[0] != 0:
        return  # none recorded, or the image 0 it shows was dropped
    conn, _t, raw = next(reader.messages(connections=reader.topics[topic].connections))
    mask = mask_image(reader.deserialize(raw, conn.msgtype), conn.msgtype, topic)
    mask = undistort(mask, nearest=True)
    _check_size(topic, mask, undistort.size, "grasped segment")
    write_mask(tmp / GRASPED_SEGMENT_FILE, mask)


def import_bag(
    bag: Path,
    out: Path,
    config: ImportConfig,
    progress: Callable[[str, int, int], None] | None = None,
) -> ImportReport:
    """Convert a bag into the CMCor sequence folder ``out`` (written atomically).

    Parameters
    ----------
    bag : Path
        A ROS 1 ``.bag`` file, a rosbag2 folder, or a rosbag2 ``.mcap`` / ``.db3`` file.
    out : Path
        The sequence folder; an older cablekit sequence there is replaced,
        anything else is refused.
    config : ImportConfig
    progress : callable or None
        ``progress(stage, done, total)`` with stage ``"index"`` or ``"write"``.

    Returns
    -------
    ImportReport

    Raises
    ------
    FormatError
        For a corrupt bag, missing topics, wrong types or encodings (naming the topic).
    """
    bag, out = Path(bag), Path(out)
    check_output_folder(out, "sequence")
    with open_bag(bag, config.typestore) as reader:
        conns = bag_connections(reader, config)
        total = sum(c.msgcount for cs in conns.values() for c in cs)
        index = read_index(reader, conns, _stage(progress, "index", total))
        plan = plan_frames(index, config)
        try:
            metadata, (K, D, model), camera_frame = _metadata(reader, conns, index, config, plan)
            undistort = _Undistorter(K if config.undistort else None, D, metadata.image_size)
            report = ImportReport(
                bag=str(bag),
                colour_messages=len(index.colour_ns),
                frames=len(plan.colour_ns),
                dropped=plan.dropped,
                actions_source=config.topics.actions or "the gripper trajectory",
                action_ids=sorted({int(a) for a in plan.actions if a >= 0}),
                target_index=len(plan.colour_ns) - 1,
                camera_frame=camera_frame,
                undistorted=None
                if undistort.maps is None
                else f"{model} D={np.round(D, 6).tolist()}",
                stamps_ns=[int(t) for t in plan.colour_ns],
                export_of=None if config.export is None else f"sequence {config.export.sequence}",
            )
            with output_folder(out, "sequence") as tmp:
                writer = ParallelFrameWriter(tmp, metadata, config.threads)
                try:
                    stage = _stage(progress, "write", len(plan.colour_ns))
                    undistort.registration = _registration(index, config, metadata, D, undistort)
                    _write_frames(reader, conns, plan, writer, undistort, stage)
                    writer.finish()
                finally:
                    writer.close()
                _write_grasped_segment(reader, config, plan, undistort, tmp)
                record = asdict(replace(config, export=None))
                write_json(tmp / IMPORT_REPORT_FILE, {**asdict(report), "config": record})
        except bag_errors() as exc:
            raise FormatError(f"{bag}: corrupt message ({short_message(exc)})") from None
    return report


def _stage(progress, stage: str, total: int) -> Callable[[int], None] | None:
    if progress is None:
        return None
    return lambda n: progress(stage, n, total)


