"""Render a :class:`~cablekit.sim.interaction.Recording` and write it as a CMCor sequence.

The sequence folder (``rgb``, ``depth`` in mm, ``arm`` masks,
``grasped_cable_00000000.png``, ``actions_gripper.json``) is written with
:class:`cablekit.io.SequenceWriter`, plus ground truth that readers of the real
format ignore, inside the writer's temporary folder so a sequence is complete
only when everything is there::

    <sequence>/ground_truth/
      flow_DDDDDDDD.npz           flow from the target image to image DDDDDDDD, compressed
                                  (:func:`cablekit.io.write_flow_npz`; ``.flo`` with
                                  ``GroundTruthConfig(compress_flow=False)``)
      instance_mask_CC.png        visible pixels of cable CC in the target image
      centerlines.json            3D centre lines of every cable, first and target image
      cables.json                 cables, the grasp, which cables moved and by how much

and, when a dataset root and split are given, the annotation
``motion_correlation_annotations/<split>/<sequence>/cable_mask_<target>.png``
(visible pixels of the grasped cable in the target image).

The robot base frame is MuJoCo's world frame, so
``robot_base_to_camera_transform = camera.camera_T_world``.
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cablekit.errors import InputError
from cablekit.flow.oracle import COMPRESSED_FLOW_FILE, FLOW_FILE, GROUND_TRUTH_DIR
from cablekit.io import SequenceWriter, write_annotation, write_flo, write_flow_npz, write_mask
from cablekit.sequence import Frame, ImageCrop, Sequence, SequenceMetadata, in_memory_sequence
from cablekit.sim.camera_effects import CameraEffects, CameraModel
from cablekit.sim.ground_truth import (
    cable_motion,
    grasped_segment_mask,
    ground_truth_flow,
    target_geometry,
)
from cablekit.sim.interaction import Recording
from cablekit.sim.render import RenderedImages
from cablekit.sim.scene import TaskBoardScene

#: Files of ``<sequence>/ground_truth/`` besides the flow (:data:`~cablekit.flow.oracle.FLOW_FILE`).
CABLES_FILE = "cables.json"
CENTERLINES_FILE = "centerlines.json"


@dataclass(frozen=True)
class GroundTruthConfig:
    """What ground truth to write.

    Parameters
    ----------
    flow : bool
        Write ground-truth flow files at all.
    flow_every : int
        Write the flow of every n-th image (the target's is always written).
    compress_flow : bool
        Quantised, zlib-compressed ``.npz`` (error <= 1/1024 px below 64 px of
        flow; a 1280x720 frame ~10-100 kB) instead of 7.4 MB Middlebury ``.flo``.
    depth_tolerance : float
        Visibility test of the flow, metres.
    segment_radius : float
        The grasped segment (``grasped_cable_00000000.png``) is the grasped
        cable's visible pixels within this distance of the grasp point, metres.
    moved_threshold : float
        A cable "moved" when some vertex moved more than this, metres.
    crop_scale : float
        ``scale_factor`` written with the board crop (the paper scaled 1.5x).
    """

    flow: bool = True
    flow_every: int = 1
    compress_flow: bool = True
    depth_tolerance: float = 0.005
    segment_radius: float = 0.04
    moved_threshold: float = 0.003
    crop_scale: float = 1.5

    def __post_init__(self) -> None:
        if self.flow_every < 1:
            raise InputError(f"flow_every: expected >= 1, got {self.flow_every}")


def sequence_metadata(scene: TaskBoardScene, crop_scale: float = 1.5) -> SequenceMetadata:
    """``actions_gripper.json`` metadata of a scene: camera, transform, board crop."""
    x, y, w, h = scene.board_crop()
    return SequenceMetadata(
        image_size=(scene.config.width, scene.config.height),
        camera_matrix=scene.camera.K.copy(),
        robot_base_to_camera_transform=scene.camera.camera_T_world,
        crop=ImageCrop((x, y), (w, h), crop_scale),
        poor_arm_masks=False,
    )


def render_recording(
    scene: TaskBoardScene, recording: Recording, indices: list[int] | None = None
) -> Iterator[tuple[int, RenderedImages]]:
    """Replay a recording and render its frames (with segmentation), in order.

    The scene is returned to the recording's final state afterwards.
    """
    indices = list(range(len(recording))) if indices is None else indices
    try:
        for i in indices:
            scene.set_state(recording.states[i])
            yield i, scene.render()
    finally:
        scene.set_state(recording.states[-1])


def to_frame(scene: TaskBoardScene, recording: Recording, i: int, images: RenderedImages) -> Frame:
    """A :class:`~cablekit.sequence.Frame` from rendered images of frame ``i``."""
    return Frame(
        index=i,
        rgb=images.rgb,
        depth=images.depth,
        arm_mask=scene.arm_mask(images),
        gripper_position=recording.gripper_positions[i].copy(),
        action=int(recording.actions[i]),
    )


def recording_sequence(
    scene: TaskBoardScene, recording: Recording, name: str = "simulated", radius: float = 0.04
) -> Sequence:
    """The recording rendered into an in-memory :class:`~cablekit.sequence.Sequence`.

    Holds every image in memory (use small images, or :func:`write_recording`);
    ``radius`` (metres) sizes the grasped segment as in :class:`GroundTruthConfig`.
    """
    frames: list[Frame] = []
    segment = None
    g = recording.grasp
    for i, images in render_recording(scene, recording):
        if i == 0:
            segment = grasped_segment_mask(images, scene.camera, g.cable, g.position, radius)
        frames.append(to_frame(scene, recording, i, images))
    return in_memory_sequence(name, frames, sequence_metadata(scene), segment)


def cables_report(scene: TaskBoardScene, recording: Recording, config: GroundTruthConfig) -> dict:
    """``cables.json``: the grasp, and per cable its properties and how much it moved."""
    g = recording.grasp
    cables = []
    for binding, verts in zip(scene.cables, recording.vertices, strict=True):
        spec = binding.spec
        motion = cable_motion(verts)
        cables.append(
            {
                "id": binding.index,
                "name": spec.name,
                "kind": "hose" if spec.pin_start >= 2 else "rope",
                "radius": spec.radius,
                "rgba": list(spec.rgba),
                "striped": spec.stripe_rgba is not None,
                "young": spec.young,
                "grasped": binding.index == g.cable,
                "moved": motion["max_displacement"] > config.moved_threshold,
                **motion,
            }
        )
    return {
        "grasp": {
            "cable": g.cable,
            "vertex": g.vertex,
            "position": g.position.tolist(),
            "tangent": g.tangent.tolist(),
            "action_directions": g.directions.tolist(),
            "max_constraint_error": recording.max_constraint_error,
        },
        "target_index": recording.target_index,
        "scene": {
            "background": scene.config.background,
            "mount": scene.config.mount,
            "entangled": scene.config.entangled,
        },
        "warnings": recording.warnings,
        "cables": cables,
    }


def centerlines_report(scene: TaskBoardScene, recording: Recording) -> dict:
    """``centerlines.json``: every cable's vertices (robot base frame, metres)."""
    return {
        "frame": "robot_base",
        "first_index": 0,
        "target_index": recording.target_index,
        "cables": [
            {
                "id": b.index,
                "name": b.spec.name,
                "radius": b.spec.radius,
                "first": v[0].tolist(),
                "target": v[-1].tolist(),
            }
            for b, v in zip(scene.cables, recording.vertices, strict=True)
        ],
    }


class _OrderedIO:
    """One background thread that runs jobs (file writes, flow) in submission order.

    PNG encoding, file writes and most numpy work release the GIL, so they
    overlap with rendering; at most ``backlog`` jobs wait (bounding the images
    held in memory). Errors surface on the next call.
    """

    def __init__(self, backlog: int = 6) -> None:
        self._pool = ThreadPoolExecutor(max_workers=1)
        self._pending: deque[Future] = deque()
        self._backlog = backlog

    def submit(self, fn: Callable, *args) -> None:
        self._pending.append(self._pool.submit(fn, *args))
        while len(self._pending) > self._backlog:
            self._pending.popleft().result()

    def wait(self) -> None:
        while self._pending:
            self._pending.popleft().result()

    def __enter__(self) -> _OrderedIO:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                self.wait()
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)


def write_flow(
    folder: Path, index: int, flow: np.ndarray, valid: np.ndarray, compress: bool = True
) -> Path:
    """Write ground-truth flow of image ``index`` into ``folder``, compressed or as ``.flo``."""
    if compress:
        path = folder / COMPRESSED_FLOW_FILE.format(index=index)
        write_flow_npz(path, flow, valid)
    else:
        path = folder / FLOW_FILE.format(index=index)
        write_flo(path, flow, valid)
    return path


def _write_json(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=1))


def write_recording(
    path: Path,
    scene: TaskBoardScene,
    recording: Recording,
    config: GroundTruthConfig | None = None,
    annotation: tuple[Path, str] | None = None,
    progress: Callable[[int], None] | None = None,
    effects: CameraEffects | None = None,
) -> Path:
    """Render a recording and write it as a CMCor sequence folder with ground truth.

    Parameters
    ----------
    path : Path
        The sequence folder (``<root>/motion_correlation_buffers/<name>`` in a dataset).
    scene : TaskBoardScene
        The scene the recording was made on (left in the recording's final state).
    recording : Recording
    config : GroundTruthConfig
    annotation : (dataset root, split) or None
        Also write the annotation of the target image there.
    progress : callable or None
        Called with the number of frames written so far.
    effects : CameraEffects or None
        What a real camera adds to the RGB images (blur, drift, noise, JPEG);
        the scene's renderer should have been built with
        :func:`~cablekit.sim.camera_effects.render_settings` for its shadows.
        Depth, masks and ground truth stay exact.

    Returns
    -------
    Path of the finished sequence folder.
    """
    config = config or GroundTruthConfig()
    path = Path(path)
    n = len(recording)
    target_vertices = [v[-1] for v in recording.vertices]
    camera = None if effects is None else CameraModel(effects, recording, scene.config.fps)
    scene.set_state(recording.states[-1])
    target_images = scene.render()
    if camera is not None:
        target_images.rgb = camera(scene, n - 1, target_images.rgb)
    target = target_geometry(target_images, scene.camera, target_vertices)
    metadata = sequence_metadata(scene, config.crop_scale)

    def flow_file(i: int, images: RenderedImages) -> None:
        flow, valid = ground_truth_flow(
            target,
            images,
            scene.camera,
            target_vertices,
            [v[i] for v in recording.vertices],
            config.depth_tolerance,
        )
        write_flow(gt_dir, i, flow, valid, config.compress_flow)

    with SequenceWriter(path, metadata) as writer, _OrderedIO() as io, _OrderedIO() as flows:
        gt_dir = writer.directory / GROUND_TRUTH_DIR
        gt_dir.mkdir()
        for i, images in render_recording(scene, recording, list(range(n - 1))):
            if camera is not None:
                images.rgb = camera(scene, i, images.rgb)
            io.submit(writer.add, to_frame(scene, recording, i, images))
            if i == 0:
                segment = grasped_segment_mask(
                    images,
                    scene.camera,
                    recording.grasp.cable,
                    recording.grasp.position,
                    config.segment_radius,
                )
                io.submit(writer.set_grasped_segment, segment)
            if config.flow and i % config.flow_every == 0:
                flows.submit(flow_file, i, images)
            if progress is not None:
                progress(i + 1)
        flows.wait()
        io.submit(writer.add, to_frame(scene, recording, n - 1, target_images))
        io.wait()
        if config.flow:
            flow = np.zeros((*target_images.depth.shape, 2), np.float32)
            write_flow(gt_dir, n - 1, flow, target_images.depth > 0, config.compress_flow)
        for b in scene.cables:
            write_mask(
                gt_dir / f"instance_mask_{b.index:02d}.png", target_images.cable_ids == b.index
            )
        _write_json(gt_dir / CABLES_FILE, cables_report(scene, recording, config))
        _write_json(gt_dir / CENTERLINES_FILE, centerlines_report(scene, recording))
        if annotation is not None:
            root, split = annotation
            write_annotation(
                Path(root),
                split,
                path.name,
                n - 1,
                target_images.cable_ids == recording.grasp.cable,
            )
        if progress is not None:
            progress(n)
    return path
